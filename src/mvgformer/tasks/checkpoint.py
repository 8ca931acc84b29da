"""Safe checkpoints: only tensors and plain Python values, the model config as a plain dict.

A training checkpoint is Lightning's (``state_dict``, ``hyper_parameters`` from
:class:`~mvgformer.lit.MVGFormerModule`, loops, optimizer and scheduler states, callback
states) plus an ``mvgformer`` entry written by :class:`SafeCheckpoint`: the format version and
the resolved run config (a plain dict). :class:`SafeCheckpoint` also converts whatever is not
plain (OmegaConf containers, paths, numpy values) and refuses anything else, so every
checkpoint loads with ``torch.load(path, weights_only=True)`` and ``mvgformer-eval ckpt=...``
needs nothing but the file.

:func:`load_checkpoint` gives a clear :class:`CheckpointError` for a missing, corrupt or
foreign file; :func:`check_fits` a :class:`CheckpointMismatchError` listing the missing,
unexpected and wrongly shaped keys when a checkpoint does not fit a model.
"""

from __future__ import annotations

import collections
import enum
import os
import pickle
import re
import zipfile
from pathlib import Path, PurePath
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import lightning as L
import torch
from omegaconf import DictConfig, ListConfig, OmegaConf
from torch import Tensor, nn

from ..checkpoint_format import FORMAT_VERSION, KEY, is_metric_state

