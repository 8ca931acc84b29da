# @package _global_
# Sweep: feature fusion over views (paper: MLP 92.3, attention 90.4, mean 36.2 AP25)
#
#   mvgformer-train sweep=fusion                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=fusion debug=tiny                       # a quick look
#   mvgformer-train sweep=fusion experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/fusion/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.net.fusion: mlp,attention,mean
sweep_name: fusion
