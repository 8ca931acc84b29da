# Every tracker at once: CSV, TensorBoard, MLflow (local store) and W&B (offline).
defaults:
  - csv
  - tensorboard
  - mlflow
  - wandb
  - _self_
