# mvgformer-predict: 3D poses from synchronised footage of your own calibrated cameras.
#
#   mvgformer-predict ckpt=RUN/checkpoints/best.ckpt input=footage/ calibration=calibration.toml
#   mvgformer-predict ckpt=... input=videos/ calibration=intri.yml video=true frames=0:300:2
#   mvgformer-predict ckpt=... input=... calibration=... 'space={center:[0,0,900],size:[6000,6000,2000]}'
#
# input holds one sub-folder of images per camera (<input>/<camera>/*.jpg) or one video per
# camera (<input>/<camera>.mp4), named as the calibration names the cameras. Writes, in the run
# directory, poses.json and poses.npz (frames x persons x joints x 4: x, y, z in mm and the
# detection's score; a validity mask; the joint convention), and with viz=true per-frame
# pictures (viz/), with video=true one MP4 per camera with the reprojected skeletons (video/).
# Every frame done is appended to frames.jsonl as the run goes: the same command started again
# after a kill or a failure continues in the same run directory after the last frame written
# (a run directory of another checkpoint, calibration, input or option is refused, never mixed).
# docs/your_own_cameras.md walks through every step.
defaults:
  - paths: default
  - hydra: default
  - _self_                  # last: the run directory below replaces hydra/default's

hydra:
  run:
    # the newest unfinished run (INCOMPLETE) of the same command from the same working
    # directory, else <log_dir>/predict/runs/<time> (mvgformer.tasks.predict_resume.predict_run_dir)
    dir: ${mvgformer.predict_dir:${paths.log_dir}/${task_name}/runs,${now:%Y-%m-%d_%H-%M-%S},${hydra.overrides.task}}

task_name: predict
ckpt: ???                   # a checkpoint of mvgformer-train (MVGFormer or model=baseline)
input: ???                  # the footage folder
calibration: ???            # a calibration file of any supported format (mvgformer-calib show in=...)
calibration_format: auto    # panoptic | shelf_campus | anipose | easymocap | xrprimer | opencv | auto
calibration_units: null     # the calibration's length unit where the format leaves it open (mm | cm | m)
image_size: null            # [W, H] for calibrations that do not store it (Shelf / Campus)
use_cameras: null           # a subset of the calibration's cameras, in order: use_cameras=[front,left,right]
                            # (`cameras` is the arrangement config group, so the option has its own name)
match: auto                 # image folders: frames matched by sorted order or by the number in the name
offsets: null               # camera -> frame offset (rig frame i is that camera's frame i + offset)
trim: false                 # different frame counts: use the frames every camera has instead of failing
mixed_fps: false            # videos of different frame rates: pair them frame by frame instead of failing
frames: null                # START:STOP:STEP over the rig's frames, e.g. frames=0:300:5 (Python slice rules),
                            # or one frame index (frames=-1: the last)
space: auto                 # the capture space {center, size} in mm; auto: the floor the cameras see well,
                            # training: the checkpoint's training-space size (docs/your_own_cameras.md)
align: false                # run in a z-up world with the floor at z = 0 (mvgformer-calib align); every output
                            # (poses, capture space, pictures) is written in the calibration's own frame, with
                            # the alignment recorded (poses.npz / poses.json / summary.json)
align_up: null              # with align: the world's up axis (+x, -y, ...); null: estimated from the cameras
                            # (refused, asking for align_up, when they do not determine it); people: that
                            # estimate refined by the people ckpt finds in align_frames, and the floor from
                            # their ankles (mvgformer.tasks.floor; align_floor then stays null)
align_floor: null           # with align: the floor's height along up in the calibration's world, mm (null: 0)
align_frames: 0:40:4        # with align_up=people: the frames of the input the people are measured in
input_size: null            # [W, H] network input; null: the checkpoint's training input size
batch_size: 1
device: cpu                 # cpu, cuda, cuda:1, ...
postprocess:                # overrides of the checkpoint's post-processing; null keeps the checkpoint's
  score_threshold: null
  nms: null
  dist_thr: null
  num_nearby_joints: null
  max_detections: null
  nms_keep: null            # top | medoid | mean: what a group of duplicates reports (model.nms)
final_step: null            # none | peaks: re-triangulate the last layer's joints from their own heatmap
                            # peaks (model.net.final_step; null: the checkpoint's)
eval_layers: null           # decoder layer applications (null: the checkpoint's)
net_overrides: {}           # other evaluation-time model.net entries (+net_overrides.final_step_radius=6)
viz: false                  # per-frame pictures: every view with the reprojected poses, and a 3D view
viz_3d: true                # with viz: also the 3D view (matplotlib, ~0.3 s a frame)
video: false                # one MP4 per camera with the reprojected poses (video/<camera>.mp4)
fps: null                   # frame rate of the MP4s; null: the input videos' rate, else 25
on_bad_frame: skip          # a frame with a view that cannot be read (corrupt or truncated image, a video
                            # frame that does not decode, an image of another size): skip records it (camera,
                            # file, reason) in poses.npz / poses.json / summary.json and goes on; error stops
                            # the run there (the frames done stay in frames.jsonl; the same command continues)
progress_bar: true
