"""The network-output contract (docs/design.md, "The model-output contract") as dataclasses.

:class:`NetworkOutput` is what :class:`~mvgformer.model.MVGFormer` and the geometric baseline
return: one :class:`LayerOutput` per decoder layer (the baseline has one), the initial anchors
and, in training, the assigned (query, person) pairs. ``logits`` are logits (the published
inverse sigmoid of the query probability); ``scores`` is that probability, the mean over the
query's joints of their per-joint sigmoids, which post-processing thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from torch import Tensor


@dataclass
class LayerOutput:
    """One decoder layer's outputs.

    Attributes:
        poses_3d: (B, Q, J, 3) triangulated joints, mm (a query filtered out earlier keeps the
            value of the last layer that refined it).
        scores: (B, Q) probability of "person" (mean over joints of the per-joint sigmoids).
        active: (B, Q) bool, the queries refined in this layer.
        logits: (B, Q, 2) inverse-sigmoid logits of the two class probabilities.
        poses_2d: (B, V, Q, J, 2) refined 2D joints, network pixels.
        view_conf: (B, V, Q, J) triangulation weights (softmax over the views).
        pair_poses_3d: (B, R, J, 3) training only: the outputs of the R assigned pairs.
        pair_poses_2d: (B, V, R, J, 2) training only.
        pair_view_conf: (B, V, R, J) training only: the pairs' triangulation weights.
        rank_scores: (B, Q) the scores NMS and the ranking use where they are not ``scores``
            (``MVGFormer(score_evidence=...)``: the scores times the heatmap evidence).
    """

    poses_3d: Tensor
    scores: Tensor
    active: Tensor
    logits: Optional[Tensor] = None
    poses_2d: Optional[Tensor] = None
    view_conf: Optional[Tensor] = None
    pair_poses_3d: Optional[Tensor] = None
    pair_poses_2d: Optional[Tensor] = None
    pair_view_conf: Optional[Tensor] = None
    rank_scores: Optional[Tensor] = None


@dataclass
class NetworkOutput:
    """A forward pass.

    Attributes:
        layers: the N layers' outputs, in order.
        anchors: (B, Q, J, 3) the initial queries, mm (None for a network without queries).
        pair_query, pair_person, pair_batch: (B, R) long, training only: the query, person and
            sample of each assigned pair; pair_mask (B, R) bool marks real pairs.
        extras: network-specific additions (e.g. the baseline's heatmap peaks).
    """

    layers: List[LayerOutput]
    anchors: Optional[Tensor] = None
    pair_query: Optional[Tensor] = None
    pair_person: Optional[Tensor] = None
    pair_batch: Optional[Tensor] = None
    pair_mask: Optional[Tensor] = None
    extras: Dict[str, Any] = field(default_factory=dict)

    @property
    def last(self) -> LayerOutput:
        """The last layer (what post-processing turns into detections)."""
        return self.layers[-1]
