"""Projective attention: deformable multi-level sampling around each joint's projection.

Pure PyTorch (``grid_sample``), batched over views, heads and points with one sampling call per
feature level. Following ``mvgformer-reference.md`` section 1.4 B: the raw feature at the
reference point of each level is added to the query and fed to the offset / weight predictors;
those are ``Linear(C, heads * points * 2)`` and ``Linear(C, heads * points)`` applied to each
level's input and then re-read as (heads, levels, points) — the published layout, reproduced so
published weights load unchanged. Softmax is per head over levels x points.
"""
from __future__ import annotations

import math
from typing import List, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def sample_at(features: Tensor, points: Tensor) -> Tensor:
    """Bilinear samples of a feature map at normalised points (align_corners=False, zeros).

    Args:
        features: (N, C, H, W).
        points: (N, L, S, 2) in [0, 1] image coordinates (x, y).
    Returns:
        (N, C, L, S).
    """
    return F.grid_sample(features, 2 * points - 1, mode="bilinear", padding_mode="zeros", align_corners=False)


class ProjectiveAttention(nn.Module):
    """Deformable attention over V views' multi-level features at projected reference points.

    Args:
        d_model: channels C of queries and features.
        n_heads: attention heads (published 8).
        n_levels: feature levels (published 3).
        n_points: sampling points per head and level (published 8).
    """

    def __init__(self, d_model: int = 256, n_heads: int = 8, n_levels: int = 3, n_points: int = 8):
        super().__init__()
        if d_model % n_heads:
            raise ValueError(f"d_model ({d_model}) must be divisible by n_heads ({n_heads})")
        self.d_model, self.n_heads, self.n_levels, self.n_points = d_model, n_heads, n_levels, n_points
        self.sampling_offsets = nn.Linear(d_model, n_heads * n_points * 2)
        self.attention_weights = nn.Linear(d_model, n_heads * n_points)
        self.rayconv = nn.Linear(d_model, d_model)  # value projection (published name)
        self.output_proj = nn.Linear(d_model, d_model)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        nn.init.zeros_(self.sampling_offsets.weight)
        theta = torch.arange(self.n_heads, dtype=torch.float32) * (2 * math.pi / self.n_heads)
        grid = torch.stack([theta.cos(), theta.sin()], -1)  # (heads, 2)
        grid = grid / grid.abs().max(-1, keepdim=True).values
        grid = grid[:, None, :].repeat(1, self.n_points, 1)  # (heads, points, 2)
        grid = grid * torch.arange(1, self.n_points + 1, dtype=torch.float32)[None, :, None]
        with torch.no_grad():
            self.sampling_offsets.bias.copy_(grid.flatten())
        nn.init.zeros_(self.attention_weights.weight)
        nn.init.zeros_(self.attention_weights.bias)
        for lin in (self.rayconv, self.output_proj):
            nn.init.xavier_uniform_(lin.weight)
            nn.init.zeros_(lin.bias)

    def forward(self, query: Tensor, ref: Sequence[Tensor], features: Sequence[Tensor], inside: Tensor) -> Tensor:
        """Attend every (view, query point) to its view's features.

        Args:
            query: (B, L, C) appearance + positional query.
            ref: per level, (B, V, L, 2) normalised reference points in [0, 1].
            features: per level, (B * V, C, H_l, W_l), view-major within each batch element
                (index ``b * V + v``).
            inside: (B, V, L) bool; the output is zero where the point projects outside view v.
        Returns:
            (B, V, L, C) per-view sampled features ``s_t``.
        """
        B, L, C = query.shape
        V = inside.shape[1]
        H, P, NL = self.n_heads, self.n_points, self.n_levels
        if len(features) != NL or len(ref) != NL:
            raise ValueError(f"expected {NL} feature levels, got {len(features)} features / {len(ref)} refs")
        q = query.unsqueeze(1).expand(B, V, L, C).reshape(B * V, L, C)  # (BV, L, C)
        # raw features at the reference points, one per level: (BV, L, NL, C)
        raw = torch.stack(
            [sample_at(f, r.reshape(B * V, L, 1, 2)).squeeze(-1).transpose(1, 2) for f, r in zip(features, ref)],
            dim=2,
        )
        x = raw + q.unsqueeze(2)  # (BV, L, NL, C)
        offsets = self.sampling_offsets(x).view(B * V, L, H, NL, P, 2)  # published re-read of the layout
        weights = self.attention_weights(x).view(B * V, L, H, NL * P).softmax(-1).view(B * V, L, H, NL, P)
        out = None
        for lvl, (feat, r) in enumerate(zip(features, ref)):
            Hl, Wl = feat.shape[-2:]
            value = self.rayconv(feat.flatten(2).transpose(1, 2))  # (BV, Hl*Wl, C)
            value = value.view(B * V, Hl, Wl, H, C // H).permute(0, 3, 4, 1, 2).reshape(B * V * H, C // H, Hl, Wl)
            scale = torch.tensor([Wl, Hl], dtype=offsets.dtype, device=offsets.device)
            loc = r.reshape(B * V, L, 1, 1, 2) + offsets[:, :, :, lvl] / scale  # (BV, L, H, P, 2)
            loc = loc.permute(0, 2, 1, 3, 4).reshape(B * V * H, L, P, 2)
            sampled = sample_at(value, loc)  # (BV*H, C/H, L, P)
            w = weights[:, :, :, lvl].permute(0, 2, 1, 3).reshape(B * V * H, 1, L, P)
            if sampled.requires_grad or w.requires_grad:
                part = (sampled * w).sum(-1)  # (BV*H, C/H, L)
            else:
                part = sampled.mul_(w).sum(-1)  # in place: no autograd, peak memory halved
            del sampled
            out = part if out is None else out + part
        out = out.view(B * V, H * (C // H), L).transpose(1, 2)  # (BV, L, C)
        out = self.output_proj(out).view(B, V, L, C)
        return out * inside.unsqueeze(-1).to(out.dtype)
