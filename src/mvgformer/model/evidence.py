"""The backbone's evidence of a reported pose, for ranking the detections.

The classifier scores a query from its features; whether the images show a person where the
reported pose projects is a second, learning-free opinion that holds on any rig. For each pose the
joint heatmaps are read at its joints' projections:

- ``height``: the mean over the joints of the mean over the views the joint projects into of its
  heatmap's value there (a view it does not project into does not count);
- ``height_seen``: ``height`` times the mean over the joints of the share of all views whose
  heatmap there is at least :data:`~mvgformer.model.peak_snap.MIN_PEAK` (what the learning-free
  last step counts as evidence): a pose that few views see is less certain.

``MVGFormer(score_evidence=...)`` multiplies its output's scores by this evidence into the scores
that NMS and the ranking use (``LayerOutput.rank_scores``); the detection threshold stays on the
classifier's score.
"""

from __future__ import annotations

from typing import Dict, Tuple

import torch
from torch import Tensor

from ..geometry.network_views import project_to_views
from .peak_snap import MIN_PEAK

SCORE_EVIDENCE = ("none", "height", "height_seen")


@torch.no_grad()
def heights_at(
    points: Tensor, joint_of: Tensor, heatmaps: Tensor, cams: Dict[str, Tensor], net_size: Tuple[int, int]
) -> Tuple[Tensor, Tensor]:
    """Each point's joint heatmap at its projection into every view (the nearest heatmap pixel).

    Args:
        points: (B, L, 3) world mm. joint_of: (L,) or (B, L), the joint (heatmap) index of each point.
        heatmaps: (B, V, J, H_h, W_h) the backbone's joint heatmaps (network input / H_h stride).
        cams: camera tensors. net_size: (W_n, H_n) network-input pixels.
    Returns:
        value (B, V, L) >= 0 (0 where the point does not project into the view or its heatmap),
        inside (B, V, L) bool: the point projects into the view.
    """
    Hh, Wh = heatmaps.shape[-2], heatmaps.shape[-1]
    r, inside = project_to_views(points.float(), cams, net_size)  # (B, V, L, 2), (B, V, L)
    stride = net_size[0] / Wh
    xy = (r * torch.tensor(net_size, dtype=r.dtype, device=r.device) + 0.5) / stride - 0.5  # heatmap px
    col = xy[..., 0].round().long()  # (B, V, L) the nearest heatmap pixel
    row = xy[..., 1].round().long()
    on_map = (col >= 0) & (col < Wh) & (row >= 0) & (row < Hh)
    flat = heatmaps.float().clamp(min=0).flatten(2)  # (B, V, J * H_h * W_h)
    joint = joint_of.to(points.device)
    joint = joint[None] if joint.dim() == 1 else joint[:, None]  # (1, L) or (B, 1, L)
    idx = joint * (Hh * Wh) + row.clamp(0, Hh - 1) * Wh + col.clamp(0, Wh - 1)  # (B, V, L)
    return flat.gather(2, idx) * (on_map & inside), inside


@torch.no_grad()
def pose_evidence(
    poses: Tensor, heatmaps: Tensor, cams: Dict[str, Tensor], net_size: Tuple[int, int], kind: str = "height"
) -> Tensor:
    """The heatmap evidence of each pose (module doc), in [0, 1].

    Args:
        poses: (B, Q, J, 3) world mm.
        heatmaps: (B, V, J, H_h, W_h) the backbone's joint heatmaps (network input / H_h stride).
        cams: camera tensors. net_size: (W_n, H_n) network-input pixels.
        kind: ``height`` or ``height_seen``.
    Returns:
        (B, Q); 0 for a pose no view sees.
    """
    if kind not in SCORE_EVIDENCE[1:]:
        raise ValueError(f"score evidence must be one of {list(SCORE_EVIDENCE[1:])}, got '{kind}'")
    B, Q, J, _ = poses.shape
    V = heatmaps.shape[1]
    joint = torch.arange(Q * J, device=poses.device) % J  # (L,) point r * J + j is joint j
    value, inside = heights_at(poses.reshape(B, Q * J, 3), joint, heatmaps, cams, net_size)  # (B, V, L)
    seen_by = inside.sum(1)  # (B, L) views the joint projects into
    height = (value.sum(1) / seen_by.clamp(min=1)).view(B, Q, J).mean(-1)  # (B, Q)
    if kind == "height":
        return height
    seen = ((value >= MIN_PEAK).sum(1).float() / V).view(B, Q, J).mean(-1)  # (B, Q)
    return height * seen
