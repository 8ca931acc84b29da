"""The learning-free proposal pipeline: heatmaps -> per-view peaks -> cross-view association ->
triangulation -> skeleton grouping -> 3D poses.

One implementation serves the geometric baseline (whose detections are these poses) and
MVGFormer's ``query_init=proposals`` (whose first query slots start at them). Nothing in it is
learned and nothing in it carries gradients.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Tuple

import torch
from torch import Tensor

from ..data.contract import CAMERA_KEYS
from ..geometry import PANOPTIC15
from .association import associate
from .grouping import group_persons
from .peaks import heatmap_peaks


@dataclass(frozen=True)
class ProposalSettings:
    """The pipeline's settings (the baseline's ``model.net`` keys of the same names).

    peak_threshold: minimum heatmap value of a 2D candidate. max_peaks: candidates per view and
    joint type. peak_window: their non-maximum suppression window (heatmap pixels).
    max_reprojection_px: the association gate in pixels of a 320-pixel-wide input (scaled with
    the input width). min_views: views that must agree on a 3D joint. bone_slack: the grouping
    gate. min_joints: persons with fewer found joints are dropped.
    """

    peak_threshold: float = 0.3
    max_peaks: int = 8
    peak_window: int = 3
    max_reprojection_px: float = 8.0
    min_views: int = 2
    bone_slack: float = 1.6
    min_joints: int = 5
    undistort_iterations: int = 5


@dataclass
class Proposals:
    """Poses of a batch, padded to K per sample."""

    poses: Tensor  # (B, K, J, 3) world mm
    scores: Tensor  # (B, K) mean candidate score over the J joints, in [0, 1]
    valid: Tensor  # (B, K) bool
    peaks: Tuple[Tensor, Tensor, Tensor]  # uv (B, V, J, M, 2), score, valid (B, V, J, M)


@torch.no_grad()
def propose(
    heatmaps: Tensor, batch: Dict[str, Tensor], net_size: Tuple[int, int], settings: ProposalSettings, mean_pose: Tensor
) -> Proposals:
    """3D pose proposals from the views' joint heatmaps.

    Args:
        heatmaps: (B, V, J, H_h, W_h) the backbone's joint heatmaps (stride W_n / W_h).
        batch: the camera tensors of the data contract, (B, V, ...).
        net_size: (W_n, H_n) network input size.
        settings: the pipeline's :class:`ProposalSettings`.
        mean_pose: (J, 3) mm, the prior of the grouping.
    Returns:
        :class:`Proposals`, on the heatmaps' device, K >= 1.
    """
    B, V, J = heatmaps.shape[:3]
    if J != len(PANOPTIC15.joints):
        raise ValueError(f"the proposal pipeline groups the {len(PANOPTIC15.joints)} Panoptic joints; got {J} heatmaps")
    W, H = net_size
    hm = heatmaps.detach().flatten(0, 1)  # (B*V, J, H_h, W_h)
    stride = W / hm.shape[-1]
    s = settings
    uv, sc, vd = heatmap_peaks(hm, stride, s.peak_threshold, s.max_peaks, s.peak_window)
    M = uv.shape[2]
    uv, sc, vd = uv.view(B, V, J, M, 2), sc.view(B, V, J, M), vd.view(B, V, J, M)
    gate = s.max_reprojection_px * W / 320.0
    prior = mean_pose.detach().cpu().float()
    per_sample = []
    for b in range(B):  # samples differ in their number of points and persons
        cams = {k: batch[k][b : b + 1].detach().cpu() for k in CAMERA_KEYS}
        pts = associate(uv[b].cpu(), sc[b].cpu(), vd[b].cpu(), cams, (W, H), gate, s.min_views, s.undistort_iterations)
        poses, found, score = group_persons(
            pts, prior, PANOPTIC15.limbs, PANOPTIC15.root, seed_joint=0, bone_slack=s.bone_slack
        )
        keep = found.sum(1) >= s.min_joints
        per_sample.append((poses[keep], score[keep]))
    K = max(1, max(p.shape[0] for p, _ in per_sample))
    dev = heatmaps.device
    poses_out = torch.zeros(B, K, J, 3, device=dev)
    scores = torch.zeros(B, K, device=dev)
    valid = torch.zeros(B, K, dtype=torch.bool, device=dev)
    for b, (p, sco) in enumerate(per_sample):
        n = p.shape[0]
        poses_out[b, :n], scores[b, :n], valid[b, :n] = p.to(poses_out), sco.to(scores), True
    return Proposals(poses=poses_out, scores=scores, valid=valid, peaks=(uv, sc, vd))
