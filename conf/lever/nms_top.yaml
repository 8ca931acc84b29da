# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): NMS reports each group's top-scoring pose (published; the recipe before the ablation)
model:
  postprocess:
    nms_keep: top
