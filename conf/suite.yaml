# mvgformer-suite: the paper's cross-domain generalization suite (Tables 1-3 analogs) on a
# checkpoint: the Panoptic rig's CMU0, CMU0ex3/4/6/7 and CMU1-CMU4, the Shelf and Campus rigs.
# Synthetic data by default, the real datasets when their folders are given:
#
#   mvgformer-suite ckpt=outputs/train/runs/<time>/checkpoints/best.ckpt
#   mvgformer-suite ckpt=... sources.roots.panoptic=/data/panoptic sources.roots.shelf=/data/Shelf \
#       sources.roots.campus=/data/CampusSeq1
#   mvgformer-suite ckpt=... sources.frames=20          # fewer synthetic frames per set
#
# Writes metrics.json, results.md / results.csv (every set) and suite.md (one table per
# paper table), plus pictures with viz=true.
defaults:
  - eval
  - override suite: generalization
  - _self_

task_name: suite
table_metrics: [ap25, ap50, ap100, map, mpjpe, recall500]
