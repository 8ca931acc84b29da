# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): a 384 x 224 network input (320 x 192 in the main job)
data:
  shared:
    input_size: [384, 224]
