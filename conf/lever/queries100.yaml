# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): 100 queries (a 10 x 10 grid, 0.36 m apart on the main job's 3.6 m space)
model:
  net:
    num_queries: 100
