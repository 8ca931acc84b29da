# @package _global_
# Lever of the decoder ablation (conf/sweep/decoder.yaml): the limb search without its rule for a
# limb longer than its mirror limb (mvgformer.model.limb_search, `stretch`); training is unchanged by it
model:
  net:
    final_step_search_settings:
      stretch: 0.0