PathLike = Union[str, os.PathLike]


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read or is not an mvgformer checkpoint."""


class CheckpointMismatchError(CheckpointError):
    """A checkpoint whose weights do not fit the model built from the requested config."""

    def __init__(
        self,
        where: str,
        missing: Sequence[str],
        unexpected: Sequence[str],
        shapes: Sequence[Tuple[str, Tuple[int, ...], Tuple[int, ...]]],
    ):
        self.missing, self.unexpected, self.shapes = list(missing), list(unexpected), list(shapes)
        lines = [f"{where}: the checkpoint does not fit the requested model config"]
        if self.shapes:
            lines.append(f"  keys with another shape ({len(self.shapes)}), checkpoint vs model:")
            lines += [f"    {k}: {tuple(a)} vs {tuple(b)}" for k, a, b in self.shapes]
        if self.missing:
            lines.append(f"  keys the model has and the checkpoint lacks ({len(self.missing)}):")
            lines += [f"    {k}" for k in self.missing]
        if self.unexpected:
            lines.append(f"  keys the checkpoint has and the model lacks ({len(self.unexpected)}):")
            lines += [f"    {k}" for k in self.unexpected]
        lines.append("  (evaluate with the checkpoint's own model config: leave out model overrides)")
        super().__init__("\n".join(lines))


# ----------------------------------------------------------------------------- plain values
_SCALARS = (str, int, float, bool, type(None), bytes, complex)


def to_plain(obj: Any, where: str = "checkpoint") -> Any:
    """A copy of ``obj`` holding only what ``torch.load(weights_only=True)`` reads.

    OmegaConf containers become dicts / lists, paths strings, numpy scalars / arrays Python
    numbers / tensors, enums their value; dicts (incl. ``OrderedDict`` and ``Counter``), lists,
    tuples, sets, tensors, ``torch.Size`` / dtypes / devices and scalars are kept.

    Raises:
        CheckpointError: naming the entry holding anything else.
    """
    if isinstance(obj, (DictConfig, ListConfig)):
        return to_plain(OmegaConf.to_container(obj, resolve=True), where)
    if isinstance(obj, (Tensor, torch.Size, torch.dtype, torch.device)) or isinstance(obj, _SCALARS):
        return obj
    if isinstance(obj, enum.Enum):
        return to_plain(obj.value, where)
    if isinstance(obj, PurePath):
        return str(obj)
    if type(obj).__module__ == "numpy":
        return torch.from_numpy(obj.copy()) if hasattr(obj, "shape") and obj.shape else obj.item()
    if isinstance(obj, collections.Counter):
        return collections.Counter({to_plain(k, where): v for k, v in obj.items()})
    if isinstance(obj, collections.OrderedDict):
        return collections.OrderedDict((k, to_plain(v, f"{where}[{k!r}]")) for k, v in obj.items())
    if isinstance(obj, Mapping):
        return {to_plain(k, where): to_plain(v, f"{where}[{k!r}]") for k, v in obj.items()}
    if isinstance(obj, tuple) and not hasattr(obj, "_fields"):
        return tuple(to_plain(v, f"{where}[{i}]") for i, v in enumerate(obj))
    if isinstance(obj, (list, tuple)):  # lists and named tuples
        return [to_plain(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, (set, frozenset)):
        return {to_plain(v, where) for v in obj}
    raise CheckpointError(
        f"{where}: a {type(obj).__module__}.{type(obj).__qualname__} cannot be stored in a "
        f"safe checkpoint (only tensors and plain Python values)"
    )


class SafeCheckpoint(L.Callback):
    """Adds the run config and the training commit to every checkpoint and keeps it plain.

    Args:
        run_config: the resolved run config (plain dict) stored under ``checkpoint["mvgformer"]``.
        commit: the git commit the run trains at, stored beside it (None: the checkout's commit
            when the callback is made, i.e. when training starts; :func:`.provenance.git_commit`).
    """

    def __init__(self, run_config: Optional[Mapping[str, Any]] = None, commit: Optional[str] = None):
        from .provenance import git_commit

        self.run_config = to_plain(dict(run_config or {}), "run_config")
        self.commit = git_commit() if commit is None else str(commit)

    def on_save_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: Dict[str, Any]) -> None:
        checkpoint[KEY] = {"format_version": FORMAT_VERSION, "run_config": self.run_config, "commit": self.commit}
        for key in list(checkpoint):
            checkpoint[key] = to_plain(checkpoint[key], f"checkpoint[{key!r}]")


# ----------------------------------------------------------------------------- reading
def load_checkpoint(path: PathLike, map_location: Any = "cpu") -> Dict[str, Any]:
    """Read an mvgformer checkpoint with ``torch.load(weights_only=True)``.

    ``path`` may be ``packaged``: the packaged pre-trained model (:mod:`.packaged`), whose
    float16 weights are read back as float32.

    Returns:
        the checkpoint dict (``state_dict``, ``hyper_parameters`` with ``net``, ...).
    Raises:
        FileNotFoundError: no such file.
        CheckpointError: a corrupt or truncated file, pickled objects, or no mvgformer model in it.
    """
    from .packaged import resolve_checkpoint_path, restore_precision

    path = resolve_checkpoint_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: the checkpoint file is empty (an interrupted save?)")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as exc:
        text = str(exc)
        if "Unsupported global" in text:
            found = re.search(r"Unsupported global: GLOBAL ([\w.]+)", text)
            what = f" ({found.group(1)})" if found else ""
            raise CheckpointError(
                f"{path}: the checkpoint holds pickled Python objects{what} and is refused by "
                f"torch.load(weights_only=True); re-save it with plain values"
            ) from None
        detail = re.search(r"WeightsUnpickler error:\s*(.+?)\n", text)
        raise CheckpointError(
            f"{path}: not a readable checkpoint (corrupt or truncated file?): "
            f"{detail.group(1) if detail else text.splitlines()[0]}"
        ) from None
    except (RuntimeError, EOFError, zipfile.BadZipFile, OSError, ValueError, KeyError, AttributeError) as exc:
        raise CheckpointError(
            f"{path}: not a readable checkpoint (corrupt or truncated file?): {type(exc).__name__}: {exc}"
        ) from None
    if isinstance(ckpt, dict) and "hyper_parameters" not in ckpt:
        from ..model.official import looks_official, official_checkpoint

        if looks_official(ckpt):  # the published MVGFormer state dict: converted on the fly
            from ..model.official import OfficialCheckpointError

            try:
                ckpt = official_checkpoint(ckpt, str(path))
            except OfficialCheckpointError as exc:
                raise CheckpointError(f"{path}: {exc}") from None
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise CheckpointError(
            f"{path}: not a Lightning checkpoint (no 'state_dict'); keys: "
            f"{sorted(ckpt)[:10] if isinstance(ckpt, dict) else type(ckpt).__name__}"
        )
    hparams = ckpt.get("hyper_parameters") or {}
    if not isinstance(hparams.get("net"), dict) or "_target_" not in hparams["net"]:
        raise CheckpointError(
            f"{path}: no model config in the checkpoint (hyper_parameters.net with _target_); "
            f"is it an MVGFormerModule checkpoint?"
        )
    hparams["net"] = migrate_net_config(hparams["net"])
    return restore_precision(ckpt)


#: network-config keys renamed since older checkpoints were written: old -> new
LEGACY_NET_KEYS = {"score_threshold": "filter_threshold"}


def migrate_net_config(net: Dict[str, Any]) -> Dict[str, Any]:
    """An MVGFormer network config of an older checkpoint with today's key names."""
    net = dict(net)
    if str(net.get("_target_", "")).endswith(".MVGFormer"):
        for old, new in LEGACY_NET_KEYS.items():
            if old in net and new not in net:
                net[new] = net.pop(old)
    return net


