"""``mvgformer-eval``: evaluate a checkpoint on a suite of (dataset x arrangement) sets.

A Hydra app on ``conf/eval.yaml``. The checkpoint carries its model config and its training
run config, so ``mvgformer-eval ckpt=FILE`` needs nothing else: the network is rebuilt from
``hyper_parameters.net`` and the input size is the training run's. A suite (``conf/suite/``)
names sets by source and arrangement; ``conf/sources/`` turns each into the synthetic
template of its source, or the real reader when ``sources.roots.<source>`` is given.

Each set is tested on its own (its own DataModule; PCP sets pad the ground truth to their
actor slots). Outputs: ``metrics.json`` (``test/<set>/<metric>``), ``results.md`` /
``results.csv`` (one row per set) and with ``viz=true`` pictures under ``viz/``.
"""

from __future__ import annotations

import copy
import logging
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import torch
from omegaconf import DictConfig

from .checkpoint import build_module, checkpoint_summary, load_checkpoint, run_config
from .config_tools import plain
from .ddp import hand_over_to_ddp_children, is_global_zero
from .hydra_app import hydra_app, quiet_known_warnings
from .locations import output_dir
from .reporting import echo, markdown_table, write_csv, write_json

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- suites
READER_RIGS = {"PanopticDataset": "panoptic", "ShelfDataset": "shelf", "CampusDataset": "campus"}


def dataset_rig(spec: Mapping[str, Any]) -> Optional[str]:
    """The rig a dataset config renders or reads (``panoptic`` / ``shelf`` / ``campus``), if known."""
    if spec.get("rig") is not None:
        return str(spec["rig"])
    return READER_RIGS.get(str(spec.get("_target_", "")).rsplit(".", 1)[-1])


def training_space(ckpt: Mapping[str, Any]) -> Tuple[Optional[str], Optional[Dict[str, Any]]]:
    """(training rig, training capture space ``{center, size}`` or None) from the checkpoint's run config."""
    data = run_config(ckpt).get("data") or {}
    train = data.get("train") or {}
    space = train.get("space") or (data.get("shared") or {}).get("space")
    return dataset_rig(train), (dict(space) if space else None)


SPACE_MODES = ("auto", "training")


def _set_space(
    spec: Dict[str, Any],
    source: str,
    sources: Mapping[str, Any],
    train: Tuple[Optional[str], Optional[Mapping[str, Any]]],
) -> None:
    """Give a set's config the query-grid space chosen by ``sources.space`` (see conf/sources).

    ``auto`` (or null) leaves the set its own space: a synthetic set carries the space its
    people move in (``people_space`` of the placement area: the packaged rigs' people areas, a
    user rig's well-seen floor), a reader the published space; only a set of the checkpoint's
    training rig gets the training run's space as given (for the Panoptic people area the same
    box; given explicitly, it also centres the rendered room, so the suite's frames equal the
    training run's test frames). ``training`` gives every set the
    checkpoint's training-space size around the rig's people (the rule before rigs carried their
    own spaces); a mapping ``{center, size}`` gives every set that space.
    """
    if "space" in spec:
        return
    mode = sources.get("space", "auto")
    if mode is None or mode == "auto":
        rig, space = train
        if space is not None and rig == source:
            spec["space"] = dict(space)
        return
    centre = (sources.get("centers") or {}).get(source)
    if centre is None and spec.get("rig") is not None and Path(str(spec["rig"])).exists():
        centre = user_rig_centre(spec, train[1])
    if mode == "training":
        rig, space = train
        if space is None:
            return
        if rig == source:
            spec["space"] = dict(space)
        elif centre is not None:
            spec["space"] = {"center": list(centre), "size": list(space["size"])}
    elif isinstance(mode, Mapping) and "size" in mode:
        spec["space"] = {"center": list(mode.get("center") or centre), "size": list(mode["size"])}
    else:
        raise ValueError(f"sources.space must be auto, training, null or {{center, size}}, got {mode!r}")


