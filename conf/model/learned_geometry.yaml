# Ablation: the geometry module regresses 3D instead of triangulating (learned geometry).
defaults:
  - mvgformer
  - _self_

net:
  geometry: regression
  final_step: none             # the ablation compares learned with triangulated geometry: no re-triangulation
