"""The Hydra sweeper plugin: an Optuna study driven through its ask-and-tell API, resumable.

Each batch of trials is asked from the study (``n_jobs`` at a time), launched by the configured
launcher with ``hydra.job.num`` = the trial number (so with the default ``hydra.sweep.subdir``
each trial has its own job directory, named by its number, unique within the study), and told
what its job returned: the objective, or ``FAIL`` for a job that raised or returned NaN / a
non-number. A sweep started again on the same storage (``resume=true``: the same sweep
directory) continues the study, see :mod:`._bookkeeping`. When the search ends, the sweep
directory gets ``optimization_results.yaml`` (the best trial, its value and parameters).

Optuna is imported when a sweep starts, not when Hydra scans its plugins.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hydra.core.utils import JobReturn, JobStatus
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

SQLITE = "sqlite:///"
RESULTS_FILE = "optimization_results.yaml"


def _install_hint() -> str:
    return "the Optuna sweeper needs optuna (pip install -e '.[optuna]')"


class OptunaSweeper(Sweeper):
    """``hydra/sweeper=optuna`` (the arguments are :class:`.config.OptunaSweeperConf`'s)."""

    def __init__(
        self,
        direction: str,
        study_name: str,
        storage: Optional[str],
        n_trials: int,
        n_jobs: int,
        sampler: Any,
        params: Optional[Any] = None,
    ) -> None:
        super().__init__()
        if str(direction) not in ("minimize", "maximize"):
            raise ValueError(f"hydra.sweeper.direction: '{direction}' is not minimize or maximize")
        if int(n_jobs) < 1:
            raise ValueError(f"hydra.sweeper.n_jobs: {n_jobs} is not a positive number of trials")
        self.direction, self.study_name, self.storage = str(direction), str(study_name), storage
        self.n_trials, self.n_jobs = int(n_trials), int(n_jobs)
        self.sampler: Dict[str, Any] = _plain(sampler) or {}
        self.params: Dict[str, str] = {str(k): str(v) for k, v in (_plain(params) or {}).items()}
        self.hydra_context: Optional[HydraContext] = None
        self.config: Optional[DictConfig] = None
        self.launcher = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        from hydra.core.plugins import Plugins

        self.hydra_context, self.config = hydra_context, config
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config
        )

    # --- the search -----------------------------------------------------------------------

    def sweep(self, arguments: List[str]) -> List[Sequence[JobReturn]]:
        try:
            import optuna  # noqa: F401
        except ImportError as exc:
            raise ImportError(_install_hint()) from exc
        from hydra.core.override_parser.overrides_parser import OverridesParser

        from ._bookkeeping import interrupted_trials, trials_to_ask
        from ._search_space import parse_search_space

        assert self.config is not None and self.hydra_context is not None and self.launcher is not None
        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        space = parse_search_space([*(f"{k}={v}" for k, v in self.params.items()), *arguments], parser)
        if not space.distributions:
            raise ValueError("hydra.sweeper.params: nothing to search (give at least one choice/range/interval)")
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")

        study = self._open_study()
        resumed = interrupted_trials(study)
        before = len(study.trials)
        if before:
            log.info(
                "Optuna study '%s' in %s: %d trials already, %d interrupted (run again under their numbers); "
                "n_trials=%d in total",
                self.study_name,
                self.storage,
                before,
                len(resumed),
                self.n_trials,
            )
        returns: List[Sequence[JobReturn]] = []
        for i in range(0, len(resumed), self.n_jobs):
            chunk = resumed[i : i + self.n_jobs]
            returns += self._run(study, [(t.number, space.overrides(t.params)) for t in chunk])
        while True:
            n = min(self.n_jobs, trials_to_ask(study, self.n_trials))
            if n == 0:
                break
            asked = [study.ask(space.distributions) for _ in range(n)]
            returns += self._run(study, [(t.number, space.overrides(t.params)) for t in asked])
        self._write_results(study, sweep_dir)
        return returns

    def _open_study(self):
        """The study of ``storage`` / ``study_name`` (created when new), its direction checked and
        its sampler seeded for the trials it already holds."""
        import optuna
        from hydra.utils import instantiate

        from ._bookkeeping import sampler_seed

        storage = self.storage
        if storage is not None and str(storage).startswith(SQLITE):  # the sweep directory may not exist yet
            Path(str(storage)[len(SQLITE) :]).parent.mkdir(parents=True, exist_ok=True)
        placeholder = optuna.samplers.RandomSampler()  # replaced below, once the trials are known
        try:
            study = optuna.load_study(study_name=self.study_name, storage=storage, sampler=placeholder)
        except KeyError:
            study = optuna.create_study(
                study_name=self.study_name, storage=storage, direction=self.direction, sampler=placeholder
            )
        stored = study.direction.name.lower()
        if stored != self.direction:
            raise ValueError(
                f"hydra.sweeper.direction: the study '{self.study_name}' in {storage} was created to {stored} its "
                f"objective; this search would {self.direction} it (start a new sweep, or give direction={stored})"
            )
        conf = dict(self.sampler)
        if "_target_" not in conf:
            raise ValueError("hydra.sweeper.sampler: no _target_ (e.g. optuna.samplers.TPESampler)")
        if "seed" in conf:
            conf["seed"] = sampler_seed(conf["seed"], study.trials)
        study.sampler = instantiate(conf)
        return study

    def _run(self, study, jobs: Sequence[Tuple[int, List[str]]]) -> List[Sequence[JobReturn]]:
        """Launch ``(trial number, overrides)`` jobs (consecutive numbers in one launch, so each
        job's ``hydra.job.num`` is its trial number) and tell the study their results."""
        assert self.launcher is not None
        returns = []
        start = 0
        while start < len(jobs):
            end = start + 1
            while end < len(jobs) and jobs[end][0] == jobs[end - 1][0] + 1:
                end += 1
            group = jobs[start:end]
            batch = [overrides for _, overrides in group]
            self.validate_batch_is_legal(batch)
            results = self.launcher.launch(batch, initial_job_idx=group[0][0])
            for (number, _), ret in zip(group, results):
                self._tell(study, number, ret)
            returns.append(results)
            start = end
        return returns

    @staticmethod
    def _tell(study, number: int, ret: JobReturn) -> None:
        from optuna.trial import TrialState

        value, why = job_value(ret)
        if value is None:
            log.warning("Optuna trial %d failed: %s", number, why)
            study.tell(number, state=TrialState.FAIL)
        else:
            study.tell(number, value)

    def _write_results(self, study, sweep_dir: Path) -> None:
        from optuna.trial import TrialState

        states: Dict[str, int] = {}
        for t in study.trials:
            states[t.state.name] = states.get(t.state.name, 0) + 1
        result: Dict[str, Any] = {"name": "optuna", "study_name": self.study_name, "trials": states}
        if states.get(TrialState.COMPLETE.name):
            best = study.best_trial
            result.update(best_trial=best.number, best_value=best.value, best_params=dict(best.params))
            log.info("Best trial %d: value %s, parameters %s", best.number, best.value, best.params)
        OmegaConf.save(OmegaConf.create(result), sweep_dir / RESULTS_FILE)


def job_value(ret: JobReturn) -> Tuple[Optional[float], str]:
    """``(objective, "")`` of a job that returned a finite number, else ``(None, why)``."""
    if ret.status != JobStatus.COMPLETED:
        return None, f"the job raised {ret._return_value!r}"
    try:
        value = float(ret.return_value)
    except (TypeError, ValueError):
        return None, f"the job returned {ret.return_value!r}, not a number"
    if not math.isfinite(value):
        return None, f"the job returned {value}"
    return value, ""


def _plain(node: Any) -> Any:
    """A config node as plain Python (resolved)."""
    if isinstance(node, DictConfig):
        return OmegaConf.to_container(node, resolve=True)
    return node
