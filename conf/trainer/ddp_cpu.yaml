# DDP on the CPU: 2 processes, gloo (tests the distributed path without GPUs). Evaluation
# metrics equal a single-process evaluation (PoseAP de-duplicates frames by frame_index).
defaults:
  - cpu
  - _self_

accelerator: cpu
devices: 2
num_nodes: 1
strategy:
  _target_: lightning.pytorch.strategies.DDPStrategy
  process_group_backend: gloo
  find_unused_parameters: false
use_distributed_sampler: true
