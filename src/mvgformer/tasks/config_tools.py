"""Config helpers shared by the entry points: plain / resolved copies, struct-safe updates,
building the callback and logger groups, and the ``mvgformer.*`` OmegaConf resolvers
(``mvgformer.mode`` / ``mvgformer.direction`` of a monitored metric, ``mvgformer.root``,
``mvgformer.run_dir``), registered on import.
"""

from __future__ import annotations

import importlib.util
import logging
from typing import Any, List, Optional

from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict

from .locations import repo_root, resume_run_dir

log = logging.getLogger(__name__)


LOWER_IS_BETTER = ("mpjpe",)  # evaluation metrics to minimise; every other (ap*, map, recall*, pcp*) is maximised


def metric_mode(metric: str) -> str:
    """``min`` for a metric where lower is better (``val/CMU0/mpjpe``, ``mpjpe``), else ``max``."""
    return "min" if str(metric).rsplit("/", 1)[-1] in LOWER_IS_BETTER else "max"


def sweep_dir(resume: Any, parent: str, stamp: str) -> str:
    """The multirun directory: ``<parent>/<stamp>``, or with ``resume`` true the latest existing
    ``<parent>/*`` (a resumed sweep continues in its own directory)."""
    from pathlib import Path

    if str(resume).lower() in ("true", "1", "yes"):
        earlier = sorted(p for p in Path(parent).glob("*") if p.is_dir())
        if not earlier:
            raise ValueError(f"resume=true: no earlier sweep in {parent}")
        return str(earlier[-1])
    return f"{parent}/{stamp}"


def make_dir(path: str) -> str:
    """``path``, created (the Optuna storage file lives in the sweep directory, which the
    sweeper opens before the launcher creates it)."""
    from pathlib import Path

    Path(str(path)).mkdir(parents=True, exist_ok=True)
    return str(path)


def _register_resolvers() -> None:
    if not OmegaConf.has_resolver("mvgformer.mode"):  # the ModelCheckpoint mode of a metric
        OmegaConf.register_new_resolver("mvgformer.mode", metric_mode)
    if not OmegaConf.has_resolver("mvgformer.direction"):  # the Optuna direction of a mode
        OmegaConf.register_new_resolver("mvgformer.direction", lambda mode: {"min": "minimize"}.get(mode, "maximize"))
    if not OmegaConf.has_resolver("mvgformer.root"):
        OmegaConf.register_new_resolver("mvgformer.root", lambda: str(repo_root()))
    if not OmegaConf.has_resolver("mvgformer.run_dir"):
        OmegaConf.register_new_resolver("mvgformer.run_dir", resume_run_dir)
    if not OmegaConf.has_resolver("mvgformer.sweep_dir"):  # resume=true: the latest sweep of the name
        OmegaConf.register_new_resolver("mvgformer.sweep_dir", sweep_dir)
    if not OmegaConf.has_resolver("mvgformer.mkdir"):  # a folder that must exist before Hydra makes it
        OmegaConf.register_new_resolver("mvgformer.mkdir", make_dir)
    if not OmegaConf.has_resolver("mvgformer.job_subdir"):  # a sweep job's directory, by its overrides
        from .sweep_jobs import job_subdir

        OmegaConf.register_new_resolver("mvgformer.job_subdir", job_subdir)
    if not OmegaConf.has_resolver("mvgformer.panoptic_sequences"):  # the reader's published lists
        OmegaConf.register_new_resolver("mvgformer.panoptic_sequences", panoptic_sequences)
    if not OmegaConf.has_resolver("mvgformer.predict_dir"):  # predict: the unfinished run of this command
        from .predict_resume import predict_run_dir

        OmegaConf.register_new_resolver("mvgformer.predict_dir", predict_run_dir)


def panoptic_sequences(split: str) -> List[str]:
    """The published Panoptic ``train`` / ``validation`` sequences (the reader's constants, the
    one place they are written; configs use ``${mvgformer.panoptic_sequences:validation}``)."""
    from ..data.panoptic import TRAIN_SEQUENCES, VALIDATION_SEQUENCES

    lists = {"train": TRAIN_SEQUENCES, "validation": VALIDATION_SEQUENCES}
    if split not in lists:
        raise ValueError(f"mvgformer.panoptic_sequences: unknown split '{split}' (train, validation)")
    return list(lists[split])


