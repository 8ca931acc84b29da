# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): 144 queries (12 x 12, 0.3 m apart)
model:
  net:
    num_queries: 144