def rig_centre(cameras: Sequence[Any], train_space: Optional[Mapping[str, Any]]) -> List[float]:
    """Where a rig's query grid goes: (x, y) of the point closest to all its optical axes (the
    origin for a single camera), z of the training space's centre (1 m without one); the world
    has z up, floor at z = 0."""
    from ..geometry import axes_meeting_point

    point = axes_meeting_point(cameras) if len(cameras) >= 2 else [0.0, 0.0, 0.0]
    z = float(train_space["center"][2]) if train_space else 1000.0
    return [float(point[0]), float(point[1]), z]


def user_rig_centre(spec: Mapping[str, Any], train_space: Optional[Mapping[str, Any]]) -> List[float]:
    """:func:`rig_centre` of a suite set's calibration file (``spec["rig"]``)."""
    from ..geometry import load_calibration

    size = spec.get("rig_image_size")
    return rig_centre(load_calibration(str(spec["rig"]), image_size=tuple(size) if size else None), train_space)


def build_suite_sets(
    suite: Mapping[str, Any],
    sources: Mapping[str, Any],
    train: Tuple[Optional[str], Optional[Mapping[str, Any]]] = (None, None),
) -> Dict[str, Dict[str, Any]]:
    """Dataset configs of a suite: name -> config with ``_target_`` (see ``conf/sources``).

    A set ``{source: S, cameras: A, **extra}`` is ``sources.real[S]`` when ``sources.roots[S]``
    is set, else ``sources.synthetic[S]``, with ``cameras: A`` and ``extra`` merged over it, and
    the query-grid ``space`` of ``sources.space`` (``train``: the checkpoint's rig and space).
    """
    suite, sources = plain(suite), plain(sources)
    out: Dict[str, Dict[str, Any]] = {}
    for name, entry in (suite.get("sets") or {}).items():
        entry = dict(entry or {})
        source = entry.pop("source", None)
        if "_target_" in entry:  # a full dataset config
            out[name] = entry
            continue
        if source not in (sources.get("synthetic") or {}):
            raise ValueError(
                f"suite set '{name}': unknown source '{source}'; sources: {sorted(sources.get('synthetic') or {})}"
            )
        real = (sources.get("roots") or {}).get(source)
        spec = copy.deepcopy(sources["real"][source] if real else sources["synthetic"][source])
        spec.update(entry)
        if not spec.get("rig") and source == "user":
            raise ValueError(f"suite set '{name}': source 'user' needs rig=<calibration file>")
        _set_space(spec, source, sources, train)
        if source == "user":
            warn_if_tilted(spec)
        out[name] = spec
    if not out:
        raise ValueError(f"suite '{suite.get('name')}' has no sets")
    return out


def warn_if_tilted(spec: Mapping[str, Any]) -> Optional[str]:
    """Log (and return) a warning naming a user rig's file when its world is not z-up."""
    from ..geometry import load_calibration
    from ..geometry.alignment import tilt_warning

    if spec.get("rig") is None or not Path(str(spec["rig"])).exists():
        return None
    size = spec.get("rig_image_size")
    warning = tilt_warning(
        load_calibration(str(spec["rig"]), image_size=tuple(size) if size else None), str(spec["rig"])
    )
    if warning:
        log.warning(warning)
    return warning


def is_real(spec: Mapping[str, Any]) -> bool:
    """Whether a dataset config reads recorded data: its ``_target_`` is not one of the synthetic
    datasets (the rendered :class:`~mvgformer.data.SyntheticMultiViewDataset` and the
    rig-randomized :class:`~mvgformer.data.AnyRigDataset`, or a subclass)."""
    import importlib

    from ..data import AnyRigDataset, SyntheticMultiViewDataset

    target = str(spec.get("_target_", ""))
    module, _, name = target.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name, None) if module else None
    except ImportError:
        cls = None
    if not isinstance(cls, type):  # an unresolvable target: judged by its name
        return "Synthetic" not in target and "AnyRig" not in target
    return not issubclass(cls, (SyntheticMultiViewDataset, AnyRigDataset))