#: Trainer arguments that are objects (given in code, never in a trainer config)
TRAINER_OBJECT_ARGS = ("logger", "callbacks", "plugins", "profiler", "model_registry")


def lightning_trainer_defaults() -> dict:
    """``lightning.pytorch.Trainer``'s own arguments and defaults, read from its signature,
    plus ``_target_``: the config ``trainer/lightning`` that every trainer config extends, so
    the files in ``conf/trainer/`` state only what differs while every argument stays
    overridable from the command line (``trainer.fast_dev_run=true``)."""
    import inspect

    import lightning as L

    out = {"_target_": "lightning.pytorch.Trainer"}
    for name, param in inspect.signature(L.Trainer.__init__).parameters.items():
        if name == "self" or name in TRAINER_OBJECT_ARGS or param.default is inspect.Parameter.empty:
            continue
        if param.default is None or isinstance(param.default, (bool, int, float, str)):
            out[name] = param.default
    return out


def register_config_store() -> None:
    """What composing the configs needs beyond ``conf/``: the ``mvgformer.*`` resolvers (every
    config, ``trainer/lightning`` included, is a file, so Hydra's plain compose API works with
    no import; resolving the ``mvgformer.*`` interpolations needs ``import mvgformer``)."""
    _register_resolvers()


def lightning_config_text() -> str:
    """The text of ``conf/trainer/lightning.yaml`` for the installed Lightning."""
    import yaml

    header = (
        "# lightning.pytorch.Trainer's own arguments with Lightning's own defaults (its signature; the\n"
        "# object arguments logger, callbacks, plugins, profiler, model_registry are given in code), plus\n"
        "# _target_. Every conf/trainer file extends it and states only what differs, so every Trainer\n"
        "# argument stays overridable (trainer.fast_dev_run=true). A file, so Hydra's plain compose API\n"
        "# finds it with no import; tests/tasks/test_configs.py keeps it equal to the installed Lightning's\n"
        "# signature (regenerate: python -m mvgformer.tasks.lightning_config).\n"
    )
    return header + yaml.safe_dump(lightning_trainer_defaults(), sort_keys=False)


def plain(node: Any) -> Any:
    """OmegaConf containers -> plain Python (resolved); other values unchanged."""
    if isinstance(node, (DictConfig, ListConfig)):
        return OmegaConf.to_container(node, resolve=True)
    return node


def resolved(cfg: DictConfig) -> DictConfig:
    """A resolved copy of ``cfg`` without the ``hydra`` node."""
    data = {}
    for key in cfg:
        if key == "hydra":
            continue
        value = cfg[key]  # interpolations resolve against the whole config (hydra included)
        data[key] = (
            OmegaConf.to_container(value, resolve=True) if isinstance(value, (DictConfig, ListConfig)) else value
        )
    return OmegaConf.create(data)


def set_value(cfg: DictConfig, key: str, value: Any) -> None:
    """``cfg[key] = value`` (dotted key) even in a struct config."""
    with open_dict(cfg):
        OmegaConf.update(cfg, key, value, merge=False, force_add=True)


def _has_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:  # a parent package is missing
        return False


def _available(requires: Any) -> bool:
    names = [requires] if isinstance(requires, str) else list(requires or [])
    return not names or any(_has_module(n) for n in names)


def instantiate_group(group: Optional[DictConfig], what: str) -> List[Any]:
    """Instantiate every ``_target_`` entry of a ``callbacks`` / ``logger`` group.

    An entry may carry ``_requires_`` (module names, any of which must be importable, e.g.
    ``[tensorboard, tensorboardX]``); without them the entry is skipped with a log line.
    A ``null`` entry is skipped (``callbacks.progress_bar=null`` switches one off).
    """
    from hydra.utils import instantiate

    objects: List[Any] = []
    if not group:
        return objects
    if not isinstance(group, DictConfig):
        raise TypeError(f"{what} config must be a mapping name -> config, got {type(group).__name__}")
    for name, entry in group.items():
        if entry is None:
            continue
        if not isinstance(entry, DictConfig) or "_target_" not in entry:
            raise ValueError(f"{what}.{name}: expected a config with _target_, got {entry!r}")
        entry = OmegaConf.to_container(entry, resolve=True)
        requires = entry.pop("_requires_", None)
        if not _available(requires):
            log.info("%s.%s skipped: none of %s is installed", what, name, requires)
            continue
        objects.append(instantiate(entry, _convert_="all"))
    return objects


_register_resolvers()
