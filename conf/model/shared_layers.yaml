# Ablation: one set of decoder-layer weights used by every layer (paper: AP25 85.5).
defaults:
  - mvgformer
  - _self_

net:
  share_layers: true
