# CSV and TensorBoard event files (<run>/tensorboard/version_N/); needs the trackers extra
# (pip install -e '.[trackers]'). View with `tensorboard --logdir outputs/`.
defaults:
  - csv
  - _self_

tensorboard:
  _target_: lightning.pytorch.loggers.TensorBoardLogger
  save_dir: ${paths.output_dir}
  name: tensorboard
  default_hp_metric: false
