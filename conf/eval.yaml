# mvgformer-eval: evaluate a checkpoint on a suite of (dataset x arrangement) sets.
#
#   mvgformer-eval ckpt=outputs/train/runs/<time>/checkpoints/best.ckpt
#   mvgformer-eval ckpt=... suite=generalization viz=true
#   mvgformer-eval ckpt=... sources.roots.panoptic=/data/panoptic     # real Panoptic frames
#   mvgformer-eval ckpt=... model=mvgformer    # check the weights against a model config
#
# Writes metrics.json (test/<set>/<metric>), results.md and results.csv (one row per set) and,
# with viz=true, viz/<set>_<frame>_{views,3d,refinement}.png for the first viz_frames frames.
defaults:
  - _self_
  - suite: in_domain
  - sources: default
  - trainer: cpu
  - paths: default
  - hydra: default
  - optional model: null    # a conf/model config to check the checkpoint against (default: its own)

task_name: eval
ckpt: ???                   # the checkpoint (a path; relative to the working directory)
input_size: null            # [W, H] network input; null: the training run's (stored in the checkpoint)
batch_size: 1
num_workers: 0
postprocess:                # overrides of the checkpoint's post-processing; null keeps the checkpoint's
  score_threshold: null
  nms: null
  dist_thr: null
  num_nearby_joints: null
  max_detections: null
  nms_keep: null            # top | medoid | mean: what a group of duplicates reports (model.nms)
eval_layers: null           # decoder layer applications (null: the checkpoint's); more than it was
                            # trained with apply its last (or shared) layer again (model.net.eval_layers)
final_step: null            # none | peaks: after the last layer, snap each joint to its heatmap peak and
                            # triangulate again (model.net.final_step; null: the checkpoint's)
net_overrides: {}           # other evaluation-time entries of the checkpoint's model.net, e.g.
                            # +net_overrides.final_step_radius=6 (an unknown name is refused by the model)
table_metrics: [ap25, ap50, ap100, ap150, map, mpjpe, recall500]
viz: false                  # write pictures for a few frames of every set
viz_frames: 2               # how many frames per set (the first ones)
viz_sets: null              # null: every set; or a list of set names
