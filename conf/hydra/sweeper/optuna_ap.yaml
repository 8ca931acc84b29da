# @package hydra.sweeper
# An Optuna search (pip install -e '.[optuna]'): optimises what mvgformer-train returns (the best
# checkpoint's val/<val_set>/<monitor_metric>), in the direction of its mode (minimise MPJPE,
# maximise AP). A failed job returns NaN: an Optuna FAIL trial.
#
#   mvgformer-train -m hydra/sweeper=optuna_ap hydra.sweeper.n_trials=20
#   mvgformer-train -m hydra/sweeper=optuna_ap hydra.sweeper.n_trials=30 resume=true   # 10 more
#
# The sweeper is the project's own (src/hydra_plugins/mvgformer_optuna, `hydra/sweeper=optuna`),
# over Optuna's ask-and-tell API: hydra-optuna-sweeper pins optuna 2.10 (2021) and SQLAlchemy < 2,
# and replays its first trials when a study is resumed. n_trials is the total number of trials
# of the study; the study lives in the sweep directory (<sweep>/optuna.db), so a run with
# resume=true (the same directory) continues it: its interrupted trial runs again in its own
# job directory (named by the trial number), then only the missing trials are asked for.
defaults:
  - optuna

direction: ${mvgformer.direction:${monitor_mode}}
study_name: ${oc.select:sweep_name,adhoc}
n_trials: 20
n_jobs: 1
sampler:
  seed: 42  # offset by the trials already in the study when it is resumed
params:
  model.optim.lr: tag(log, interval(1e-4, 2e-3))
  model.assignment.k: range(1, 6)  # 1..5 (Hydra's range: the stop is excluded)
  model.net.n_points: choice(2, 4, 8)
