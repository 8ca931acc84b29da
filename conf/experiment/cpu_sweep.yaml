# @package _global_
# The budget of the CPU-scale sweeps in docs/results.md: the main job's model, data and cached
# backbone (no pre-training once the main job has run), but one process (trainer=cpu, so two
# sweeps can share the 2 cores) and the decoder sees 200 training frames once, tested on 30
# frames, so a job takes one to six minutes:
#
#   mvgformer-train sweep=queries experiment=cpu_sweep model.net.num_queries=16,36,64,144,256
#   mvgformer-train sweep=layers experiment=cpu_sweep
defaults:
  - override /trainer: cpu

data:
  train:
    num_frames: 200
  eval_sets:
    CMU0:
      num_frames: 30
