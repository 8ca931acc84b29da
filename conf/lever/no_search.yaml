# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): the learning-free last step without the
# limb search before it (mvgformer.model.limb_search); training is unchanged by it
model:
  net:
    final_step_search: none
