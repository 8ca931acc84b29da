# Campus in its official layout (mvgformer.data.CampusDataset): calibration_campus.json,
# actorsGT.mat, Camera0..2/campus4-c{k}-XXXXX.png. Evaluation on the published frames 350-470
# and 650-750, all 3 cameras; every sample has 3 actor slots (PCP) and 14-joint ground truth.
# Training (finetuning) frames: [0, 349] + [471, 649] + [751, 1899] with the actorsGT ground
# truth (the published recipe used VoxelPose pseudo ground truth and repeated [471, 519] and
# [751, 1199] twice: add those ranges to data.train.frames to do the same).
#
#   data=campus data.shared.root=/path/to/CampusSeq1
#
# Shape of the file: see conf/data/synthetic.yaml.
_target_: mvgformer.data.MultiViewDataModule
_recursive_: false

shared:
  root: ${oc.select:paths.data_dir,data}/CampusSeq1
  input_size: [1000, 800]
  image_size: null          # [W, H] of the images; null: read from each camera's first image

train:
  _target_: mvgformer.data.CampusDataset
  frames: train             # eval | train | list of inclusive [first, last] ranges
  cameras: campus
  drop_empty: true

# No val_sets: validation (best-checkpoint selection) runs on the evaluation frames, the published
# protocol, which selects on the test sequences (train.log says so); data.val_sets.<set>={...}
# gives validation frames of its own (e.g. other sequences).
eval_sets:
  campus:
    _target_: mvgformer.data.CampusDataset
    frames: eval            # [350, 470] + [650, 750]
    cameras: campus

batch_size: 1
eval_batch_size: 1
num_workers: null
skip_missing: false
max_people: null            # the reader always returns 3 actor slots
