# CMU Panoptic in its official layout (mvgformer.data.PanopticDataset), the published protocol:
# train on 9 sequences keeping every 3rd annotation file, validate on 4 keeping every 12th
# (2580 frames), cameras CMU0. Joint visibility: score > 0.1; persons without a visible root
# and frames without persons are dropped (after sampling).
#
#   data=panoptic data.shared.root=/path/to/panoptic
#   data.eval_sets.CMU0.cameras=CMU1          # evaluate another arrangement (conf/cameras)
#   data.skip_missing=true                    # leave out frames with missing images (counted)
#
# Shape of the file (see conf/data/synthetic.yaml): train, eval_sets (name -> dataset, metric
# prefix val/<name>/...), shared (arguments for every dataset), cameras by arrangement name.
_target_: mvgformer.data.MultiViewDataModule
_recursive_: false

shared:
  root: ${oc.select:paths.data_dir,data}/panoptic   # folder holding the sequence folders
  input_size: [960, 512]

train:
  _target_: mvgformer.data.PanopticDataset
  sequences: ${mvgformer.panoptic_sequences:train}   # 9 sequences (160906_band3 is commented out
  interval: 3                                         # in the published code); the list: data/panoptic.py
  cameras: CMU0

# No val_sets: validation (best-checkpoint selection) runs on the evaluation frames, the published
# protocol, which selects on the test sequences (train.log says so); data.val_sets.<set>={...}
# gives validation frames of its own (e.g. other sequences).
eval_sets:
  CMU0:
    _target_: mvgformer.data.PanopticDataset
    sequences: ${mvgformer.panoptic_sequences:validation}   # pizza1, haggling1, ian5, band4
    interval: 12
    cameras: CMU0

batch_size: 1
eval_batch_size: 1
num_workers: null           # null: 0 on a CPU-only machine, min(8, CPUs) with CUDA
skip_missing: false
max_people: null
