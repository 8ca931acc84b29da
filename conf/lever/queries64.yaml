# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): 64 queries (8 x 8, 0.5 m apart: the recipe before the ablation)
model:
  net:
    num_queries: 64
