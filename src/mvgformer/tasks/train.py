"""``mvgformer-train``: train MVGFormer, test the best checkpoint, write ``metrics.json``.

A Hydra app on ``conf/train.yaml``. Steps: backbone weights (cached pre-training, see
:mod:`.pretrain`), seed, data / model / callbacks / loggers / trainer from the config, fit,
test the best checkpoint (``val/<val_set>/<monitor_metric>``, MPJPE by default) on every
evaluation set, ``metrics.json`` (a flat dict: ``test/<set>/<metric>``, ``best/<monitor>``,
``objective``, timings), and the optimised metric (the best checkpoint's, by default) returned to a sweeper.

    mvgformer-train                                   # the CPU main job (synthetic, CMU0)
    mvgformer-train debug=fdr                         # one batch of everything
    mvgformer-train experiment=paper trainer=gpu      # the published settings
    mvgformer-train ckpt_path=RUN/checkpoints/last.ckpt   # resume RUN in place
    mvgformer-train sweep=queries                     # a multirun of conf/sweep/queries.yaml
"""

from __future__ import annotations

import logging
import math
import os
import time
import traceback
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

from omegaconf import DictConfig

from .checkpoint import SafeCheckpoint, check_fits, load_checkpoint, load_module_weights
from .config_tools import instantiate_group, plain, resolved, set_value
from .ddp import hand_over_to_ddp_children
from .hydra_app import hydra_app, is_multirun, quiet_known_warnings
from .locations import output_dir
from .pretrain import ensure_backbone, read_backbone_weights
from .reporting import write_json

log = logging.getLogger(__name__)

ERROR_FILE = "error.json"
METRICS_FILE = "metrics.json"


def _metric_dict(metrics: Dict[str, Any], prefix: str) -> Dict[str, float]:
    return {k: float(v) for k, v in metrics.items() if k.startswith(prefix)}


def _monitor_checkpoint(trainer) -> Optional[Any]:
    """The ModelCheckpoint that monitors a metric (the best-model one), if any."""
    from lightning.pytorch.callbacks import ModelCheckpoint

    for cb in trainer.callbacks:
        if isinstance(cb, ModelCheckpoint) and cb.monitor:
            return cb
    return None


