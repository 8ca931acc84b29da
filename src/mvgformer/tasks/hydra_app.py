"""The Hydra app wrapper of every entry point (``conf/<name>.yaml``; sweeps are the ordinary
config group ``conf/sweep/``), with the DDP child-rank short cut, the multirun job check of
:mod:`.sweep_jobs` (a finished job is skipped, another job's directory refused) and the warnings
this project silences on purpose.
"""

from __future__ import annotations

from typing import Any, Callable

from omegaconf import DictConfig

from . import config_tools  # registers the mvgformer.* resolvers on import
from .ddp import ddp_child_config
from .locations import conf_dir


def hydra_app(config_name: str, task: Callable[[DictConfig], Any]) -> None:
    """Run ``task`` as a Hydra app on ``conf/<config_name>.yaml`` (parses ``sys.argv``).

    A DDP child rank started by Lightning (``$MVGFORMER_DDP_CONFIG`` and ``$LOCAL_RANK`` set)
    runs ``task`` on its parent's resolved config instead, without composing. Returns None (a
    console script exits with ``sys.exit(main())``; what a task returns goes to the sweeper).
    """
    child = ddp_child_config()
    if child is not None:
        task(child)
        return None
    import hydra

    directory = conf_dir()
    if not (directory / f"{config_name}.yaml").is_file():
        raise SystemExit(
            f"mvgformer: config not found at {directory / (config_name + '.yaml')}; install the package from a "
            f"checkout with `pip install -e .`"
        )
    config_tools.register_config_store()
    hydra.main(config_path=str(directory), config_name=config_name, version_base="1.3")(sweep_job(task))()
    return None


def sweep_job(task: Callable[[DictConfig], Any]) -> Callable[[DictConfig], Any]:
    """``task`` that, in a multirun, first runs :func:`.sweep_jobs.begin_job`: a job that finished
    before returns its recorded result without running ``task``; a directory that belongs to
    another job raises :class:`.sweep_jobs.JobDirectoryConflict` (nothing written into it)."""
    import functools

    @functools.wraps(task)
    def run(cfg: DictConfig) -> Any:
        if is_multirun():
            from .sweep_jobs import begin_job

            finished = begin_job()
            if finished is not None:
                return finished
        return task(cfg)

    return run


def is_multirun() -> bool:
    """Whether this job runs inside a Hydra multirun."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN
    except Exception:  # pragma: no cover - Hydra internals
        return False


def quiet_known_warnings() -> None:
    """Silence the Lightning warnings this project triggers on purpose."""
    import warnings

    for message in (
        r".*module\(s\) in eval mode.*",  # the frozen backbone stays in eval mode
        r".*sync_dist=True.*",  # evaluation metrics are torchmetrics, already reduced across ranks
        r".*does not have many workers.*",  # num_workers=0 on CPU machines is deliberate
        r".*isinstance\(treespec, LeafSpec\).*",  # Lightning internals on recent torch
    ):
        warnings.filterwarnings("ignore", message=message)
