"""One decoder layer: the appearance module (projective attention, feature fusion, classifier,
2D refinement with per-view confidences) and the geometry module (triangulation).

Follows ``docs/protocol.md`` section 1.4 steps A-G; parameter names follow section 7.2
(``proj_attn``, ``feature_update_mlp`` = f_alpha, ``norm2``, ``linear1``/``linear2``/``norm3``
= f_gamma, ``pose_embed.MLP`` = g_theta, ``class_embed`` = f_beta).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..geometry.network_views import (
    PROJECTIONS,
    TRIANGULATIONS,
    VIEW_WEIGHTS,
    Cameras,
    project_to_views,
    triangulate_from_views,
    view_weights,
)
from .attention import ProjectiveAttention
from .heatmaps import heatmap_at

FUSIONS = ("mlp", "attention", "mean")
GEOMETRIES = ("triangulation", "regression")


class MLP(nn.Module):
    """Linear layers with ReLU between them."""

    def __init__(self, in_dim: int, hidden: int, out_dim: int, num_layers: int):
        super().__init__()
        dims = [in_dim] + [hidden] * (num_layers - 1) + [out_dim]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))

    def forward(self, x: Tensor) -> Tensor:
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < len(self.layers) - 1:
                x = F.relu(x)
        return x


class OffsetHead(nn.Module):
    """g_theta: per view a 2D offset (network pixels) and a confidence logit."""

    def __init__(self, d_model: int, num_layers: int = 3):
        super().__init__()
        self.MLP = MLP(d_model, d_model, 3, num_layers)

    def forward(self, x: Tensor) -> Tensor:
        return self.MLP(x)


@dataclass
class LayerOutput:
    """What one layer gives for its L = Q_active * J query points."""

    tgt: Tensor  # (B, L, C) updated appearance features
    prob: Tensor  # (B, Q_active, 2) class probabilities (index 1 = person)
    ref: Tensor  # (B, L, 3) next 3D reference points, mm
    uv: Tensor  # (B, V, R*J, 2) refined 2D, network pixels, for the refined queries
    conf: Tensor  # (B, V, R*J) per-view confidences of the refined queries
    refined_3d: Tensor  # (B, R*J, 3) new 3D of the refined queries
    refined: Optional[Tensor] = None  # (B, R) which of the Q_active queries were refined (None: all)
    refined_count: Optional[Tensor] = None  # (B,) real entries of ``refined`` (the rest repeat entry 0)


def _selection(keep: Tensor, pad_first: bool) -> Tuple[Tensor, Tensor]:
    """The kept entries of each row of ``keep`` (B, N) in ascending order, padded to the largest
    count with index 0 (``pad_first`` False) or with each row's first kept index; (idx, count)."""
    order = torch.argsort(keep.to(torch.int8), dim=1, descending=True, stable=True)  # kept first, by index
    count = keep.sum(1)
    R = max(int(count.max()), 1)
    idx = order[:, :R]
    pad = torch.arange(R, device=idx.device)[None] >= count[:, None]
    return torch.where(pad, idx[:, :1] if pad_first else torch.zeros_like(idx), idx), count


def select_official(scores: Tensor, threshold: float) -> Tuple[Tensor, Tensor]:
    """The published selection: entries above ``threshold`` (a row may have none; if no row has
    any, entry 0 of row 0), padded with index 0 to the largest count (the padding is discarded).

    Args:
        scores: (B, N).
    Returns:
        idx (B, R) ascending indices, count (B,) real entries per row.
    """
    keep = scores > threshold
    if not bool(keep.any()):
        keep[0, 0] = True
    return _selection(keep, pad_first=False)


def real_entries(idx: Tensor, count: Optional[Tensor]) -> Tuple[Tensor, Tensor]:
    """(batch, position) of the real, not padded, entries of a padded (B, R) selection."""
    B, R = idx.shape
    real = (
        torch.ones(B, R, dtype=torch.bool, device=idx.device)
        if count is None
        else (torch.arange(R, device=idx.device)[None] < count[:, None])
    )
    return real.nonzero().unbind(1)


