# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): the published view weights (the learned
# confidence alone, no heatmap evidence)
model:
  net:
    view_weights: learned
