# Synthetic multi-view data rendered on the fly (SyntheticMultiViewDataset): nothing to download.
#
# Every conf/data file describes one MultiViewDataModule (mvgformer.data.datamodule):
#   train      one dataset config (_target_ + arguments); null for evaluation only
#   eval_sets  name -> dataset config; each is its own val/test dataloader, in this order, and its
#              name prefixes the metrics (val/<name>/ap25)
#   val_sets   name -> overrides of an eval set for validation (another seed), so model selection
#              never sees the test frames; a set left out validates on its test frames
#   shared     arguments given to every dataset above whose class takes them and whose config
#              does not set them (e.g. input_size, root)
# Camera arrangements are referred to by name: `cameras: CMU0` is resolved through
# conf/cameras/CMU0.yaml (or give a YAML path, or a list of camera names); the dataset's
# `arrangement` (its name in meta) is set from it. Datasets are built lazily in setup()
# (_recursive_: false), so only the sets a stage needs are built.
_target_: mvgformer.data.MultiViewDataModule
_recursive_: false

shared:
  input_size: [320, 192]    # network input [W, H] (published Panoptic: [960, 512])

train:
  _target_: mvgformer.data.SyntheticMultiViewDataset
  rig: panoptic
  cameras: CMU0
  num_frames: 2000
  seed: 0
  scene: {max_people: 5}
  occlusion_labels: false       # true: also joints_2d_seen, for model.loss.weights.loss_view > 0

eval_sets:
  CMU0:
    _target_: mvgformer.data.SyntheticMultiViewDataset
    rig: panoptic
    cameras: CMU0
    num_frames: 100
    seed: 1000              # frames unseen in training
    scene: {max_people: 5}

# validation (best-checkpoint selection, sweep objectives) on other frames of the same sets: seed
# 2000, never the test frames of seed 1000 (a set left out here would validate on its test frames)
val_sets:
  CMU0: {seed: 2000}

batch_size: 1
eval_batch_size: 1
num_workers: null           # null: 0 on a CPU-only machine, min(8, CPUs) with CUDA
skip_missing: false         # readers only: leave out frames with missing images (with a warning)
max_people: null            # null: pad persons to the largest in each batch
