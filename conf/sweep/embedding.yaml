# @package _global_
# Sweep: appearance embedding of the queries: person (per person + per joint, published), joint (per query joint), human (per person)
#
#   mvgformer-train sweep=embedding                                  # on the CPU defaults, one job at a time
#   mvgformer-train sweep=embedding debug=tiny                       # a quick look
#   mvgformer-train sweep=embedding experiment=paper trainer=ddp trainer.devices=8 hydra/launcher=slurm
#
# A multirun (hydra.mode: MULTIRUN, no -m needed); jobs in
# <repo>/outputs/train/multiruns/embedding/<time>/<job>, with summary.csv and summary.md there (one row
# per job: overrides, objective = the best checkpoint's monitored metric (val MPJPE; AP25 under
# experiment=paper), test metrics; failed jobs marked). Compare the
# jobs' best checkpoints on a suite: mvgformer-compare multirun=<that directory> suite=generalization

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model.net.embedding: person,joint,human
sweep_name: embedding
