# @package _global_
# Sweep: the feed-forward update f_gamma on / off (paper: without f_gamma 88.6 vs 92.3 AP25)
#
#   mvgformer-train sweep=f_gamma                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=f_gamma debug=tiny                       # a quick look
#   mvgformer-train sweep=f_gamma experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/f_gamma/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.net.use_ffn: true,false
sweep_name: f_gamma
