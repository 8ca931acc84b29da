# @package _global_
# Sweep: decoder weights shared by all layers (paper: shared 85.5 vs independent 92.3 AP25)
#
#   mvgformer-train sweep=weight_sharing                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=weight_sharing debug=tiny                       # a quick look
#   mvgformer-train sweep=weight_sharing experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/weight_sharing/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.net.share_layers: false,true
sweep_name: weight_sharing
