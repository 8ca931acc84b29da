# Callbacks of a training run (name -> config; callbacks.<name>=null switches one off).
# The best checkpoint is checkpoints/best.ckpt (monitor: val/<val_set>/<monitor_metric>, conf/train.yaml); last.ckpt is
# rewritten every `every_n_train_steps` steps and after each validation, so a killed run resumes
# mid-epoch with ckpt_path=RUN/checkpoints/last.ckpt. SafeCheckpoint (added in code) keeps every
# checkpoint loadable with torch.load(weights_only=True) and stores the run config in it.
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: best
  monitor: ${monitor}
  mode: ${monitor_mode}
  save_top_k: 1
  save_last: true
  auto_insert_metric_name: false
  enable_version_counter: false
  verbose: false
last_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  every_n_train_steps: 50
  save_top_k: 0
  save_last: true
  enable_version_counter: false   # both callbacks rewrite the one last.ckpt
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
