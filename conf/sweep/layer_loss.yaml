# @package _global_
# Sweep: loss weighting over layers (paper: equal weights best; exp / linear slightly worse; final layer only AP25 0.2)
#
#   mvgformer-train sweep=layer_loss                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=layer_loss debug=tiny                       # a quick look
#   mvgformer-train sweep=layer_loss experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/layer_loss/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.loss.layer_weighting: none,exp,linear,final_only
sweep_name: layer_loss
