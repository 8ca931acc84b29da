# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): softmax(learned logit + a * log heatmap evidence), a learned per layer
model:
  net:
    view_weights: gated