def _num_views(spec: Mapping[str, Any]) -> Optional[int]:
    from ..data.arrangements import load_arrangement

    try:
        if spec.get("cameras") is not None:
            return load_arrangement(spec["cameras"]).num_views
        if spec.get("rig") is not None and Path(str(spec["rig"])).exists():  # a user rig: all its cameras
            from ..geometry import load_calibration

            size = spec.get("rig_image_size")
            return len(load_calibration(str(spec["rig"]), image_size=tuple(size) if size else None))
        return None
    except Exception:  # the dataset reports its own errors later
        return None


# ----------------------------------------------------------------------------- evaluation
def postprocess_overrides(cfg: DictConfig) -> Dict[str, Any]:
    """The ``postprocess`` entries set on the command line (null keeps the checkpoint's value)."""
    return {k: v for k, v in (plain(cfg.get("postprocess")) or {}).items() if v is not None}


def network_overrides(cfg: DictConfig, ckpt: Mapping[str, Any]) -> Optional[Dict[str, Any]]:
    """The network config to build, or None for the checkpoint's own: ``cfg.model.net`` (a
    config to check the weights against) and the evaluation-time settings ``eval_layers``,
    ``final_step`` and ``net_overrides`` (any other ``model.net`` entry) laid over it."""
    net = plain(cfg.model.net) if cfg.get("model") is not None and cfg.model.get("net") is not None else None
    extra = dict(plain(cfg.get("net_overrides")) or {})
    if cfg.get("eval_layers") is not None:  # run the refinement longer than it was trained
        extra["eval_layers"] = int(cfg.eval_layers)
    if cfg.get("final_step") is not None:  # the learning-free last step (model.net.final_step)
        extra["final_step"] = str(cfg.final_step)
    if not extra:
        return net
    return {**(net or dict(ckpt["hyper_parameters"]["net"])), **extra}


def training_input_size(ckpt: Mapping[str, Any]) -> Optional[List[int]]:
    """The network input size [W, H] the checkpoint was trained at (its run config), or None."""
    shared = (run_config(ckpt).get("data") or {}).get("shared") or {}
    size = shared.get("input_size")
    return list(size) if size else None


def evaluate_checkpoint(cfg: DictConfig, ckpt_path: str, out: Path, trainer=None) -> Dict[str, float]:
    """Test one checkpoint on every set of ``cfg.suite``; returns ``test/<set>/<metric>``.

    With ``cfg.viz`` also writes pictures under ``out/viz``.
    """
    from ..data import MultiViewDataModule

    quiet_known_warnings()
    ckpt = load_checkpoint(ckpt_path)
    for line in checkpoint_summary(ckpt):
        log.info("%s: %s", ckpt_path, line)
    sets = build_suite_sets(cfg.suite, cfg.sources, training_space(ckpt))
    pcp_sets = set(plain(cfg.suite.get("pcp_sets")) or [])
    actors = plain(cfg.sources.get("actors")) or {}
    size = plain(cfg.get("input_size")) or training_input_size(ckpt)
    shared = {"input_size": size} if size else {}
    net = network_overrides(cfg, ckpt)
    if trainer is None:
        from hydra.utils import instantiate

        trainer = instantiate(cfg.trainer, logger=False, enable_checkpointing=False, callbacks=[])
    metrics: Dict[str, float] = {}
    for name, spec in sets.items():
        pcp = name in pcp_sets
        n_actors = int(actors.get(name, actors.get(spec.get("rig", ""), 4))) if pcp else None
        module = build_module(
            ckpt,
            [name],
            net=net,
            postprocess=postprocess_overrides(cfg),
            pcp_sets=[name] if pcp else [],
            pcp_actors=n_actors,
            where=str(ckpt_path),
        )
        datamodule = MultiViewDataModule(
            eval_sets={name: spec},
            shared=shared,
            eval_batch_size=int(cfg.batch_size),
            num_workers=int(cfg.num_workers),
            max_people=n_actors,
        )
        tic = time.perf_counter()
        trainer.test(module, datamodule=datamodule, verbose=False)
        found = {k: float(v) for k, v in trainer.callback_metrics.items() if k.startswith(f"test/{name}/")}
        metrics.update(found)
        log.info("%s: %d metrics in %.1f s", name, len(found), time.perf_counter() - tic)
        if cfg.get("viz") and trainer.is_global_zero and (cfg.get("viz_sets") is None or name in cfg.viz_sets):
            write_pictures(module, datamodule, name, out / "viz", int(cfg.get("viz_frames", 2)))
    return metrics


