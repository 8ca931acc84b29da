"""The packaged pre-trained MVGFormer: ``ckpt=packaged`` in eval, suite, compare and predict.

One checkpoint ships as package data (``resources/models/mvgformer_anyrig.ckpt``, about 2 MB):
the CPU model trained on rig-randomized frames (``mvgformer-train experiment=anyrig``), so it
runs on any calibrated rig without training. It is an ordinary mvgformer checkpoint slimmed to
what evaluation needs (``state_dict``, ``hyper_parameters``, the run config; no optimizer or
loop states) with its floating-point weights stored in float16 and read back as float32. The
metadata beside it (``mvgformer_anyrig.json``) records the run config, the commit, the exact
command, the frames, the wall clock and the measured metrics per suite set; it is written by
``benchmarks/package_model.py``. Nothing is downloaded: a missing file is an error that says
how to make one.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any, Dict, Mapping, Union

import torch

from ..checkpoint_format import is_metric_state

PACKAGED_NAME = "packaged"
STORAGE_KEY = "storage_dtype"


def packaged_model_path() -> Path:
    """Where the packaged checkpoint lies (inside the installed package)."""
    return Path(str(resources.files("mvgformer") / "resources" / "models" / "mvgformer_anyrig.ckpt"))


def packaged_metadata_path() -> Path:
    return packaged_model_path().with_suffix(".json")


def is_packaged(path: Union[str, Path]) -> bool:
    """Whether ``path`` names the packaged model (``packaged``, not a file of that name)."""
    return str(path) == PACKAGED_NAME and not Path(PACKAGED_NAME).exists()


def resolve_checkpoint_path(path: Union[str, Path]) -> Path:
    """``packaged`` -> the packaged checkpoint's file; any other value as a path.

    Raises:
        FileNotFoundError: ``packaged`` but the package holds no model (naming how to make one).
    """
    if not is_packaged(path):
        return Path(path).expanduser()
    file = packaged_model_path()
    if not file.is_file():
        raise FileNotFoundError(
            f"ckpt=packaged: the package holds no pre-trained model ({file}); train one with "
            "`mvgformer-train experiment=anyrig` and package it with `python benchmarks/package_model.py RUN`"
        )
    return file


def packaged_metadata() -> Dict[str, Any]:
    """The packaged model's metadata (config, commit, command, frames, time, metrics per set)."""
    path = packaged_metadata_path()
    if not path.is_file():
        raise FileNotFoundError(f"the packaged model's metadata is missing: {path}")
    return json.loads(path.read_text())


def slim_checkpoint(ckpt: Mapping[str, Any], dtype: torch.dtype = torch.float16) -> Dict[str, Any]:
    """What evaluation needs of a training checkpoint, floating weights stored as ``dtype``.

    Args:
        ckpt: a loaded mvgformer checkpoint (``state_dict``, ``hyper_parameters``, ``mvgformer``).
    Returns:
        A checkpoint dict whose ``mvgformer`` entry records ``storage_dtype``.
    """
    state = {
        k: (v.to(dtype) if v.is_floating_point() else v).clone()
        for k, v in ckpt["state_dict"].items()
        if not is_metric_state(k)
    }
    meta = dict(ckpt.get("mvgformer") or {})
    meta[STORAGE_KEY] = str(dtype).replace("torch.", "")
    return {"state_dict": state, "hyper_parameters": dict(ckpt["hyper_parameters"]), "mvgformer": meta}


def restore_precision(ckpt: Dict[str, Any]) -> Dict[str, Any]:
    """A checkpoint stored in reduced precision (:func:`slim_checkpoint`) with float32 weights."""
    meta = ckpt.get("mvgformer") or {}
    if meta.get(STORAGE_KEY) not in (None, "float32"):
        ckpt["state_dict"] = {k: (v.float() if v.is_floating_point() else v) for k, v in ckpt["state_dict"].items()}
    return ckpt
