# @package _global_
# Sweep: KNN assignment W, anchors per person (paper: 1-6 -> AP25 86.0/87.0/90.5/91.4/92.3/90.8)
#
#   mvgformer-train sweep=knn                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=knn debug=tiny                       # a quick look
#   mvgformer-train sweep=knn experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/knn/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.assignment.k: 1,2,3,4,5,6
sweep_name: knn
