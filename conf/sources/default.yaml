# How an evaluation suite's sets become datasets. A set names a `source` (panoptic, shelf,
# campus) and `cameras` (an arrangement of conf/cameras); it is the synthetic template of its
# source (the rig rendered on the fly, nothing to download) unless `roots.<source>` gives the
# real dataset's folder, then the reader's template (the published evaluation frames):
#
#   mvgformer-suite ckpt=... sources.roots.panoptic=/data/panoptic sources.roots.shelf=/data/Shelf
#
# Any other entry of a set (num_frames, seed, scene, frames, ...) overrides its template.
frames: 100                # synthetic frames per set
seed: 1000                 # synthetic seed (1000 = the test frames of conf/data/synthetic.yaml)
roots:
  panoptic: null           # folder with the Panoptic sequence folders
  shelf: null              # Shelf folder (calibration_shelf.json, actorsGT.mat, Camera0..4)
  campus: null             # CampusSeq1 folder
# The capture space of each set's query grid (the batch's space_center / space_size):
#   auto   every set its own space (null too): a synthetic set the space its people move in
#          (the people area grown by 300 mm, 2 m high: Panoptic 3.6 x 3.6 m around the dome
#          centre, Shelf 3.6 x 3.8 m, Campus 4.6 x 4.6 m; a user rig the floor its cameras see
#          well, from its calibration alone), a real dataset the published space (Panoptic,
#          Shelf / Campus 8 x 8 x 2 m); the sets of a checkpoint's training rig get its
#          training space as given (the main job's: the Panoptic people space), so the suite's
#          frames of that rig are the training run's test frames
#   training   the checkpoint's training space (its data's `space`, e.g. conf/data/synthetic_cpu):
#          sets of the training rig get it as is, other rigs its size around `centers` below
#          (a user rig: around the point closest to its optical axes, at the training height)
#   {center: [x, y, z], size: [x, y, z]}   this space for every set (center optional: `centers`)
space: auto
centers:                   # where people stand on each rig (the synthetic placement areas), mm
  panoptic: [0.0, 0.0, 800.0]
  shelf: [500.0, 0.0, 800.0]
  campus: [2000.0, 5000.0, 800.0]
actors:                    # PCP actor slots (the ground truth is padded to this many persons)
  shelf: 4
  campus: 3
synthetic:
  panoptic:
    _target_: mvgformer.data.SyntheticMultiViewDataset
    rig: panoptic
    num_frames: ${sources.frames}
    seed: ${sources.seed}
    scene: {max_people: 5}
  shelf:
    _target_: mvgformer.data.SyntheticMultiViewDataset
    rig: shelf
    num_frames: ${sources.frames}
    seed: ${sources.seed}
    scene: {max_people: 4}
  campus:
    _target_: mvgformer.data.SyntheticMultiViewDataset
    rig: campus
    num_frames: ${sources.frames}
    seed: ${sources.seed}
    scene: {max_people: 3}
  user:                    # a rig of your own: {source: user, rig: FILE} with a calibration file of any
    _target_: mvgformer.data.SyntheticMultiViewDataset   # format (docs/your_own_cameras.md); all its cameras
    num_frames: ${sources.frames}                        # unless the set names `cameras`
    seed: ${sources.seed}
    scene: {max_people: 5}
real:
  panoptic:
    _target_: mvgformer.data.PanopticDataset
    root: ${sources.roots.panoptic}
    sequences: ${mvgformer.panoptic_sequences:validation}
    interval: 12
  shelf:
    _target_: mvgformer.data.ShelfDataset
    root: ${sources.roots.shelf}
    frames: eval
  campus:
    _target_: mvgformer.data.CampusDataset
    root: ${sources.roots.campus}
    frames: eval
