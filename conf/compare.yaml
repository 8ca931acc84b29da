# mvgformer-compare: several checkpoints on the same suite, side by side.
#
#   mvgformer-compare ckpts=[runA/checkpoints/best.ckpt,runB/checkpoints/best.ckpt]
#   mvgformer-compare multirun=outputs/train/multiruns/queries/<time>     # every job's best.ckpt
#   mvgformer-compare multirun=... suite=generalization chart_metric=ap25
#
# Writes comparison.md / comparison.csv (rows: set x metric, one column per checkpoint),
# comparison.png (bar chart of chart_metric per set), metrics.json (<label>/test/<set>/<metric>).
defaults:
  - eval
  - _self_

task_name: compare
ckpt: null                  # unused here (see ckpts / multirun)
ckpts: []                   # checkpoint paths
labels: null                # column names (default: the job's overrides, or the run directory name)
multirun: null              # a multirun directory: adds <job>/checkpoints/best.ckpt of every job
checkpoint_name: best.ckpt
group_seeds: false          # merge the runs that differ only in seed: comparison_seeds.{md,csv,png}, mean +- std
table_metrics: [ap25, ap100, map, mpjpe]
chart_metric: ap25
# sets of the suite whose metrics are plotted against their number of cameras
# (comparison_views_<metric>.png, one per views_chart_metrics); sets not in the suite are skipped
views_chart_sets: [CMU0ex3, CMU0ex4, CMU0, CMU0ex6, CMU0ex7]
views_chart_metrics: [ap25, ap100, mpjpe]
viz: false
