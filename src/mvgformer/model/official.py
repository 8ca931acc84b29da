"""The published MVGFormer checkpoint (XunshanMan/MVGFormer, ``mvgformer_q1024_model.pth.tar``):
its state dict mapped onto this network, every key explicitly.

The official state dict has 536 tensors; this network at the published sizes
(``conf/model/mvgformer_paper.yaml``) has 444 with identical shapes. The mapping
(docs/protocol.md section 7.2):

- ``backbone.*`` -> ``backbone.*`` (the PoseResNet-50, same names);
- ``decoder.layers.L.<part>`` -> ``layers.L.<part>`` for the parts the forward uses
  (``proj_attn.*``, ``feature_update_mlp``, ``norm2``, ``linear1``, ``linear2``, ``norm3``,
  ``pose_embed.MLP.layers.*``, ``class_embed``);
- ``joint_embedding.weight`` / ``instance_embedding.weight`` -> ``query_embed.*``.

Exactly 92 keys are dropped, from an allow-list (:data:`UNUSED`): the layers' ``self_attn.*`` and
``norm1.*``, the top-level and ``decoder.`` copies of ``pose_embed`` / ``class_embed``,
``reference_points``, ``level_embed`` and ``criterion.empty_weight``; the official forward never
reads them. Any other unexpected key, a missing key or a shape that differs is an
:class:`OfficialCheckpointError` listing the keys (the official loader's ``strict=False`` would
hide them).

With the switches of ``conf/model/mvgformer_official.yaml`` (the default of :func:`load_official`)
the forward equals the official one layer by layer (docs/official.md,
tests/model/test_official_fixture.py); with this project's default switches it is "ours".
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import torch
from torch import Tensor

from ..checkpoint_format import FORMAT_VERSION, KEY

#: decoder-layer parts the forward uses (official suffix after ``decoder.layers.L.``)
LAYER_PARTS = (
    "proj_attn.sampling_offsets.",
    "proj_attn.attention_weights.",
    "proj_attn.rayconv.",
    "proj_attn.output_proj.",
    "feature_update_mlp.",
    "norm2.",
    "linear1.",
    "linear2.",
    "norm3.",
    "pose_embed.MLP.layers.",
    "class_embed.",
)
#: the official keys the official forward never reads (92 in the published checkpoint)
UNUSED = (
    r"decoder\.layers\.\d+\.self_attn\.(in_proj_weight|in_proj_bias|out_proj\.weight|out_proj\.bias)",
    r"decoder\.layers\.\d+\.norm1\.(weight|bias)",
    r"(decoder\.)?pose_embed\.\d+\.layers\.\d\.(weight|bias)",
    r"(decoder\.)?class_embed\.\d+\.(weight|bias)",
    r"reference_points\.(weight|bias)",
    r"level_embed",
    r"criterion\.empty_weight",
)
_UNUSED = re.compile("|".join(f"(?:{p})" for p in UNUSED))
EMBEDDINGS = {
    "joint_embedding.weight": "query_embed.joint_embedding.weight",
    "instance_embedding.weight": "query_embed.instance_embedding.weight",
}

PathLike = Union[str, Path]


class OfficialCheckpointError(ValueError):
    """An official state dict that does not map onto the network; the message lists the keys."""


def read_state_dict(source: Union[PathLike, Mapping[str, Any]]) -> Dict[str, Tensor]:
    """The official state dict from a path or a mapping: a raw state dict or a
    ``{'state_dict': ...}`` wrapper, with any ``module.`` prefix stripped."""
    where = "state dict"
    if isinstance(source, (str, Path)):
        path = Path(source).expanduser()
        where = str(path)
        if not path.is_file():
            raise FileNotFoundError(f"official checkpoint not found: {path}")
        try:
            source = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # pickled objects, corrupt files
            raise OfficialCheckpointError(
                f"{path}: not a readable PyTorch checkpoint ({type(exc).__name__}: {exc})"
            ) from None
    if isinstance(source, Mapping) and isinstance(source.get("state_dict"), Mapping):
        source = source["state_dict"]
    if not isinstance(source, Mapping) or not source or not all(isinstance(v, Tensor) for v in source.values()):
        raise OfficialCheckpointError(
            f"{where}: expected a state dict (name -> tensor) or a {{'state_dict': ...}} wrapper"
        )
    return {(k[len("module.") :] if k.startswith("module.") else k): v for k, v in source.items()}


def map_key(key: str) -> Optional[str]:
    """This network's name for an official key; None for a key of :data:`UNUSED`; raises for
    any other key."""
    if _UNUSED.fullmatch(key):
        return None
    if key.startswith("backbone."):
        return key
    if key in EMBEDDINGS:
        return EMBEDDINGS[key]
    m = re.fullmatch(r"decoder\.layers\.(\d+)\.(.+)", key)
    if m and m.group(2).startswith(LAYER_PARTS):
        return f"layers.{m.group(1)}.{m.group(2)}"
    raise KeyError(key)


def convert_state_dict(
    official: Mapping[str, Tensor], expected: Mapping[str, Tensor]
) -> Tuple[Dict[str, Tensor], List[str]]:
    """Map an official state dict onto ``expected`` (this network's state dict).

    Returns:
        the mapped state dict and the official keys dropped (from the allow-list).
    Raises:
        OfficialCheckpointError: unexpected keys, missing keys or differing shapes, all listed.
    """
    mapped: Dict[str, Tensor] = {}
    dropped, unexpected = [], []
    for key, value in official.items():
        try:
            ours = map_key(key)
        except KeyError:
            unexpected.append(key)
            continue
        if ours is None:
            dropped.append(key)
        elif ours not in expected:
            unexpected.append(key)
        else:
            mapped[ours] = value
    missing = sorted(set(expected) - set(mapped))
    shapes = [
        f"{k}: {tuple(v.shape)} (expected {tuple(expected[k].shape)})"
        for k, v in mapped.items()
        if tuple(v.shape) != tuple(expected[k].shape)
    ]
    problems = []
    if unexpected:
        problems.append(f"{len(unexpected)} unexpected key(s): {sorted(unexpected)}")
    if missing:
        problems.append(f"{len(missing)} missing key(s) (this network's names): {missing}")
    if shapes:
        problems.append(f"{len(shapes)} shape mismatch(es): {shapes}")
    if problems:
        raise OfficialCheckpointError("the official state dict does not fit: " + "; ".join(problems))
    return mapped, sorted(dropped)


def model_config(name: str) -> Any:
    """``conf/model/<name>.yaml`` with its defaults list applied (same-group parents and
    ``backbone@net.backbone`` entries, then the file itself), as Hydra composes it."""
    from omegaconf import OmegaConf

    from ..locations import conf_dir

    root = conf_dir() / "model"
    cfg = OmegaConf.load(root / f"{name}.yaml")
    merged = OmegaConf.create()
    for entry in cfg.pop("defaults", None) or ["_self_"]:
        if entry == "_self_":
            merged = OmegaConf.merge(merged, cfg)
        elif isinstance(entry, str):
            merged = OmegaConf.merge(merged, model_config(entry))
        else:  # {"backbone@net.backbone": "pose_resnet_cpu"}
            ((key, option),) = entry.items()
            group, _, package = str(key).partition("@")
            node = OmegaConf.create()
            OmegaConf.update(node, package, OmegaConf.load(root / group / f"{option}.yaml"), force_add=True)
            merged = OmegaConf.merge(merged, node)
    return merged


def official_net_config() -> Dict[str, Any]:
    """The network config of the published model (``conf/model/mvgformer_official.yaml``)."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(model_config("mvgformer_official").net, resolve=True)


def load_official(source: Union[PathLike, Mapping[str, Any]], net: Optional[Mapping[str, Any]] = None):
    """The published checkpoint as this project's network, in eval mode.

    Args:
        source: a path to the official ``.pth.tar`` or its state dict (raw or wrapped,
            ``module.`` prefixes allowed).
        net: the network config (default :func:`official_net_config`).
    """
    from hydra.utils import instantiate

    network = instantiate(dict(net or official_net_config()), _convert_="all")
    state, _ = convert_state_dict(read_state_dict(source), network.state_dict())
    network.load_state_dict(state, strict=True)
    return network.eval()


# ----------------------------------------------------------------------------- as a checkpoint
PUBLISHED_INPUT_SIZE = [960, 512]
PUBLISHED_SPACE = {"center": [0.0, -500.0, 800.0], "size": [8000.0, 8000.0, 2000.0]}


def official_checkpoint(
    source: Union[str, Path, Mapping[str, Any]], where: str = "official checkpoint"
) -> Dict[str, Any]:
    """A checkpoint of this project (plain dict) holding the published weights."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    model_cfg = OmegaConf.to_container(model_config("mvgformer_official"), resolve=True)
    net = official_net_config()
    network = instantiate(dict(net), _convert_="all")
    state, dropped = convert_state_dict(read_state_dict(source), network.state_dict())
    return {
        "state_dict": {f"net.{k}": v.detach().clone().contiguous() for k, v in state.items()},
        "hyper_parameters": {
            "net": net,
            "eval_sets": [],
            "loss": {},
            "assignment": {},
            "optim": {},
            "postprocess": dict(model_cfg.get("postprocess") or {}),
            "pcp_sets": ["shelf", "campus"],
            "pcp_actors": 4,
        },
        "epoch": None,
        "global_step": None,
        KEY: {
            "format_version": FORMAT_VERSION,
            "imported_from": str(source) if isinstance(source, (str, Path)) else where,
            "dropped_official_keys": dropped,
            "run_config": {
                "data": {
                    "shared": {"input_size": list(PUBLISHED_INPUT_SIZE)},
                    "train": {"_target_": "mvgformer.data.PanopticDataset", "space": dict(PUBLISHED_SPACE)},
                }
            },
        },
    }


def looks_official(obj: Any) -> bool:
    """Whether a loaded file is an official state dict (raw or wrapped, ``module.`` allowed)."""
    state = obj.get("state_dict") if isinstance(obj, Mapping) and isinstance(obj.get("state_dict"), Mapping) else obj
    if not isinstance(state, Mapping):
        return False
    return any(str(k).replace("module.", "", 1).startswith("decoder.layers.") for k in state)