def select_above(scores: Tensor, threshold: float) -> Tuple[Tensor, Tensor]:
    """Indices of the entries scoring above ``threshold`` (at least the best one per row).

    Args:
        scores: (B, N).
    Returns:
        idx (B, R) ascending indices, padded with each row's first index; count (B,).
    """
    keep = scores > threshold
    keep[torch.arange(scores.shape[0], device=scores.device), scores.argmax(1)] = True
    return _selection(keep, pad_first=True)


class DecoderLayer(nn.Module):
    """Appearance module + geometry module.

    Args:
        d_model, n_heads, n_levels, n_points: attention sizes.
        ffn_dim: hidden size of f_gamma. dropout: dropout rate.
        fusion: ``mlp`` (f_alpha on the mean over views, published), ``attention`` (learned
            softmax over views), ``mean`` (the plain mean, no learned fusion).
        use_ffn: apply f_gamma.
        geometry: ``triangulation`` (learning-free, published) or ``regression`` (a learned 3D
            update from the fused feature, an MvP-like baseline).
        mask_outside_views: exclude views where a joint projects outside the image from the
            confidence softmax (the published model keeps them).
        level_correction: the MvP per-level scaling ``r * (W/(W-1), H/(H-1))`` of the reference
            points used for attention (published).
        regression_scale: mm per unit of the regression head's output.
        offset_scale: network pixels per unit of g_theta's offset output (published: 1).
        offset_query: g_theta reads ``s_t + f`` (each view's sample plus the query point's
            updated feature, which says which joint it is) instead of ``s_t`` alone (published).
        sampling_radius: level pixels between the initial sampling points of a head (published 1).
        triangulation: ``normalized`` or ``official`` (see
            :func:`~mvgformer.geometry.network_views.triangulate_from_views`).
        projection: ``masked`` (joints behind a camera are outside it) or ``official`` (see
            :func:`~mvgformer.geometry.network_views.project_to_views`).
        view_weights: the triangulation's per-view weights (see
            :func:`~mvgformer.geometry.network_views.view_weights`): ``learned`` (published),
            ``heatmap``, ``product`` or ``gated`` (these read the backbone's joint heatmaps at the
            refined 2D joints, passed to :meth:`forward` as ``heat_evidence``).
    """

    def __init__(
        self,
        d_model: int = 256,
        n_heads: int = 8,
        n_levels: int = 3,
        n_points: int = 8,
        ffn_dim: int = 1024,
        dropout: float = 0.1,
        fusion: str = "mlp",
        use_ffn: bool = True,
        geometry: str = "triangulation",
        mask_outside_views: bool = False,
        level_correction: bool = True,
        undistort_iterations: int = 5,
        regression_scale: float = 100.0,
        offset_scale: float = 1.0,
        offset_query: bool = False,
        sampling_radius: float = 1.0,
        triangulation: str = "normalized",
        projection: str = "masked",
        view_weights: str = "learned",
    ):
        super().__init__()
        if view_weights not in VIEW_WEIGHTS:
            raise ValueError(f"view_weights must be one of {VIEW_WEIGHTS}, got '{view_weights}'")
        self.view_weights = view_weights
        if view_weights == "gated":  # a in softmax(logit + a * log h), learned per layer
            self.heat_gain = nn.Parameter(torch.ones(()))
        if projection not in PROJECTIONS:
            raise ValueError(f"projection must be one of {PROJECTIONS}, got '{projection}'")
        self.projection = projection
        if triangulation not in TRIANGULATIONS:
            raise ValueError(f"triangulation must be one of {TRIANGULATIONS}, got '{triangulation}'")
        self.triangulation = triangulation
        if fusion not in FUSIONS:
            raise ValueError(f"fusion must be one of {FUSIONS}, got '{fusion}'")
        if geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got '{geometry}'")
        self.fusion, self.use_ffn, self.geometry = fusion, use_ffn, geometry
        self.mask_outside_views = mask_outside_views
        self.level_correction = level_correction
        self.undistort_iterations = undistort_iterations
        self.regression_scale = regression_scale
        self.offset_scale = offset_scale
        self.offset_query = offset_query
        self.proj_attn = ProjectiveAttention(d_model, n_heads, n_levels, n_points, init_radius=sampling_radius)
        if fusion != "mean":
            self.feature_update_mlp = nn.Linear(d_model, d_model)
        if fusion == "attention":
            self.view_score = nn.Linear(d_model, 1)
        self.dropout2 = nn.Dropout(dropout)
        self.norm2 = nn.LayerNorm(d_model)
        if use_ffn:
            self.linear1 = nn.Linear(d_model, ffn_dim)
            self.linear2 = nn.Linear(ffn_dim, d_model)
            self.dropout3 = nn.Dropout(dropout)
            self.dropout4 = nn.Dropout(dropout)
            self.norm3 = nn.LayerNorm(d_model)
        self.class_embed = nn.Linear(d_model, 2)
        self.pose_embed = OffsetHead(d_model)
        if geometry == "regression":
            self.pose_regress = MLP(d_model, d_model, 3, 3)
            nn.init.zeros_(self.pose_regress.layers[-1].weight)
            nn.init.zeros_(self.pose_regress.layers[-1].bias)

    def _fuse(self, s: Tensor, inside: Tensor) -> Tensor:
        """s: (B, V, L, C), inside: (B, V, L) -> fused (B, L, C)."""
        if self.fusion == "attention":
            logits = self.view_score(s).squeeze(-1).masked_fill(~inside, -1e4)  # (B, V, L)
            w = logits.softmax(1) * inside.any(1, keepdim=True).to(s.dtype)
            return self.feature_update_mlp((w.unsqueeze(-1) * s).sum(1))
        m = s.mean(1)  # plain mean over all V views, zeros included (published)
        return m if self.fusion == "mean" else self.feature_update_mlp(m)

    def forward(
        self,
        tgt: Tensor,
        query_pos: Tensor,
        ref: Tensor,
        features: Sequence[Tensor],
        cams: Cameras,
        net_size: Tuple[int, int],
        num_joints: int,
        refine_idx: Optional[Tensor] = None,
        refine_above: Optional[float] = None,
        zero_unrefined: bool = False,
        heat_evidence: Optional[Tensor] = None,
        heat_stride: float = 4.0,
    ) -> LayerOutput:
        """Run the layer on L = Q_active * J query points.

        Args:
            tgt, query_pos: (B, L, C). ref: (B, L, 3) current 3D joints (mm).
            features: per level, the views' maps as :class:`FeatureRows`.
            cams: camera tensors with V views. net_size: (W_n, H_n).
            num_joints: J.
            refine_idx: (B, R) indices (into the Q_active queries) of the queries whose 2D
                joints are refined and triangulated; None refines all, or, with
                ``refine_above``, the queries whose score in this layer exceeds it (the
                published evaluation: only selected queries are triangulated).
            zero_unrefined: the published query flow: the selection is :func:`select_official`
                and every query not refined gets exactly 0 as its 3D output.
            heat_evidence: (B, V, J, H_h, W_h) the heatmap evidence
                (:func:`~mvgformer.model.heatmaps.heatmap_evidence`) that ``view_weights`` other
                than ``learned`` read; None: this layer uses the learned weights.
            heat_stride: network-input pixels per heatmap pixel.
        """
        B, L, C = tgt.shape
        Qa = L // num_joints
        r, inside = project_to_views(ref.detach(), cams, net_size, self.projection)  # (B, V, L, 2), (B, V, L)
        refs: List[Tensor] = []
        for feat in features:
            Hl, Wl = feat.height, feat.width
            if self.level_correction:
                corr = torch.tensor([Wl / max(Wl - 1, 1), Hl / max(Hl - 1, 1)], dtype=r.dtype, device=r.device)
                refs.append(r * corr)
            else:
                refs.append(r)
        s = self.proj_attn(tgt + query_pos, refs, features, inside)  # (B, V, L, C)
        f = self.norm2(tgt + self.dropout2(self._fuse(s, inside)))
        if self.use_ffn:
            f = self.norm3(f + self.dropout4(self.linear2(self.dropout3(F.relu(self.linear1(f))))))
        prob = self.class_embed(f).sigmoid().view(B, Qa, num_joints, 2).mean(2)  # (B, Qa, 2)

        # the queries to refine: (B, R*J) point indices
        count = None
        if refine_idx is None and refine_above is not None:
            select = select_official if zero_unrefined else select_above
            refine_idx, count = select(prob[..., 1], refine_above)
        if refine_idx is None:
            point_idx = None
            s_r, r_r, inside_r, f_r, ref_r = s, r, inside, f, ref
        else:
            J = num_joints
            point_idx = (refine_idx.unsqueeze(-1) * J + torch.arange(J, device=tgt.device)).flatten(1)  # (B, R*J)
            V = s.shape[1]
            gather_v = point_idx[:, None, :].expand(B, V, -1)
            s_r = s.gather(2, gather_v.unsqueeze(-1).expand(-1, -1, -1, C))
            r_r = r.gather(2, gather_v.unsqueeze(-1).expand(-1, -1, -1, 2))
            inside_r = inside.gather(2, gather_v)
            f_r = f.gather(1, point_idx.unsqueeze(-1).expand(-1, -1, C))
            ref_r = ref.gather(1, point_idx.unsqueeze(-1).expand(-1, -1, 3))
        head_in = s_r + f_r.unsqueeze(1) if self.offset_query else s_r  # (B, V, R*J, C)
        out = self.pose_embed(head_in)  # (B, V, R*J, 3)
        net = torch.tensor(net_size, dtype=out.dtype, device=out.device)
        uv = r_r * net + self.offset_scale * out[..., :2]  # refined 2D in network pixels
        logits = out[..., 2]
        if self.mask_outside_views:
            logits = logits.masked_fill(~inside_r, -1e4)
        if self.view_weights == "learned" or heat_evidence is None:
            conf = view_weights("learned", logits)  # (B, V, R*J) over views
        else:
            heat = heatmap_at(heat_evidence, uv, heat_stride)  # (B, V, R*J)
            if self.mask_outside_views:
                heat = heat.masked_fill(~inside_r, 0.0)
            conf = view_weights(self.view_weights, logits, heat, getattr(self, "heat_gain", 1.0))
        if self.geometry == "triangulation":
            X, valid = triangulate_from_views(uv, conf, cams, self.undistort_iterations, self.triangulation)
            X = torch.where(valid.unsqueeze(-1), X.to(ref.dtype), ref_r.detach())
        else:
            X = ref_r.detach() + self.regression_scale * self.pose_regress(f_r)
        if point_idx is None:
            new_ref = X
        elif zero_unrefined:  # only the real (not padded) selections get their 3D output
            real_b, real_r = real_entries(refine_idx, count)
            J = num_joints
            new_ref = ref.new_zeros(B, Qa, J, 3)
            new_ref[real_b, refine_idx[real_b, real_r]] = X.view(B, -1, J, 3)[real_b, real_r].to(ref.dtype)
            new_ref = new_ref.view(B, Qa * J, 3)
        else:
            new_ref = ref.detach().scatter(1, point_idx.unsqueeze(-1).expand(-1, -1, 3), X)
        return LayerOutput(
            tgt=f, prob=prob, ref=new_ref, uv=uv, conf=conf, refined_3d=X, refined=refine_idx, refined_count=count
        )
