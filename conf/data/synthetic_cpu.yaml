# The synthetic data of the CPU main job: conf/data/synthetic.yaml (Panoptic rig, CMU0, 320 x 192,
# 100 test frames) with 500 training frames (the main job's budget: mvgformer-train with no
# overrides, backbone pre-training included, within 20 minutes on 2 CPU cores; the epochs are
# trainer.max_epochs in conf/trainer/cpu.yaml), and the capture space of the query grid set to where
# the synthetic people stand (the 3 x 3 m centre of the dome) instead of the rig's 8 x 8 m: a
# grid of few queries (64 = 8 x 8, 0.5 m apart) then covers the people, not the empty room.
# `shared.space` goes to every dataset that takes `space` (the batch's space_center / space_size
# place the grid); mvgformer-eval reads it from the checkpoint and uses the same size for the
# suite's sets (centred on each rig's people area, conf/sources).
defaults:
  - synthetic
  - _self_

train:
  num_frames: 1600          # each seen once (trainer.max_epochs: 1): no frame is repeated

shared:
  space:
    center: [0.0, 0.0, 800.0]
    size: [3600.0, 3600.0, 2000.0]
