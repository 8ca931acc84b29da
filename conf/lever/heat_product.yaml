# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): the triangulation weights each view by the learned confidence times the heatmap evidence at the refined 2D joint
model:
  net:
    view_weights: product
