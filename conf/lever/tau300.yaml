# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): quality_tau 300 mm (softer quality targets)
model:
  loss:
    quality_tau: 300.0
