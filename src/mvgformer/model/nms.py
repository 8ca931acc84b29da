"""Post-processing: score threshold and the nearby-joints NMS (``docs/protocol.md`` section 1.6).

Two poses are "close" when more than ``num_nearby_joints`` of their joints are within
``dist_thr`` times the row pose's 3D bounding-box diagonal of each other. Poses are visited by
descending score; each unsuppressed pose keeps the best-scoring pose of its close group and
suppresses the group. Unlike the published code, a pose is always in its own group, so
zero-extent (degenerate) poses are kept or suppressed instead of crashing.
"""

from __future__ import annotations

from typing import List, Tuple

import torch
from torch import Tensor

from ..options import POSTPROCESS_DEFAULTS


@torch.no_grad()
def nearby(rows: Tensor, cols: Tensor, dist_thr: float = 0.3, num_nearby_joints: int = 7) -> Tensor:
    """(N, M) bool: column pose m is "close" to row pose n (more than ``num_nearby_joints`` joints
    within ``dist_thr`` times the row pose's 3D bounding-box diagonal).

    Args:
        rows: (N, J, 3); cols: (M, J, 3).
    """
    extent = (rows.amax(1) - rows.amin(1)).norm(dim=-1)  # (N,)
    dist = (rows[:, None] - cols[None]).norm(dim=-1)  # (N, M, J)
    return (dist < dist_thr * extent[:, None, None]).sum(-1) > num_nearby_joints


@torch.no_grad()
def nearby_joints_nms(poses: Tensor, scores: Tensor, dist_thr: float = 0.3, num_nearby_joints: int = 7) -> Tensor:
    """Indices of the poses to keep, in the order they were kept.

    Args:
        poses: (N, J, 3); scores: (N,).
    Returns:
        (K,) long.
    """
    N = poses.shape[0]
    if N == 0:
        return torch.zeros(0, dtype=torch.long, device=poses.device)
    close = nearby(poses, poses, dist_thr, num_nearby_joints)  # (N, N)
    close |= torch.eye(N, dtype=torch.bool, device=poses.device)
    close_np, scores_np = close.cpu().numpy(), scores.detach().cpu().numpy()
    ignored = [False] * N
    keep: List[int] = []
    for i in scores_np.argsort(kind="stable")[::-1]:  # a greedy walk over N kept candidates
        if ignored[i]:
            continue
        group = close_np[i].nonzero()[0]
        best = int(group[scores_np[group].argmax()])
        if not ignored[best]:
            keep.append(best)
            for g in group:
                ignored[g] = True
    return torch.tensor(keep, dtype=torch.long, device=poses.device)


@torch.no_grad()
def postprocess(
    poses: Tensor,
    scores: Tensor,
    active: Tensor,
    score_threshold: float = POSTPROCESS_DEFAULTS.score_threshold,
    nms: bool = POSTPROCESS_DEFAULTS.nms,
    dist_thr: float = POSTPROCESS_DEFAULTS.dist_thr,
    num_nearby_joints: int = POSTPROCESS_DEFAULTS.num_nearby_joints,
    max_detections: int = POSTPROCESS_DEFAULTS.max_detections,
) -> Tuple[Tensor, Tensor, Tensor, Tensor]:
    """Threshold, NMS, and the top ``max_detections`` per sample, sorted by score.

    Args:
        poses: (B, Q, J, 3); scores: (B, Q); active: (B, Q) bool.
    Returns:
        pred_poses (B, K, J, 3), pred_scores (B, K), pred_valid (B, K) with K = max_detections,
        and pred_queries (B, K) int64: the query each detection comes from (-1 where invalid).
    """
    B, Q, J, _ = poses.shape
    K = max_detections
    out_poses = poses.new_zeros(B, K, J, 3)
    out_scores = scores.new_zeros(B, K)
    out_valid = torch.zeros(B, K, dtype=torch.bool, device=poses.device)
    out_queries = torch.full((B, K), -1, dtype=torch.long, device=poses.device)
    finite = torch.isfinite(poses).all(-1).all(-1)
    candidates = active & (scores > score_threshold) & finite  # (B, Q)
    for b in range(B):  # per sample: the number of candidates differs
        idx = torch.nonzero(candidates[b]).flatten()
        if nms and idx.numel() > 1:
            idx = idx[nearby_joints_nms(poses[b, idx], scores[b, idx], dist_thr, num_nearby_joints)]
        idx = idx[scores[b, idx].argsort(descending=True, stable=True)][:K]
        n = idx.numel()
        out_poses[b, :n] = poses[b, idx]
        out_scores[b, :n] = scores[b, idx]
        out_valid[b, :n] = True
        out_queries[b, :n] = idx
    return out_poses, out_scores, out_valid, out_queries
