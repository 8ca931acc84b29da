# The published MVGFormer (docs/protocol.md sections 1-2): ResNet-50 PoseResNet with
# 256-channel deconvolutions, 1024 queries, 4 layers, d_model 256, 8 heads, 8 points, 3 levels,
# FFN 1024, dropout 0.1; Adam 4e-4, offsets x0.1; KNN W=5; loss weights 5 / 5 / 2.
defaults:
  - mvgformer
  - _self_

net:
  backbone:
    depth: 50
    width: 64
    deconv_channels: [256, 256, 256]
    lateral: false
  num_queries: 1024
  num_layers: 4
  d_model: 256
  n_heads: 8
  n_points: 8
  ffn_dim: 1024
  dropout: 0.1
  feature_levels: [0, 1, 2]
  offset_scale: 1.0
  query_init: grid             # the published decoder: grid queries, learned view weights, no final
                               # step, detections ranked by the classifier's score alone
  num_proposals: 0
  proposal_copies: 1
  proposal_jitter: 0.0
  view_weights: learned
  final_step: none
  score_evidence: none

assignment:
  k: 5

loss:
  weights: {loss_3d: 5.0, loss_2d: 5.0, loss_ce: 2.0}
  ce_target: binary            # the published classification targets

optim:
  lr: 4.0e-4
  schedule: epoch              # MultiStepLR at epoch 40
