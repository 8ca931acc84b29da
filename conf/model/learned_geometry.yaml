# Ablation: the geometry module regresses 3D instead of triangulating (learned geometry).
defaults:
  - mvgformer
  - _self_

net:
  geometry: regression
