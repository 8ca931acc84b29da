# @package _global_
# The budget of the CPU-scale sweeps in docs/results.md: the main job's model, data and cached
# backbone (no pre-training when the main job has run), but the decoder sees 400 training frames
# once and is tested on 30 frames, so one job takes minutes:
#
#   mvgformer-train sweep=queries experiment=cpu_sweep model.net.num_queries=16,36,64,144,256
#   mvgformer-train sweep=layers experiment=cpu_sweep
data:
  train:
    num_frames: 400
  eval_sets:
    CMU0:
      num_frames: 30
