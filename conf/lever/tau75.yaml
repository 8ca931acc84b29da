# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): quality_tau 75 mm (sharper quality targets)
model:
  loss:
    quality_tau: 75.0
