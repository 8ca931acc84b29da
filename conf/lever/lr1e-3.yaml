# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): peak learning rate 1e-3
model:
  optim:
    lr: 1.0e-3
