# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): peak learning rate 4e-3
model:
  optim:
    lr: 4.0e-3
