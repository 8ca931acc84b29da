# CSV and Weights & Biases in offline mode (<run>/wandb/offline-run-*): nothing leaves the
# machine; `wandb sync RUN/wandb/offline-run-*` uploads it later (logger.wandb.offline=false logs
# online); needs the trackers extra (wandb).
defaults:
  - csv
  - _self_

wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  offline: true
  save_dir: ${paths.output_dir}
  project: mvgformer
  name: ${task_name}-${oc.select:sweep_name,adhoc}
  log_model: false
