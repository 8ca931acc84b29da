# @package _global_
# Lever of the decoder ablation: the last layer's classifier learns the quality of the pose the
# learning-free last step (model.net.final_step) makes of its output, which evaluation reports,
# instead of its own output's
model:
  loss:
    quality_from: step
