# @package _global_
# Lever of the decoder ablation: the training frames carry occlusion labels (which views see each
# joint on its own person's pixels) and the fusion learns to move its triangulation weight onto
# those views (model.loss.weights.loss_view, mvgformer.model.losses.view_loss; synthetic data
# only). The weight is the one of the 2026-12-25 fine-tune in docs/results.md.
data:
  train:
    occlusion_labels: true
model:
  loss:
    weights:
      loss_view: 20.0
