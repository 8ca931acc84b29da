# The learning-free geometric baseline (mvgformer.baseline.GeometricBaseline, in the spirit of
# Dong et al. 2019): the backbone's heatmap peaks per view, cross-view association by
# reprojection, triangulation, grouping along the skeleton. Only the backbone is learned (the
# packaged pre-trained backbone by default, conf/pretrain), so `mvgformer-train model=baseline`
# loads (or pre-trains) the backbone, skips the fit, tests, and writes checkpoints/best.ckpt for
# mvgformer-eval / mvgformer-suite / mvgformer-compare.
defaults:
  - backbone@net.backbone: pose_resnet_cpu
  - _self_

_target_: mvgformer.lit.MVGFormerModule
_recursive_: false

net:
  _target_: mvgformer.baseline.GeometricBaseline
  # backbone: conf/model/backbone/pose_resnet_cpu.yaml, as in conf/model/mvgformer.yaml, so
  # both share one cached pre-training
  num_joints: 15
  peak_threshold: 0.3          # minimum heatmap value of a 2D candidate
  max_peaks: 8                 # candidates per view and joint type
  max_reprojection_px: 8.0     # association gate, pixels of a 320-wide input (scaled with the input)
  min_views: 2                 # views that must agree on a 3D joint
  bone_slack: 1.6              # grouping gate, times the mean bone length
  min_joints: 5                # persons with fewer found joints are dropped

eval_sets: []

postprocess:
  score_threshold: 0.1
  nms: true
  dist_thr: 0.3
  num_nearby_joints: 7
  max_detections: 100
  nms_keep: top                # top (published) | medoid | mean: what a group of duplicates reports

pcp_sets: [shelf, campus]
pcp_actors: 4
