# Shelf in its official layout (mvgformer.data.ShelfDataset): calibration_shelf.json,
# actorsGT.mat, Camera0..4/img_XXXXXX.png. Evaluation on the published frames 300-600, all 5
# cameras; every sample has 4 actor slots (PCP) and 14-joint ground truth (Shelf order).
# Training (finetuning) frames: the complement [0, 299] + [601, 3199] with the actorsGT ground
# truth (the published recipe used VoxelPose pseudo ground truth instead, not distributed).
#
#   data=shelf data.shared.root=/path/to/Shelf
#   data.train.frames=[[0,299]]                  # custom inclusive [first, last] ranges
#
# Shape of the file: see conf/data/synthetic.yaml.
_target_: mvgformer.data.MultiViewDataModule
_recursive_: false

shared:
  root: ${oc.select:paths.data_dir,data}/Shelf
  input_size: [800, 608]
  image_size: null          # [W, H] of the images; null: read from each camera's first image

train:
  _target_: mvgformer.data.ShelfDataset
  frames: train             # eval | train | list of inclusive [first, last] ranges
  cameras: shelf
  drop_empty: true

# No val_sets: validation (best-checkpoint selection) runs on the evaluation frames, the published
# protocol, which selects on the test sequences (train.log says so); data.val_sets.<set>={...}
# gives validation frames of its own (e.g. other sequences).
eval_sets:
  shelf:
    _target_: mvgformer.data.ShelfDataset
    frames: eval            # [300, 600]
    cameras: shelf

batch_size: 1
eval_batch_size: 1
num_workers: null
skip_missing: false
max_people: null            # the reader always returns 4 actor slots
