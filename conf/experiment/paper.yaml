# @package _global_
# The published MVGFormer settings, for GPU users (docs/protocol.md sections 1-2, 6):
# ResNet-50 backbone, 1024 queries (32 x 32 grid over the 8 x 8 m capture space), 4 layers,
# d_model 256, 8 heads, 8 points, 3 feature levels, FFN 1024; input 960 x 512; Adam 4e-4 with
# offsets x0.1, MultiStepLR at epoch 40; gradient norm 0.1; KNN W=5; 40 epochs; batch 1 per GPU
# (8 GPUs); the best checkpoint by val AP25.
#
#   mvgformer-train experiment=paper data=panoptic data.shared.root=/data/panoptic trainer=ddp
#   mvgformer-train experiment=paper pretrain.weights=/models/pose_resnet50_panoptic.pth.tar ...
#
# The published backbone is VoxelPose's PoseResNet-50 (COCO, then Panoptic + MPII); give it
# with pretrain.weights=FILE, or let the heatmap pre-training below train one.
defaults:
  - override /model: mvgformer_paper
  - override /trainer: gpu
  - override /pretrain: scratch   # ResNet-50: pretrain.weights=FILE, or a heatmap pre-training

monitor_metric: ap25         # the published checkpoint selection (val AP25, max; on real data on the test
                             # sequences, as published: conf/data/panoptic.yaml has no val_sets)
data:
  shared:
    input_size: [960, 512]
  batch_size: 1
  eval_batch_size: 1
trainer:
  max_epochs: 40
  precision: 32-true
  log_every_n_steps: 50
model:
  optim:
    optimizer: adam
    lr: 4.0e-4
    offset_lr_mult: 0.1
    milestones: [40]
    gamma: 0.1
pretrain:
  max_steps: 20000
  batch_size: 4
  lr: 1.0e-3
callbacks:
  last_checkpoint:
    every_n_train_steps: 1000
  progress_bar:
    refresh_rate: 50
