# @package _global_
# Sweep: number of queries (paper: 128/256/512/1024/1280 -> AP25 77.9/86.8/90.7/92.3/92.0)
#
#   mvgformer-train sweep=queries                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=queries debug=tiny                       # a quick look
#   mvgformer-train sweep=queries experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/queries/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.net.num_queries: 128,256,512,1024,1280
sweep_name: queries
