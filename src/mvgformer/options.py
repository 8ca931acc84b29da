"""The option groups of :class:`mvgformer.lit.MVGFormerModule`, validated, with their defaults.

Each group (``loss``, ``assignment``, ``optim``, ``postprocess`` of ``conf/model/*.yaml``) is a
dataclass whose defaults are the published settings (docs/protocol.md sections 1.6, 2.1-2.3);
the yaml files choose other values (the CPU recipe). These dataclasses are the only place the
defaults live: the module, :func:`mvgformer.model.postprocess` and
:func:`mvgformer.model.assign` take theirs from here. An unknown key is an error that names the
key and the group, a wrong value one that names the allowed values.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any, Dict, List, Mapping, Optional, Type, TypeVar

T = TypeVar("T", bound="_Options")


class OptionsError(ValueError):
    """An option group with an unknown key or a value out of range."""


@dataclass
class _Options:
    GROUP = ""

    @classmethod
    def parse(cls: Type[T], values: Optional[Mapping[str, Any]]) -> T:
        """The group from a mapping (None: all defaults); unknown keys raise naming them."""
        values = dict(values or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise OptionsError(f"model.{cls.GROUP}: unknown key(s) {unknown}; known: {sorted(known)}")
        out = cls(**values)
        out.check()
        return out

    def check(self) -> None:
        pass

    def as_dict(self) -> Dict[str, Any]:
        return asdict(self)


def _choice(group: str, key: str, value: Any, allowed) -> None:
    if value not in allowed:
        raise OptionsError(f"model.{group}.{key}: '{value}' is not one of {list(allowed)}")


LOSS_TERMS = ("loss_3d", "loss_2d", "loss_ce", "loss_view")


@dataclass
class LossOptions(_Options):
    """``weights`` of the three loss terms (published 5 / 5 / 2), the layer weighting, and the
    classification target: ``binary`` (published: 1 for the assigned queries, 0 for the others,
    focal loss) or ``quality`` (in the last layer, whose scores rank the detections, an assigned
    query's target is ``exp(-e / quality_tau)``, e its output pose's MPJPE in mm, detached;
    quality focal loss; the earlier layers keep the binary targets of the between-layer filter).
    ``quality_layers``: ``last`` (that rule) or ``all`` (every layer learns the quality of its
    own output; pair it with a ``net.filter_threshold`` on that scale, e.g. exp(-300 / tau)).
    ``quality_from``: ``layer`` (the last layer's own output) or ``step`` (the pose the
    learning-free last step, ``net.final_step``, makes of it: what evaluation reports).
    ``weights.loss_view`` (default 0, off): the occlusion term, ``-log`` of the triangulation
    weight a joint's views that see it on its own pixels get together (needs training frames
    with ``occlusion_labels``, :func:`mvgformer.model.losses.view_loss`)."""

    GROUP = "loss"
    weights: Dict[str, float] = field(
        default_factory=lambda: {"loss_3d": 5.0, "loss_2d": 5.0, "loss_ce": 2.0, "loss_view": 0.0}
    )
    layer_weighting: str = "none"
    ce_target: str = "binary"
    quality_tau: float = 100.0
    quality_layers: str = "last"
    quality_from: str = "layer"

    def check(self) -> None:
        unknown = sorted(set(self.weights) - set(LOSS_TERMS))
        if unknown:
            raise OptionsError(f"model.loss.weights: unknown term(s) {unknown}; terms: {list(LOSS_TERMS)}")
        self.weights = {**LossOptions().weights, **{k: float(v) for k, v in self.weights.items()}}
        _choice("loss", "layer_weighting", self.layer_weighting, ("none", "exp", "linear", "final_only"))
        _choice("loss", "ce_target", self.ce_target, ("binary", "quality"))
        _choice("loss", "quality_layers", self.quality_layers, ("last", "all"))
        _choice("loss", "quality_from", self.quality_from, ("layer", "step"))
        if not float(self.quality_tau) > 0:
            raise OptionsError(f"model.loss.quality_tau: expected > 0 (mm), got {self.quality_tau}")
        self.quality_tau = float(self.quality_tau)


@dataclass
class AssignmentOptions(_Options):
    """KNN (published, W = ``k`` = 5) or Hungarian assignment of persons to anchors."""

    GROUP = "assignment"
    method: str = "knn"
    k: int = 5

    def check(self) -> None:
        _choice("assignment", "method", self.method, ("knn", "hungarian"))
        if int(self.k) < 1:
            raise OptionsError(f"model.assignment.k: expected >= 1, got {self.k}")
        self.k = int(self.k)


@dataclass
class OptimOptions(_Options):
    """The optimiser and its schedule (published: Adam 4e-4, x0.1 at epoch 40, offsets x0.1)."""

    GROUP = "optim"
    optimizer: str = "adam"
    lr: float = 4e-4
    weight_decay: float = 0.0
    offset_lr_mult: float = 0.1
    schedule: str = "epoch"
    pct_start: float = 0.1
    milestones: List[int] = field(default_factory=lambda: [40])
    gamma: float = 0.1
    cosine_t_max: Optional[int] = None

    def check(self) -> None:
        _choice("optim", "optimizer", self.optimizer, ("adam", "adamw"))
        _choice("optim", "schedule", self.schedule, ("epoch", "onecycle"))
        if float(self.weight_decay) < 0:
            raise OptionsError(f"model.optim.weight_decay: expected >= 0, got {self.weight_decay}")


NMS_KEEP = ("top", "medoid", "mean")


@dataclass
class PostprocessOptions(_Options):
    """Detections from the last layer: score threshold, nearby-joints NMS, at most 100 per frame.
    ``nms_keep``: what a group of duplicates reports, ``top`` (published: its top-scoring pose),
    ``medoid`` (the member the group agrees on) or ``mean`` (the score-weighted mean pose);
    ``mvgformer.model.nms``."""

    GROUP = "postprocess"
    score_threshold: float = 0.1
    nms: bool = True
    dist_thr: float = 0.3
    num_nearby_joints: int = 7
    max_detections: int = 100
    nms_keep: str = "top"

    def check(self) -> None:
        _choice("postprocess", "nms_keep", self.nms_keep, NMS_KEEP)
        if int(self.max_detections) < 1:
            raise OptionsError(f"model.postprocess.max_detections: expected >= 1, got {self.max_detections}")


POSTPROCESS_DEFAULTS = PostprocessOptions()
ASSIGNMENT_DEFAULTS = AssignmentOptions()
