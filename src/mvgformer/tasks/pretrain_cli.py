"""``mvgformer-pretrain``: pre-train the backbone on 2D heatmaps into a weights file with metadata.

A Hydra app on ``conf/pretrain_backbone.yaml``. It runs the same pre-training as the one
``mvgformer-train`` caches (:func:`.pretrain.pretrain_backbone`), then writes ``out`` (the
backbone state dict; float16 storage with ``fp16=true``) and ``out.json`` (see
:func:`write_backbone`). This is how the packaged CPU backbone is made::

    mvgformer-pretrain out=src/mvgformer/resources/backbones/pose_resnet_cpu.pt
"""

from __future__ import annotations

import datetime
import json
import logging
import shlex
import sys
from pathlib import Path
from typing import Any, Dict, Mapping

import torch
from omegaconf import DictConfig

from .checkpoint import save_weights
from .config_tools import plain
from .hydra_app import hydra_app, quiet_known_warnings
from .pretrain import pretrain_backbone, pretrain_dataset, pretrain_precision
from .provenance import git_commit

log = logging.getLogger(__name__)


def write_backbone(path: Path, state: Mapping[str, torch.Tensor], meta: Dict[str, Any], fp16: bool = True) -> None:
    """Write a backbone state dict (``{"state_dict": ...}``, float tensors as float16 when
    ``fp16``) and its metadata ``path.with_suffix(".json")``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: (v.half() if fp16 and v.is_floating_point() else v) for k, v in state.items()}
    save_weights(path, {"state_dict": state})
    path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=str) + "\n")


def run(cfg: DictConfig) -> Dict[str, Any]:
    """Pre-train, measure, write; returns the metadata."""
    from hydra.utils import instantiate

    from ..model.backbone_eval import CHECK_SEED, rig_errors

    quiet_known_warnings()
    out = Path(str(cfg.out)).expanduser().resolve()
    run_dir = out.parent if not cfg.get("paths") else Path(str(cfg.paths.output_dir))
    backbone = plain(cfg.model.net.backbone)
    pre = cfg.pretrain
    started = datetime.datetime.now(datetime.timezone.utc)
    commit = git_commit()  # before training: the tree may change while it runs
    result = pretrain_backbone(backbone, pre, run_dir)
    state = result.pop("state_dict")
    meta: Dict[str, Any] = {
        "backbone": {k: v for k, v in backbone.items() if k != "frozen"},
        "pretrain": {**{k: v for k, v in plain(pre).items() if k != "data"}, "precision": pretrain_precision(pre)},
        "data": pretrain_dataset(pre),
        "input_size": plain(pre.data.shared).get("input_size") if pre.data.get("shared") else None,
        "commit": commit,
        "command": " ".join(["mvgformer-pretrain", *map(shlex.quote, sys.argv[1:])]),
        "started_utc": started.isoformat(timespec="seconds"),
        "torch": torch.__version__,
        "time_s": round(result["time_s"], 1),
        "steps": result["steps"],
        "final_loss": result["loss"],
        "storage": "float16" if cfg.fp16 else "float32",
    }
    frames = int(cfg.get("check_frames", 0))
    if frames > 0:  # measured on the weights as stored
        net = instantiate({**backbone, "frozen": True}, _convert_="all")
        net.load_state_dict(
            {k: (v.half().float() if cfg.fp16 and v.is_floating_point() else v) for k, v in state.items()}
        )
        size = meta["input_size"] or [320, 192]
        meta["check"] = {
            "seed": CHECK_SEED,
            "frames_per_set": frames,
            "input_size": size,
            "sets": rig_errors(net, frames, CHECK_SEED, size),
        }
        for name, e in meta["check"]["sets"].items():
            log.info(
                "2D error %s: median %.2f px, p90 %.2f px (%d joints)", name, e["median_px"], e["p90_px"], e["joints"]
            )
    write_backbone(out, state, meta, bool(cfg.fp16))
    print(f"mvgformer-pretrain: {result['steps']} steps in {result['time_s']:.0f} s -> {out}")
    return meta


def main() -> None:
    """Console-script entry point."""
    hydra_app("pretrain_backbone", run)


if __name__ == "__main__":
    main()
