# @package hydra.sweeper
# Optional Optuna sweeper (pip install hydra-optuna-sweeper): optimises what mvgformer-train
# returns (the best checkpoint's val/<val_set>/<monitor_metric>), in the direction of its mode
# (minimise MPJPE, maximise AP). Failed jobs return NaN (an Optuna failure).
#
#   mvgformer-train -m hydra/sweeper=optuna_ap hydra.sweeper.n_trials=20
defaults:
  - optuna

direction: ${mvgformer.direction:${monitor_mode}}
# the study lives in the sweep directory: a re-run with resume=true (the same directory) continues it
study_name: ${oc.select:sweep_name,adhoc}
storage: sqlite:///${mvgformer.mkdir:${hydra.sweep.dir}}/optuna.db
n_trials: 20
n_jobs: 1
sampler:
  seed: 42
params:
  model.optim.lr: tag(log, interval(1e-4, 2e-3))
  model.assignment.k: range(1, 6)
  model.net.n_points: choice(2, 4, 8)
