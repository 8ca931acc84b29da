# One GPU.
defaults:
  - cpu
  - _self_

accelerator: gpu
devices: 1
benchmark: true
