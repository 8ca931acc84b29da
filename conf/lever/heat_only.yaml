# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): the triangulation weights each view by the heatmap evidence at the refined 2D joint alone
model:
  net:
    view_weights: heatmap
