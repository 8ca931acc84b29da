"""Post-processing: score threshold and the nearby-joints NMS (``docs/protocol.md`` section 1.6).

Two poses are "close" when more than ``num_nearby_joints`` of their joints are within
``dist_thr`` times the row pose's 3D bounding-box diagonal of each other. Poses are visited by
descending score; each unsuppressed pose keeps the best-scoring pose of its close group and
suppresses the group. Unlike the published code, a pose is always in its own group, so
zero-extent (degenerate) poses are kept or suppressed instead of crashing.

What a kept group reports (``keep``, ``model.postprocess.nms_keep``):

- ``top`` (published): the top-scoring pose itself;
- ``medoid``: the member whose score-weighted mean joint distance to the other members is the
  smallest (the pose the group agrees on; with two members the top-scoring one);
- ``mean``: the score-weighted mean of the members' poses, with the top pose's score and query.

The members of a group are the poses close to its top pose that no earlier group claimed; which
groups are kept is the same for every rule.
"""

from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

import torch
from torch import Tensor

from ..options import NMS_KEEP, POSTPROCESS_DEFAULTS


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
def nms_groups(
    poses: Tensor, scores: Tensor, dist_thr: float = 0.3, num_nearby_joints: int = 7
) -> List[Tuple[int, List[int]]]:
    """The kept groups in the order they were kept: (top pose, its members incl. the top).

    Args:
        poses: (N, J, 3); scores: (N,).
    """
    N = poses.shape[0]
    if N == 0:
        return []
    close = nearby(poses, poses, dist_thr, num_nearby_joints)  # (N, N)
    close |= torch.eye(N, dtype=torch.bool, device=poses.device)
    close_np, scores_np = close.cpu().numpy(), scores.detach().cpu().numpy()
    ignored = [False] * N
    groups: List[Tuple[int, List[int]]] = []
    for i in scores_np.argsort(kind="stable")[::-1]:  # a greedy walk over N kept candidates
        if ignored[i]:
            continue
        group = close_np[i].nonzero()[0]
        best = int(group[scores_np[group].argmax()])
        if not ignored[best]:
            groups.append((best, [int(g) for g in group if not ignored[g]]))
            for g in group:
                ignored[g] = True
    return groups


@torch.no_grad()
def nearby_joints_nms(poses: Tensor, scores: Tensor, dist_thr: float = 0.3, num_nearby_joints: int = 7) -> Tensor:
    """Indices of the poses to keep (each group's top pose), in the order they were kept.

    Args:
        poses: (N, J, 3); scores: (N,).
    Returns:
        (K,) long.
    """
    keep = [top for top, _ in nms_groups(poses, scores, dist_thr, num_nearby_joints)]
    return torch.tensor(keep, dtype=torch.long, device=poses.device)


@torch.no_grad()
def group_pose(poses: Tensor, scores: Tensor, top: int, members: Sequence[int], keep: str) -> Tuple[Tensor, int]:
    """The pose a kept group reports and the member it comes from (``top`` for ``mean``).

    Args:
        poses: (N, J, 3); scores: (N,); top: the group's top-scoring pose; members: its members.
    Returns:
        (J, 3) pose and a pose index.
    """
    if keep == "top" or len(members) == 1:
        return poses[top], top
    idx = torch.tensor(list(members), dtype=torch.long, device=poses.device)
    group, weights = poses[idx], scores[idx].clamp_min(0)  # (G, J, 3), (G,)
    if keep == "mean":
        w = weights / weights.sum().clamp_min(1e-12)
        return (w[:, None, None] * group).sum(0), top
    if keep == "medoid":
        dist = (group[:, None] - group[None]).norm(dim=-1).mean(-1)  # (G, G) mean joint distance
        cost = (dist * weights[None]).sum(1)  # (G,) score-weighted distance to the others
        medoid = int(idx[cost.argmin()])
        return poses[medoid], medoid
    raise ValueError(f"nms keep: '{keep}' is not one of {list(NMS_KEEP)}")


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
    nms_keep: str = POSTPROCESS_DEFAULTS.nms_keep,
    rank_scores: Optional[Tensor] = None,
) -> Tuple[Tensor, Tensor, Tensor, Tensor]:
    """Threshold, NMS (each group reported as ``nms_keep`` says), and the top ``max_detections``
    per sample, sorted by score.

    Args:
        poses: (B, Q, J, 3); scores: (B, Q); active: (B, Q) bool.
        rank_scores: (B, Q) the scores of NMS, the ranking and the detections, where they are
            not ``scores`` (the threshold stays on ``scores``).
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
    scores = scores if rank_scores is None else rank_scores.to(scores.dtype)
    for b in range(B):  # per sample: the number of candidates differs
        idx = torch.nonzero(candidates[b]).flatten()  # (N,)
        det_poses, det_scores, det_queries = poses[b, idx], scores[b, idx], idx  # (N, J, 3), (N,), (N,)
        if nms and idx.numel() > 1:
            groups = nms_groups(det_poses, det_scores, dist_thr, num_nearby_joints)
            picked = [group_pose(det_poses, det_scores, top, members, nms_keep) for top, members in groups]
            tops = torch.tensor([top for top, _ in groups], dtype=torch.long, device=idx.device)
            sources = torch.tensor([src for _, src in picked], dtype=torch.long, device=idx.device)
            # a group reports its top pose's score (its confidence), the picked pose and its query
            det_poses, det_scores = torch.stack([pose for pose, _ in picked]), det_scores[tops]
            det_queries = idx[sources]
        order = det_scores.argsort(descending=True, stable=True)[:K]
        n = order.numel()
        out_poses[b, :n] = det_poses[order]
        out_scores[b, :n] = det_scores[order]
        out_valid[b, :n] = True
        out_queries[b, :n] = det_queries[order]
    return out_poses, out_scores, out_valid, out_queries
