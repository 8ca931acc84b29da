# @package _global_
# The budget of the CPU-scale sweeps in docs/results.md: the main job's model, data and cached
# backbone (no pre-training once the main job has run), but one process (trainer=cpu, so two
# sweeps can share the 2 cores) and the decoder sees 1200 training frames once, tested on 50
# frames, so a job takes about 5 to 10 minutes; at this budget AP100 / AP150 / mAP already differ
# between jobs (at 200 frames only MPJPE did):
#
#   mvgformer-train sweep=queries experiment=cpu_sweep model.net.num_queries=16,36,64,144,256
#   mvgformer-train sweep=layers experiment=cpu_sweep
#   mvgformer-train sweep=knn experiment=cpu_sweep model.assignment.k=1,3,5
defaults:
  - override /trainer: cpu

data:
  train:
    num_frames: 1200
  eval_sets:
    CMU0:
      num_frames: 50
