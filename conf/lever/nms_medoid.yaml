# @package _global_
# Lever of the recipe ablation (conf/sweep/recipe.yaml): NMS reports each group's medoid (model.postprocess.nms_keep)
model:
  postprocess:
    nms_keep: medoid
