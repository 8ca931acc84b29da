# The synthetic data of the CPU main job: conf/data/synthetic.yaml (Panoptic rig, CMU0, 320 x 192,
# 100 test frames) with 4800 training frames (the main job's budget: mvgformer-train with no
# overrides, on the packaged backbone, within 20 minutes on 2 CPU cores; the epochs are
# trainer.max_epochs in conf/trainer/cpu.yaml), and the capture space of the query grid set to where
# the synthetic people stand (the 3 x 3 m centre of the dome) instead of the rig's 8 x 8 m: a
# grid of few queries (100 = 10 x 10, 0.36 m apart) then covers the people, not the empty room.
# `shared.space` goes to every dataset that takes `space` (the batch's space_center / space_size
# place the grid); mvgformer-eval reads it from the checkpoint and uses the same size for the
# suite's sets (centred on each rig's people area, conf/sources).
defaults:
  - synthetic
  - _self_

train:
  num_frames: 4800          # each seen once (trainer.max_epochs: 1): no frame is repeated; about 11.5 min
                            # of decoder training on 2 CPU processes (docs/performance.md)

shared:
  space:
    center: [0.0, 0.0, 800.0]
    size: [3600.0, 3600.0, 2000.0]
