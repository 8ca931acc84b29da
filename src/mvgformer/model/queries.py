"""Pose queries: the appearance term (hierarchical embeddings) and the geometry term (3D anchors).

Appearance (``docs/protocol.md`` section 1.3), split into a positional half (added to the
attention query in every layer, never updated) and an appearance half (updated by the layers):
- ``person``: joint embedding (J, 2C) + instance embedding (Q, 2C), the published default;
- ``joint``: one embedding per (query, joint), (Q * J, 2C);
- ``human``: instance embedding only, shared by a query's joints.

Geometry (section 1.2): the published mean pose on a ground grid of ceil(sqrt(Q)) anchors per
side over the capture space (``grid``); external 3D predictions (``refine``); or ground truth
plus Gaussian noise of ``sigma`` mm (``gt_noise``, the denoise ablation); or the learning-free
pipeline's poses in the first slots, the grid in the rest (``proposals``).
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from importlib import resources
from typing import Optional, Tuple

import torch
from torch import Tensor, nn

EMBEDDINGS = ("person", "joint", "human")


@lru_cache(maxsize=None)
def _mean_pose_list() -> Tuple[Tuple[float, float, float], ...]:
    path = resources.files("mvgformer") / "resources" / "mean_pose_panoptic15.json"
    return tuple(tuple(j) for j in json.loads(path.read_text())["joints"])


def mean_pose(dtype: torch.dtype = torch.float32) -> Tensor:
    """The published mean pose, (15, 3) mm relative to the mid-hip."""
    return torch.tensor(_mean_pose_list(), dtype=dtype)


def grid_anchors(num_queries: int, space_center: Tensor, space_size: Tensor, pose: Optional[Tensor] = None) -> Tensor:
    """Mean poses on a ground grid over the capture space.

    ``N = ceil(sqrt(Q))``; normalised ``x = linspace(0, 1, N)[q // N]``, ``y = ...[q % N]``,
    ``z = 0.5``; absolute = ``norm * size + center - size / 2``; joints = root + mean pose.

    Args:
        num_queries: Q.
        space_center, space_size: (*, 3) mm.
        pose: (J, 3) offsets from the root, default the published mean pose.
    Returns:
        (*, Q, J, 3) mm.
    """
    pose = mean_pose(space_center.dtype).to(space_center.device) if pose is None else pose
    n = math.ceil(math.sqrt(num_queries))
    lin = torch.linspace(0, 1, n, dtype=space_center.dtype, device=space_center.device)
    gx, gy = torch.meshgrid(lin, lin, indexing="ij")
    norm = torch.stack([gx.flatten(), gy.flatten(), torch.full_like(gx.flatten(), 0.5)], -1)[:num_queries]  # (Q, 3)
    roots = norm * space_size.unsqueeze(-2) + (space_center - space_size / 2).unsqueeze(-2)  # (*, Q, 3)
    return roots.unsqueeze(-2) + pose  # (*, Q, J, 3)


def noisy_gt_anchors(
    num_queries: int,
    gt: Tensor,
    gt_valid: Tensor,
    sigma: float,
    fallback: Tensor,
    generator: Optional[torch.Generator] = None,
) -> Tensor:
    """Queries cycling over each sample's valid ground-truth persons plus N(0, sigma) mm noise.

    Args:
        gt: (B, P, J, 3); gt_valid: (B, P) bool; fallback: (B, Q, J, 3) for samples without GT.
    Returns:
        (B, Q, J, 3).
    """
    B, P = gt_valid.shape
    count = gt_valid.sum(1, keepdim=True).clamp(min=1)  # (B, 1)
    order = torch.argsort((~gt_valid).to(torch.int8), dim=1, stable=True)  # valid persons first
    slot = torch.arange(num_queries, device=gt.device).unsqueeze(0) % count  # (B, Q)
    person = order.gather(1, slot)  # (B, Q)
    base = gt.gather(1, person[..., None, None].expand(-1, -1, *gt.shape[2:]))
    noise = torch.randn(base.shape, generator=generator, dtype=base.dtype, device=base.device) * sigma
    has_gt = gt_valid.any(1)[:, None, None, None]
    return torch.where(has_gt, base + noise, fallback)


def proposal_anchors(
    grid: Tensor,
    poses: Tensor,
    valid: Tensor,
    scores: Tensor,
    slots: int,
    copies: int = 1,
    jitter: float = 0.0,
    generator: Optional[torch.Generator] = None,
) -> Tensor:
    """The grid with its first ``slots`` queries replaced by proposals, best-scoring first.

    Slot ``s < min(slots, n * copies)`` (``n`` the sample's valid proposals) takes proposal
    ``s mod n`` in score order; the copies after the first (``s >= n``) are shifted as a whole
    by N(0, ``jitter``) mm per axis. The other slots keep their grid anchors, so a frame without
    proposals gets the grid; the query count stays ``Q``.

    Args:
        grid: (B, Q, J, 3) mm. poses: (B, K, J, 3) mm. valid, scores: (B, K).
        slots: the query slots proposals may fill (<= Q). copies: slots per proposal.
        jitter: std of the copies' shift, mm.
    Returns:
        (B, Q, J, 3) mm, detached.
    """
    B, Q = grid.shape[:2]
    slots = min(int(slots), Q)
    rank = torch.where(valid, scores.float(), torch.full_like(scores.float(), -float("inf")))
    order = torch.argsort(rank, dim=1, descending=True, stable=True)  # (B, K) valid first, by score
    n = valid.sum(1, keepdim=True)  # (B, 1)
    s = torch.arange(slots, device=grid.device).unsqueeze(0)  # (1, S)
    filled = s < n * copies  # (B, S)
    pick = order.gather(1, s.remainder(n.clamp(min=1)).expand(B, -1))  # (B, S) proposal ids
    chosen = poses.detach().gather(1, pick[..., None, None].expand(-1, -1, *poses.shape[2:])).to(grid.dtype)
    if jitter > 0:
        shift = torch.randn(B, slots, 1, 3, generator=generator, dtype=grid.dtype, device=grid.device) * jitter
        chosen = chosen + shift * (s >= n).to(grid.dtype)[..., None, None]  # copies after the first
    out = grid.detach().clone()
    out[:, :slots] = torch.where(filled[..., None, None], chosen, out[:, :slots])
    return out


class QueryEmbedding(nn.Module):
    """Appearance term of the queries.

    Args:
        kind: ``person``, ``joint`` or ``human``.
        num_queries, num_joints, d_model: Q, J, C.
    """

    def __init__(self, kind: str, num_queries: int, num_joints: int, d_model: int):
        super().__init__()
        if kind not in EMBEDDINGS:
            raise ValueError(f"query embedding must be one of {EMBEDDINGS}, got '{kind}'")
        self.kind, self.Q, self.J, self.C = kind, num_queries, num_joints, d_model
        if kind == "person":
            self.joint_embedding = nn.Embedding(num_joints, 2 * d_model)
            self.instance_embedding = nn.Embedding(num_queries, 2 * d_model)
        elif kind == "joint":
            self.query_embedding = nn.Embedding(num_queries * num_joints, 2 * d_model)
        else:
            self.instance_embedding = nn.Embedding(num_queries, 2 * d_model)

    def forward(self) -> Tuple[Tensor, Tensor]:
        """Returns (query_pos, tgt), each (Q * J, C), index ``q * J + j``."""
        if self.kind == "person":
            e = (self.joint_embedding.weight[None] + self.instance_embedding.weight[:, None]).flatten(0, 1)
        elif self.kind == "joint":
            e = self.query_embedding.weight
        else:
            e = self.instance_embedding.weight[:, None].expand(-1, self.J, -1).flatten(0, 1)
        return e[:, : self.C], e[:, self.C :]
