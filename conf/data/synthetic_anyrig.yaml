# Rig-randomized synthetic data (mvgformer.data.AnyRigDataset): every training frame draws its
# own rig of 3-10 random virtual cameras around its own capture space (3-12 m a side, anywhere
# within 5 m of the origin, the cameras' arc starting at a random yaw), with the people anywhere
# in it. No camera of the packaged Panoptic, Shelf or Campus rigs is used, so every set of the
# generalization suite, the example user rig and a rig of your own are unseen. Each sample
# carries its capture space (space_center / space_size) and the query grid fills it.
#
#   mvgformer-train data=synthetic_anyrig                  validate / test on 50 frames of unseen random rigs
#   mvgformer-train experiment=anyrig                      the recipe of the packaged MVGFormer
#
# Views per frame vary: the DataModule groups frames by count (one count per global batch,
# served in order; docs/design.md), so any batch_size works.
_target_: mvgformer.data.MultiViewDataModule
_recursive_: false

shared:
  input_size: [320, 192]

train:
  _target_: mvgformer.data.AnyRigDataset
  num_frames: 4800
  seed: 0
  views_range: [3, 10]
  space_range: [3000.0, 12000.0]
  origin_range: 5000.0
  scene: {max_people: 5}

eval_sets:
  anyrig:                   # test: random rigs of another seed (none of the suite's cameras)
    _target_: mvgformer.data.AnyRigDataset
    num_frames: 50
    seed: 1
    views_range: [3, 10]
    space_range: [3000.0, 12000.0]
    origin_range: 5000.0
    scene: {max_people: 5}

val_sets:                   # validation (model selection): random rigs of a third seed
  anyrig: {seed: 2}

batch_size: 1
eval_batch_size: 1
num_workers: null
skip_missing: false
max_people: null
