# lightning.pytorch.Trainer's own arguments with Lightning's own defaults (its signature; the
# object arguments logger, callbacks, plugins, profiler, model_registry are given in code), plus
# _target_. Every conf/trainer file extends it and states only what differs, so every Trainer
# argument stays overridable (trainer.fast_dev_run=true). A file, so Hydra's plain compose API
# finds it with no import; tests/tasks/test_configs.py keeps it equal to the installed Lightning's
# signature (regenerate: python -m mvgformer.tasks.lightning_config).
_target_: lightning.pytorch.Trainer
accelerator: auto
strategy: auto
devices: auto
num_nodes: 1
precision: null
fast_dev_run: false
max_epochs: null
min_epochs: null
max_steps: -1
min_steps: null
max_time: null
limit_train_batches: null
limit_val_batches: null
limit_test_batches: null
limit_predict_batches: null
overfit_batches: 0.0
val_check_interval: null
check_val_every_n_epoch: 1
num_sanity_val_steps: null
log_every_n_steps: null
enable_checkpointing: null
enable_progress_bar: null
enable_model_summary: null
accumulate_grad_batches: 1
gradient_clip_val: null
gradient_clip_algorithm: null
deterministic: null
benchmark: null
inference_mode: true
use_distributed_sampler: true
detect_anomaly: false
barebones: false
sync_batchnorm: false
reload_dataloaders_every_n_epochs: 0
default_root_dir: null
enable_autolog_hparams: true
