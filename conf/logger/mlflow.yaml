# CSV and MLflow: a local SQLite store in the run directory (<run>/mlflow.db) unless
# logger.mlflow.tracking_uri names a server; needs the trackers extra (mlflow-skinny).
# Browse with `mlflow ui --backend-store-uri sqlite:///RUN/mlflow.db`.
defaults:
  - csv
  - _self_

mlflow:
  _target_: lightning.pytorch.loggers.MLFlowLogger
  experiment_name: ${task_name}
  run_name: ${oc.select:sweep_name,adhoc}
  tracking_uri: sqlite:///${paths.output_dir}/mlflow.db
