# @package _global_
# Sweep: number of decoder layers (paper: 1-5 -> AP25 5.2/79.2/88.6/92.3/91.0)
#
#   mvgformer-train sweep=layers                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=layers debug=tiny                       # a quick look
#   mvgformer-train sweep=layers experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/layers/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.net.num_layers: 1,2,3,4,5
sweep_name: layers
