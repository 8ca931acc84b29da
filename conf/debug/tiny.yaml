# @package _global_
# A few-minute end-to-end run with real metrics on synthetic data: a tiny model at 192 x 112,
# 192 training frames, 32 test frames, 3 epochs, a 100-step backbone pre-training (cached);
# about 2 minutes on 2 CPU cores.
#
#   mvgformer-train debug=tiny
defaults:
  - override /data: synthetic_cpu
  - override /trainer: cpu
  - override /pretrain: scratch   # its tiny backbone is not the packaged one

data:
  shared:
    input_size: [192, 112]
  train:
    num_frames: 192
    scene: {max_people: 3}
  eval_sets:
    CMU0:
      num_frames: 32
      scene: {max_people: 3}
model:
  net:
    backbone: {depth: 18, width: 8, deconv_channels: [32, 32, 32]}
    num_queries: 36
    num_layers: 2
    d_model: 32
    n_heads: 4
    n_points: 2
    ffn_dim: 64
pretrain:
  max_steps: 100
trainer:
  max_epochs: 3
  log_every_n_steps: 16
callbacks:
  last_checkpoint:
    every_n_train_steps: 64
