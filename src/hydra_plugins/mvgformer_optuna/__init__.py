"""mvgformer's Hydra sweeper over Optuna's ask-and-tell API (``hydra/sweeper=optuna``).

Hydra finds it in the ``hydra_plugins`` namespace package: :mod:`.config` registers the config
``hydra/sweeper/optuna``, :mod:`.optuna_sweeper` holds the plugin class. Hydra imports both on
every app start, so neither imports Optuna; the work is in the private modules (which Hydra's
plugin scan skips): :mod:`._search_space` (Hydra's sweep syntax to Optuna distributions and
back to overrides) and :mod:`._bookkeeping` (what a resumed study still has to run).

Why our own and not hydra-optuna-sweeper: that plugin (1.2 / 1.3) pins optuna 2.10 (2021),
whose SQLite storage needs SQLAlchemy < 2, and it cannot resume a study: it re-seeds the
sampler into the same sequence and numbers its jobs from 0 again, so a resumed search replays
its first trials and counts finished jobs as new trials.
"""
