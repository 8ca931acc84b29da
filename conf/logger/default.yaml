# CSV logs always (<run>/csv/version_N/metrics.csv); TensorBoard (<run>/tensorboard/) when
# tensorboard or tensorboardX is installed (_requires_: entries skipped otherwise).
csv:
  _target_: lightning.pytorch.loggers.CSVLogger
  save_dir: ${paths.output_dir}
  name: csv
tensorboard:
  _target_: lightning.pytorch.loggers.TensorBoardLogger
  _requires_: [tensorboard, tensorboardX]
  save_dir: ${paths.output_dir}
  name: tensorboard
  default_hp_metric: false
