# mvgformer-synth: render a synthetic multi-view dataset in an official on-disk layout.
#
#   mvgformer-synth layout=panoptic out=DIR num_frames=20 seed=0
#   mvgformer-synth layout=panoptic out=DIR cameras=CMU0 image_size=[960,540]
#   mvgformer-synth layout=shelf out=DIR num_frames=100
#   mvgformer-synth layout=campus out=DIR scene.max_people=2
#
# Frame i of an export is frame i of SyntheticMultiViewDataset with the same seed. Re-running
# the same command resumes (frames already written are skipped).
defaults:
  - _self_
  - cameras: null           # an arrangement of conf/cameras (cameras=CMU0); null: all cameras

layout: panoptic            # panoptic | shelf | campus
out: ???                    # output directory (the dataset root)
num_frames: 20
seed: 0
rig: null                   # null: the layout's rig; or a packaged rig (panoptic, shelf, campus) or a calibration file
rig_image_size: null        # [W, H], for a Shelf/Campus-format calibration file
space: null                 # capture space override {center: [x, y, z], size: [x, y, z]} in mm
camera_names: null          # explicit camera list, overrides the arrangement
image_size: null            # [W, H] of the written images; null: the rig's resolution
sequence: synth             # Panoptic sequence name (<out>/<sequence>/...)
shelf_head: geometry        # Shelf/Campus head joints: geometry (chin, skull top) | published (neck, nose)
jpeg_quality: 95
overwrite: false            # re-render frames that already exist
progress: true

scene:
  max_people: null          # null: Panoptic 5, Shelf 4, Campus 3 (the actor slots of actorsGT.mat)
  min_people: 1
  min_root_distance: 800.0  # mm between mid-hips
  min_body_gap: 200.0       # mm between any two points of two bodies
  height_range: [1500.0, 1950.0]
  area: null                # [x_min, x_max, y_min, y_max] mm; null: the rig's default area
  unannotated_joint_prob: 0.0

render:
  contrast: 0.15
  brightness: 0.12
  color_cast: 0.06
  noise: 6.0
  blur: 0.9
  antialias: false

hydra:
  run:
    dir: ${out}/.mvgformer-synth/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
