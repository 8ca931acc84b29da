# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): W = 5 anchors per person
model:
  assignment:
    k: 5
