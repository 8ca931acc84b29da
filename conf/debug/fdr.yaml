# @package _global_
# One batch of everything (Lightning's fast_dev_run): backbone pre-training (1 step, not
# cached), a training step, a validation batch and a test batch per evaluation set; loggers and
# checkpoints are off (fast_dev_run), metrics.json is still written.
#
#   mvgformer-train debug=fdr
defaults:
  - override /trainer: cpu
  - override /pretrain: scratch   # exercises the pre-training (one step)

trainer:
  fast_dev_run: true
  enable_model_summary: false
pretrain:
  max_steps: 1
  cache: false
  progress_bar: false
