# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): no learning-free last step (the last
# decoder layer's poses are the output, as published); training is unchanged by it
model:
  net:
    final_step: none
