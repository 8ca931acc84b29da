# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): quality targets in every layer (their scores then filter between layers on that scale)
model:
  loss:
    quality_layers: all
