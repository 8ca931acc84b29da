# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): the recipe as configured, nothing changed

