# Rig-randomized synthetic data (mvgformer.data.AnyRigDataset): every training frame draws its
# own rig of 3-10 random virtual cameras around its own capture space (3-6 m a side, anywhere
# within 5 m of the origin, the cameras' arc starting at a random yaw), with the people anywhere
# in it. The cameras stand 1.0-1.9 half-diagonals of the space away with a field of view of
# 0.5-1.0 times the space's reach, so people appear as large as on the packaged rigs (median
# 86 network px against 58-118 px on Campus, CMU0 and Shelf; 69 % of the people seen whole by a
# camera against 56-68 % on the Panoptic and Shelf rigs: `python benchmarks/rig_framing.py`).
# The framing before 2026-12-20 (fourth session; AnyRigDataset's own defaults: 3-12 m spaces,
# 1.05-1.9 half-diagonals, 0.9-1.4 times the reach) showed people at a median 37 px, and the
# models trained on it did not refine on the real rigs (docs/results.md).
# No camera of the packaged Panoptic, Shelf or Campus rigs is drawn (one within 100 mm
# and 2 deg of such a camera is drawn again), and random draws never repeat a given rig, so the
# decoder never sees a rig of the generalization suite or one of your own (the packaged
# backbone was pre-trained on views of the packaged cameras, docs/platform.md). Each sample carries its
# capture space (space_center / space_size) and the query grid fills it. A frame depends on
# (seed, index) alone; sets of different seeds never share a room (room seeds 2^62 + s 2^32 + k).
#
#   mvgformer-train data=synthetic_anyrig                  validate / test on 50 frames of unseen random rigs
#   mvgformer-train experiment=anyrig                      the recipe of the packaged MVGFormer
#
# Views per frame vary: the DataModule batches frames of one count together
# (mvgformer.data.grouped_batches, each process its own share), so any batch_size and
# eval_batch_size works; an epoch has up to one short batch per view count.
_target_: mvgformer.data.MultiViewDataModule
_recursive_: false

shared:
  input_size: [320, 192]

train:
  _target_: mvgformer.data.AnyRigDataset
  num_frames: 4800
  seed: 0
  views_range: [3, 10]
  space_range: [3000.0, 6000.0]
  origin_range: 5000.0
  distance_range: [1.0, 1.9]    # cameras' horizontal distance, half-diagonals of the space
  fov_range: [0.5, 1.0]         # field of view, multiples of the angle the space's half-diagonal subtends
  scene: {max_people: 5}
  occlusion_labels: false       # true: also joints_2d_seen, for model.loss.weights.loss_view > 0

eval_sets:
  anyrig:                   # test: random rigs of another seed (none of the suite's cameras)
    _target_: mvgformer.data.AnyRigDataset
    num_frames: 50
    seed: 1
    views_range: [3, 10]
    space_range: [3000.0, 6000.0]
    origin_range: 5000.0
    distance_range: [1.0, 1.9]
    fov_range: [0.5, 1.0]
    scene: {max_people: 5}

val_sets:                   # validation (model selection): random rigs of a third seed
  anyrig: {seed: 2}

batch_size: 1
eval_batch_size: 1
num_workers: null
skip_missing: false
max_people: null
