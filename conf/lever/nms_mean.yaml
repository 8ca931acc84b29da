# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): NMS reports each group's score-weighted mean pose
model:
  postprocess:
    nms_keep: mean
