# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): 2 decoder layers
model:
  net:
    num_layers: 2
