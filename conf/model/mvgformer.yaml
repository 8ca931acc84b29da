# MVGFormer sized for the CPU main job (mvgformer-train with no overrides). The published sizes
# are model=mvgformer_paper (used by experiment=paper). Every entry is an argument of
# mvgformer.lit.MVGFormerModule; `net` is the network config stored in the checkpoint, so a
# checkpoint rebuilds its model with nothing else. eval_sets is filled in from the data config.
defaults:
  - backbone@net.backbone: pose_resnet_cpu
  - _self_

_target_: mvgformer.lit.MVGFormerModule
_recursive_: false

net:
  _target_: mvgformer.model.MVGFormer
  # backbone: conf/model/backbone/pose_resnet_cpu.yaml (shared with conf/model/baseline.yaml)
  num_queries: 100             # Q, a 10 x 10 grid (published 1024 = 32 x 32); 64 -> 100 raised the main
                               # job's AP100 0.635 -> 0.704 (docs/results.md "The recipe ablation")
  num_layers: 3                # decoder layers (published 4)
  num_joints: 15
  d_model: 64                  # (published 256)
  n_heads: 4                   # (published 8)
  n_points: 4                  # sampling points per head and level (published 8)
  ffn_dim: 128                 # f_gamma hidden size (published 1024)
  dropout: 0.1
  feature_levels: [0, 1, 2]    # backbone levels sampled (published 3 levels); "heatmaps" adds the
                               # backbone's joint heatmaps as a level
  fusion: mlp                  # mlp | attention | mean (feature fusion over views)
  use_ffn: true                # f_gamma on / off
  geometry: triangulation      # triangulation | regression (model=learned_geometry)
  mask_outside_views: false
  level_correction: true
  share_layers: false          # one set of decoder weights for all layers
  eval_layers: null            # layer applications at evaluation (null: num_layers); the extra ones
                               # apply the last (or the shared) layer again
  final_step: peaks            # none (published) | peaks: at evaluation, re-triangulate the last
                               # layer's joints from their own heatmap peaks nearby (an extra output layer)
  final_step_weights: product  # heatmap | product (peak height x the last layer's view confidence)
  final_step_radius: 4         # heatmap pixels searched around each projected joint
  final_step_sigma: 2.0        # heatmap pixels, the distance prior on the peaks
  final_step_iterations: 2     # project-snap-triangulate rounds
  final_step_search: limbs     # none | limbs: before the step, re-seed the limb joints the layers put far
                               # from their person from their parents' heatmap support
                               # (mvgformer.model.limb_search; evaluation only, like the step)
  final_step_search_settings: {}  # its LimbSearchSettings (the defaults: radii 150-550 mm, stretch 150 mm, ...)
  score_evidence: height_seen  # none (published) | height | height_seen: at evaluation NMS and the
                               # ranking use the score times the heatmap evidence of the reported
                               # pose (mvgformer.model.evidence); the threshold stays on the score
  embedding: person            # person | joint | human (appearance embedding of the queries)
  query_init: proposals        # grid (published) | refine | gt_noise | proposals (the learning-free
                               # pipeline's poses in the first num_proposals slots, the grid in the rest)
  gt_noise_sigma: 100.0
  num_proposals: 16            # query_init=proposals: slots proposals may fill (of num_queries)
  proposal_copies: 2           # training: slots per proposal (the copies after the first jittered)
  proposal_jitter: 100.0       # mm, std of the copies' shift
  proposal_settings: {}        # the pipeline's settings (mvgformer.proposals.ProposalSettings;
                               # the baseline's defaults)
  view_weights: product        # learned (published) | heatmap | product | gated: the triangulation's
                               # per-view weights (heatmap evidence at the refined 2D joints)
  view_weights_from: 0         # the first layer using view_weights (earlier ones: learned)
  heatmap_window: 3            # heatmap pixels: the evidence is the max over this neighbourhood
  # default query-grid capture space (mm) for batches without one; the synthetic and real
  # datasets carry their rig's space (Panoptic: centre [0, -500, 800], size [8000, 8000, 2000])
  space_center: [0.0, -500.0, 800.0]
  space_size: [8000.0, 8000.0, 2000.0]
  filter_threshold: 0.1        # between-layer query filtering at evaluation (detections: postprocess)
  filter_queries: true
  undistort_iterations: 5
  offset_query: false          # g_theta reads s_t + f (knows its joint) instead of s_t (published)
  sampling_radius: 1.0         # level pixels between a head's initial sampling points (published 1)
  offset_scale: 10.0           # network pixels per unit of g_theta's offset (published 1; 10 learns faster)

eval_sets: []                  # set by the task: the data config's evaluation sets

loss:
  # published 5 / 5 / 2; the 3D term (mm) is down-weighted here: at 320 px one pixel is ~18 mm
  # (~6 mm at the published 960 px), so 5 / 5 lets the 3D term dominate the 2D one ~3x more
  # loss_view: the occlusion term (model.losses.view_loss), off at 0; > 0 needs training frames
  # with occlusion labels (data.train.occlusion_labels=true, synthetic data)
  weights: {loss_3d: 0.5, loss_2d: 5.0, loss_ce: 2.0, loss_view: 0.0}
  layer_weighting: none        # none | exp | linear | final_only
  # quality: the last layer's classifier learns exp(-MPJPE / quality_tau) of its own output, so the
  # scores rank a person's duplicates (NMS keeps the top one) and the detections by accuracy; the
  # main job's AP100 0.486 -> 0.635, MPJPE 92.0 -> 85.4 mm (docs/results.md). binary: published
  ce_target: quality
  quality_tau: 150.0           # mm
  quality_layers: last         # last | all (every layer learns its own output's quality)
  quality_from: layer          # layer | step: the quality of the pose the last step makes of the
                               # output (net.final_step; what evaluation reports)

assignment:
  method: knn                  # knn | hungarian
  k: 3                         # W anchors per person (published 5)

optim:
  optimizer: adam              # adam | adamw
  lr: 2.0e-3                   # the peak of the one-cycle schedule (published 4e-4, constant)
  weight_decay: 0.0
  offset_lr_mult: 0.1          # sampling_offsets / reference_points
  schedule: onecycle           # onecycle: per step, warm-up over pct_start then cosine to ~0 (a
                               # run of one epoch); epoch: the published per-epoch schedule below
  pct_start: 0.1
  milestones: [40]             # schedule epoch: MultiStepLR, per epoch
  gamma: 0.1
  cosine_t_max: null           # schedule epoch: an int gives CosineAnnealingLR instead

postprocess:
  score_threshold: 0.1
  nms: true
  dist_thr: 0.3
  num_nearby_joints: 7
  max_detections: 100
  nms_keep: medoid             # top (published) | medoid | mean: what a group of duplicates reports;
                               # medoid: AP100 +0.01 to +0.07 on every checkpoint measured (docs/results.md)

pcp_sets: [shelf, campus]      # evaluation sets scored with PCP too (Shelf / Campus protocol)
pcp_actors: 4                  # actor slots of the PCP ground truth (Shelf 4, Campus 3)