def train(cfg: DictConfig) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Run one training job; returns (metrics, objects)."""
    import lightning as L
    from hydra.utils import instantiate

    quiet_known_warnings()
    tic = time.perf_counter()
    out = output_dir(cfg)
    metrics: Dict[str, Any] = {}

    weights = ensure_backbone(cfg, out)
    metrics["time/pretrain_s"] = time.perf_counter() - tic
    if weights is not None:  # DDP child ranks load the same file instead of pre-training
        set_value(cfg, "pretrain.weights", str(weights))

    L.seed_everything(int(cfg.seed), workers=True)
    datamodule = instantiate(cfg.data)
    names = datamodule.eval_set_names
    on_test = getattr(datamodule, "validated_on_test", [])
    if on_test and cfg.get("train", True):
        log.info(
            "validation (model selection) on the test frames of %s: the published protocol of real data; "
            "data.val_sets.<set>={seed: N} validates on other frames",
            ", ".join(on_test),
        )
    if cfg.val_set not in names:
        raise ValueError(
            f"val_set='{cfg.val_set}' is not an evaluation set of the data config; sets: {names} "
            f"(set val_set=<one of them>)"
        )
    model = instantiate(cfg.model, eval_sets=names)
    if weights is not None:
        load_module_weights(model.net.backbone, read_backbone_weights(weights), f"backbone weights {weights}")
    if cfg.get("init_ckpt"):
        init = load_checkpoint(cfg.init_ckpt)
        load_module_weights(
            model,
            {k: v for k, v in init["state_dict"].items() if not k.startswith(("ap.", "pcp."))},
            f"init_ckpt={cfg.init_ckpt}",
        )
        log.info("weights from init_ckpt=%s", cfg.init_ckpt)
        del init
    if cfg.get("ckpt_path"):
        ckpt = load_checkpoint(cfg.ckpt_path)
        check_fits(model.state_dict(), ckpt["state_dict"], f"ckpt_path={cfg.ckpt_path}")
        del ckpt

    callbacks = instantiate_group(cfg.get("callbacks"), "callbacks")
    if cfg.trainer.get("enable_progress_bar") is False:  # trainer.enable_progress_bar=false wins
        from lightning.pytorch.callbacks import ProgressBar

        callbacks = [c for c in callbacks if not isinstance(c, ProgressBar)]
    callbacks.append(SafeCheckpoint(plain(resolved(cfg))))
    loggers = instantiate_group(cfg.get("logger"), "logger")
    trainer: L.Trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False)

    with hand_over_to_ddp_children(cfg, out):
        fit_tic = time.perf_counter()
        trainable = any(p.requires_grad for p in model.parameters())
        if cfg.get("train", True) and not trainable:
            log.info(
                "the model has no trainable parameters (e.g. model=baseline): no fit; its checkpoint is "
                "written after the test"
            )
        elif cfg.get("train", True):
            trainer.fit(model, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"), weights_only=True)
        metrics["time/fit_s"] = time.perf_counter() - fit_tic
        fit_metrics = dict(trainer.callback_metrics)
        ckpt_cb = _monitor_checkpoint(trainer)
        best_path = ckpt_cb.best_model_path if ckpt_cb is not None else ""
        if ckpt_cb is not None and ckpt_cb.best_model_score is not None:
            metrics[f"best/{ckpt_cb.monitor}"] = float(ckpt_cb.best_model_score)
        if cfg.get("test", True):
            test_tic = time.perf_counter()
            if not best_path:
                log.warning("no best checkpoint (fast_dev_run or no validation): testing the current weights")
            trainer.test(model, datamodule=datamodule, ckpt_path=best_path or None, weights_only=True)
            metrics.update(_metric_dict(trainer.callback_metrics, "test/"))
            metrics["time/test_s"] = time.perf_counter() - test_tic
            if not trainable and ckpt_cb is not None and ckpt_cb.dirpath:  # the fixed model, for mvgformer-eval
                best_path = str(Path(ckpt_cb.dirpath) / f"{ckpt_cb.filename or 'best'}.ckpt")
                trainer.save_checkpoint(best_path)

    metrics.update({"train/global_step": int(trainer.global_step), "train/epochs": int(trainer.current_epoch)})
    if "train/loss" in fit_metrics:
        metrics["train/loss"] = float(fit_metrics["train/loss"])
    metrics["objective"] = objective(cfg, metrics, fit_metrics)
    metrics["time/total_s"] = time.perf_counter() - tic
    if trainer.is_global_zero:
        write_json(out / METRICS_FILE, metrics)
        log.info("metrics: %s", out / METRICS_FILE)
        if best_path:
            log.info("best checkpoint: %s", best_path)
    return metrics, {"model": model, "datamodule": datamodule, "trainer": trainer, "best_checkpoint": best_path}


def objective(cfg: DictConfig, metrics: Dict[str, Any], fit_metrics: Dict[str, Any]) -> float:
    """The optimised metric: the best checkpoint's when it is the monitored one, else the test or
    last validation value; NaN when it was never computed."""
    name = cfg.get("optimized_metric")
    if not name:
        return float("nan")
    test_name = name.replace("val/", "test/", 1)  # a model that was not fit (nothing to train) has test metrics only
    for key in (f"best/{name}", name, test_name):
        if key in metrics:
            return float(metrics[key])
    if name in fit_metrics:
        return float(fit_metrics[name])
    log.warning("optimized_metric '%s' was not computed; returning NaN", name)
    return float("nan")


def resume_job(cfg: DictConfig) -> None:
    """A multirun job started again in its own directory, one that did not finish (a sweep
    started again with ``resume=true`` or ``hydra.sweep.dir=`` an earlier sweep): a failed job
    runs again (its old ``error.json`` kept as ``error.previous.json``), an interrupted one
    resumes from its ``last.ckpt``. Which directory is the job's, and skipping the finished jobs
    without entering their directories, is :mod:`.sweep_jobs`'s (checked before this runs).
    """
    out = Path(str(cfg.paths.output_dir))
    if (out / ERROR_FILE).is_file():
        os.replace(out / ERROR_FILE, out / "error.previous.json")
        log.info("resume: job %s failed before; running it again", out.name)
        return
    last = out / "checkpoints" / "last.ckpt"
    if last.is_file() and not cfg.get("ckpt_path"):
        set_value(cfg, "ckpt_path", str(last))
        log.info("resume: job %s was interrupted; resuming from %s", out.name, last)


def run(cfg: DictConfig) -> float:
    """The Hydra task: train, return the objective. Under a multirun a failing job is recorded
    in ``error.json`` of its own directory and returns NaN, so the other jobs still run; a sweep
    started again in its directory skips each finished job, resumes each interrupted one and
    re-runs each failed one (:mod:`.sweep_jobs`, :func:`resume_job`)."""
    if not is_multirun():
        metrics, _ = train(cfg)
        return metrics["objective"]
    try:
        resume_job(cfg)
        metrics, _ = train(cfg)
        return metrics["objective"]
    except Exception as exc:  # noqa: BLE001 - a sweep goes on with the other jobs
        log.exception("job failed")
        root = exc
        while root.__cause__ is not None:  # Hydra wraps instantiation errors
            root = root.__cause__
        try:  # the job's own directory: sweep_jobs.begin_job checked it before the task started
            write_json(
                Path(str(cfg.paths.output_dir)) / ERROR_FILE,
                {"error": f"{type(root).__name__}: {root}", "traceback": traceback.format_exc()},
            )
        except Exception:  # pragma: no cover - the run dir itself is broken
            log.exception("could not write %s", ERROR_FILE)
        return math.nan


def main() -> None:
    """Console-script entry point (``mvgformer-train``)."""
    hydra_app("train", run)


if __name__ == "__main__":
    main()
