"""The sweeper's config, ``hydra/sweeper=optuna`` (registered in Hydra's ConfigStore when Hydra
scans the ``hydra_plugins`` namespace); ``conf/hydra/sweeper/optuna_ap.yaml`` builds on it."""

# no `from __future__ import annotations` here: Hydra's plugin scan executes this module outside
# sys.modules, where a dataclass cannot resolve string annotations
from dataclasses import dataclass, field
from typing import Any, Dict, Optional

from hydra.core.config_store import ConfigStore


@dataclass
class OptunaSweeperConf:
    """``hydra.sweeper.*``. ``n_trials`` is the total number of trials of the study: a search
    resumed in its storage runs its interrupted trials again and then asks for the missing ones
    only. ``params`` maps a config key to Hydra's sweep syntax (``choice(2, 4)``, ``range(1, 6)``
    (stop excluded, as in Hydra), ``interval(0.1, 0.5)``, ``tag(log, interval(1e-4, 1e-2))``) or
    to a fixed value. ``sampler`` is instantiated by the sweeper (``_target_`` and its
    arguments); its ``seed`` is offset by the number of trials already in the study, so a
    resumed search does not draw its first proposals again."""

    _target_: str = "hydra_plugins.mvgformer_optuna.optuna_sweeper.OptunaSweeper"
    _recursive_: bool = False  # the sampler is built by the sweeper (its seed depends on the study)
    direction: str = "minimize"
    study_name: str = "${hydra.job.name}"
    # the study lives in the sweep directory, so a sweep resumed there continues it
    storage: Optional[str] = "sqlite:///${hydra.sweep.dir}/optuna.db"
    n_trials: int = 20
    n_jobs: int = 1  # trials asked (and launched) at once
    sampler: Dict[str, Any] = field(default_factory=lambda: {"_target_": "optuna.samplers.TPESampler", "seed": None})
    params: Optional[Dict[str, str]] = None


ConfigStore.instance().store(group="hydra/sweeper", name="optuna", node=OptunaSweeperConf, provider="mvgformer")