def run_config(ckpt: Mapping[str, Any]) -> Dict[str, Any]:
    """The training run's resolved config stored by :class:`SafeCheckpoint` ({} if none)."""
    return dict((ckpt.get(KEY) or {}).get("run_config") or {})


def check_fits(model_state: Mapping[str, Tensor], ckpt_state: Mapping[str, Tensor], where: str = "checkpoint") -> None:
    """Raise :class:`CheckpointMismatchError` unless both state dicts have the same keys and shapes."""
    missing = sorted(set(model_state) - set(ckpt_state))
    unexpected = sorted(set(ckpt_state) - set(model_state))
    shapes = [
        (k, tuple(ckpt_state[k].shape), tuple(model_state[k].shape))
        for k in sorted(set(model_state) & set(ckpt_state))
        if hasattr(ckpt_state[k], "shape") and tuple(ckpt_state[k].shape) != tuple(model_state[k].shape)
    ]
    if missing or unexpected or shapes:
        raise CheckpointMismatchError(where, missing, unexpected, shapes)


def build_module(
    ckpt: Mapping[str, Any],
    eval_sets: Sequence[str],
    net: Optional[Mapping[str, Any]] = None,
    postprocess: Optional[Mapping[str, Any]] = None,
    pcp_sets: Optional[Sequence[str]] = None,
    pcp_actors: Optional[int] = None,
    where: str = "checkpoint",
):
    """An :class:`~mvgformer.lit.MVGFormerModule` with the checkpoint's weights.

    Args:
        ckpt: from :func:`load_checkpoint`.
        eval_sets: the evaluation sets of this run (metric prefixes).
        net: a network config to use instead of the checkpoint's (it must fit the weights).
        postprocess: entries overriding the checkpoint's post-processing (threshold, NMS).
        pcp_sets, pcp_actors: PCP settings for this run (default: the checkpoint's).
    Raises:
        CheckpointMismatchError: the weights do not fit the model.
    """
    from ..lit import MVGFormerModule

    hp = dict(ckpt["hyper_parameters"])
    module = MVGFormerModule(
        net=dict(net) if net is not None else hp["net"],
        eval_sets=list(eval_sets),
        loss=hp.get("loss"),
        assignment=hp.get("assignment"),
        optim=hp.get("optim"),
        postprocess={**(hp.get("postprocess") or {}), **dict(postprocess or {})},
        pcp_sets=list(hp.get("pcp_sets", []) if pcp_sets is None else pcp_sets),
        pcp_actors=int(hp.get("pcp_actors", 4) if pcp_actors is None else pcp_actors),
    )
    state = {k: v for k, v in ckpt["state_dict"].items() if not is_metric_state(k)}
    own = {k: v for k, v in module.state_dict().items() if not is_metric_state(k)}
    check_fits(own, state, where)
    module.load_state_dict(state, strict=False)
    return module


def save_weights(path: PathLike, payload: Mapping[str, Any]) -> Path:
    """``torch.save`` a plain payload atomically (a temporary file, then a rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(to_plain(dict(payload), str(path)), tmp)
    os.replace(tmp, path)
    return path


def load_module_weights(module: nn.Module, state: Mapping[str, Tensor], where: str) -> None:
    """Load ``state`` into ``module`` strictly, with :class:`CheckpointMismatchError` on a mismatch."""
    check_fits(module.state_dict(), state, where)
    module.load_state_dict(dict(state))


def checkpoint_summary(ckpt: Mapping[str, Any]) -> List[str]:
    """A few human-readable lines about a checkpoint (epoch, step, model size)."""
    net = ckpt["hyper_parameters"]["net"]
    keys = [k for k in ("num_queries", "num_layers", "d_model", "n_heads", "n_points") if k in net]
    return [
        f"epoch {ckpt.get('epoch')}, global step {ckpt.get('global_step')}",
        "net: " + ", ".join(f"{k}={net[k]}" for k in keys),
    ]