@torch.no_grad()
def write_pictures(module, datamodule, name: str, out_dir: Path, frames: int) -> List[Path]:
    """Pictures of the first ``frames`` frames of one set (:func:`mvgformer.viz.write_frame_pictures`)."""
    from ..data.collate import PadCollate
    from ..viz import write_frame_pictures

    datamodule.setup("test")
    dataset = datamodule.eval_datasets[name]
    module = module.cpu().eval()
    paths: List[Path] = []
    for i in range(min(frames, len(dataset))):
        batch = PadCollate(datamodule.max_people)([dataset[i]])
        pred = module.predict_poses(batch)
        paths += write_frame_pictures(batch, pred, out_dir, f"{name}_{i:04d}")
    log.info("%s: %d pictures in %s", name, len(paths), out_dir)
    return paths


# ----------------------------------------------------------------------------- tables
def results_rows(
    metrics: Mapping[str, float],
    set_names: Sequence[str],
    columns: Sequence[str],
    specs: Optional[Mapping[str, Mapping[str, Any]]] = None,
) -> Tuple[List[str], List[List[Any]]]:
    """A table: one row per set (set, data, views, then the metrics)."""
    header = ["set", "data", "views"] + list(columns)
    rows = []
    for name in set_names:
        spec = (specs or {}).get(name, {})
        data = "real" if spec and is_real(spec) else "synthetic"
        rows.append(
            [name, data, _num_views(spec) if spec else None] + [metrics.get(f"test/{name}/{c}") for c in columns]
        )
    return header, rows


def write_results(metrics: Mapping[str, float], cfg: DictConfig, out: Path, title: str) -> str:
    """``metrics.json``, ``results.md`` and ``results.csv``; returns the markdown."""
    specs = build_suite_sets(cfg.suite, cfg.sources)
    columns = list(plain(cfg.table_metrics))
    if any(f"test/{n}/pcp" in metrics for n in specs) and "pcp" not in columns:
        columns.append("pcp")
    header, rows = results_rows(metrics, list(specs), columns, specs)
    write_json(out / "metrics.json", metrics)
    write_csv(out / "results.csv", header, rows)
    text = (
        f"# {title}\n\n"
        + markdown_table(header, rows)
        + "\nAP and recall are fractions in [0, 1]; MPJPE in mm; PCP in [0, 1] (Shelf / Campus protocol).\n"
    )
    (out / "results.md").write_text(text)
    return text


def run(cfg: DictConfig) -> Dict[str, float]:
    """The Hydra task: evaluate ``cfg.ckpt`` on ``cfg.suite``."""
    out = output_dir(cfg)
    with hand_over_to_ddp_children(cfg, out):
        metrics = evaluate_checkpoint(cfg, str(cfg.ckpt), out)
    if is_global_zero():
        text = write_results(metrics, cfg, out, f"{cfg.suite.get('name', 'suite')}: {cfg.ckpt}")
        echo(text)
        log.info("results: %s", out / "results.md")
    return metrics


def main() -> None:
    """Console-script entry point (``mvgformer-eval``)."""
    hydra_app("eval", run)


if __name__ == "__main__":
    main()
