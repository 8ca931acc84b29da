"""Cross-view association of one joint type's 2D candidates by reprojection consistency.

Every pair of candidates from two different views is triangulated into a 3D hypothesis and
reprojected into all views; a view supports the hypothesis when one of its candidates lies
within ``max_px`` of the reprojection. Hypotheses are accepted greedily (most supporting
views first, then the largest summed candidate score); each 2D candidate is used at most once,
and an accepted point is re-triangulated from all its supporting candidates, weighted by their
scores. No part of it is learned.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Tuple

import torch
from torch import Tensor

from ..model.geometry_module import project_to_views, triangulate_from_views


@dataclass
class JointPoints:
    """The 3D points found for the J joint types of one sample (padded to K per type)."""

    xyz: Tensor  # (J, K, 3) world mm
    score: Tensor  # (J, K) mean score of the supporting 2D candidates
    views: Tensor  # (J, K) number of supporting views
    valid: Tensor  # (J, K) bool


def _one_sample(cams: Dict[str, Tensor], b: int) -> Dict[str, Tensor]:
    return {k: v[b : b + 1] for k, v in cams.items()}


@torch.no_grad()
def associate(
    uv: Tensor,
    score: Tensor,
    valid: Tensor,
    cams: Dict[str, Tensor],
    net_size: Tuple[int, int],
    max_px: float = 8.0,
    min_views: int = 2,
    undistort_iterations: int = 5,
) -> JointPoints:
    """3D points per joint type from one sample's per-view 2D candidates.

    Args:
        uv: (V, J, M, 2) candidates in network-input pixels; score, valid: (V, J, M).
        cams: the sample's camera tensors, each with a leading batch dimension of 1.
        net_size: (W_n, H_n). max_px: reprojection gate, network-input pixels.
        min_views: views that must support an accepted point (>= 2).
    Returns:
        :class:`JointPoints` with K = the most points found for any joint type (at least 1).
    """
    V, J, M, _ = uv.shape
    if V < 2:
        raise ValueError(f"association needs at least 2 views, got {V}")
    va, vb = torch.triu_indices(V, V, offset=1)  # (Pv,) view pairs
    ma, mb = torch.meshgrid(torch.arange(M), torch.arange(M), indexing="ij")
    ma, mb = ma.flatten(), mb.flatten()  # (M*M,)
    # hypotheses h = (view pair, candidate a, candidate b), for every joint: (J, H)
    ha_v = va[:, None].expand(-1, M * M).flatten()
    hb_v = vb[:, None].expand(-1, M * M).flatten()
    ha_m = ma[None].expand(len(va), -1).flatten()
    hb_m = mb[None].expand(len(va), -1).flatten()
    H = ha_v.numel()
    ok = valid[ha_v, :, ha_m] & valid[hb_v, :, hb_m]  # (H, J)
    # two-view triangulation of every hypothesis: weights one-hot on its two views
    pts = torch.zeros(V, H, J, 2, dtype=uv.dtype)
    w = torch.zeros(V, H, J, dtype=uv.dtype)
    hid = torch.arange(H)
    pts[ha_v, hid] = uv[ha_v, :, ha_m]
    pts[hb_v, hid] = uv[hb_v, :, hb_m]
    w[ha_v, hid] = ok.to(uv.dtype)
    w[hb_v, hid] = ok.to(uv.dtype)
    X, tri_ok = triangulate_from_views(pts.flatten(1, 2)[None], w.flatten(1, 2)[None], cams, undistort_iterations)
    X, tri_ok = X[0], tri_ok[0] & ok.flatten()  # (H*J, 3), (H*J,)
    r, inside = project_to_views(X[None], cams, net_size)  # (1, V, H*J, 2), (1, V, H*J)
    proj = (r[0] * torch.tensor(net_size, dtype=r.dtype)).view(V, H, J, 2)
    inside = inside[0].view(V, H, J)
    d = (proj[:, :, :, None] - uv[:, None]).norm(dim=-1)  # (V, H, J, M)
    d = torch.where(valid[:, None], d, torch.full_like(d, float("inf")))
    dmin, nearest = d.min(-1)  # (V, H, J)
    support = (dmin < max_px) & inside & tri_ok.view(1, H, J)
    # the generating candidates must support their own hypothesis (epipolar consistency)
    own = support[ha_v, hid] & support[hb_v, hid]  # (H, J)
    support = support & own[None]

    found, found_s, found_v = [], [], []
    for j in range(J):  # greedy acceptance per joint type
        sup_j, near_j = support[:, :, j], nearest[:, :, j]  # (V, H)
        count = sup_j.sum(0)  # (H,)
        cand_score = (torch.where(sup_j, score[:, j].gather(1, near_j), torch.zeros_like(dmin[:, :, j]))).sum(0)
        order = torch.argsort(count.float() * 1e3 + cand_score, descending=True)
        used = torch.zeros(V, M, dtype=torch.bool)
        pts_j, s_j, v_j = [], [], []
        for h in order.tolist():
            if count[h] < min_views:
                break
            views = sup_j[:, h].nonzero().flatten()
            cands = near_j[views, h]
            free = ~used[views, cands]
            views, cands = views[free], cands[free]
            if views.numel() < min_views or used[ha_v[h], ha_m[h]] or used[hb_v[h], hb_m[h]]:
                continue
            used[views, cands] = True
            pts_j.append((views, cands))
        if pts_j:  # re-triangulate every accepted point from all its supporting candidates
            K = len(pts_j)
            p2 = torch.zeros(V, K, 2, dtype=uv.dtype)
            wk = torch.zeros(V, K, dtype=uv.dtype)
            for k, (views, cands) in enumerate(pts_j):
                p2[views, k] = uv[views, j, cands]
                wk[views, k] = score[views, j, cands]
            Xk, okk = triangulate_from_views(p2[None], wk[None], cams, undistort_iterations)
            Xk, okk = Xk[0], okk[0]
            sk = wk.sum(0) / (wk > 0).sum(0).clamp(min=1)
            found.append(Xk[okk]); found_s.append(sk[okk]); found_v.append((wk > 0).sum(0)[okk])
        else:
            found.append(uv.new_zeros(0, 3)); found_s.append(uv.new_zeros(0)); found_v.append(torch.zeros(0, dtype=torch.long))
    K = max(1, max(f.shape[0] for f in found))
    xyz = uv.new_zeros(J, K, 3)
    sc = uv.new_zeros(J, K)
    nv = torch.zeros(J, K, dtype=torch.long)
    vd = torch.zeros(J, K, dtype=torch.bool)
    for j in range(J):
        n = found[j].shape[0]
        xyz[j, :n], sc[j, :n], nv[j, :n], vd[j, :n] = found[j], found_s[j], found_v[j], True
    return JointPoints(xyz=xyz, score=sc, views=nv, valid=vd)
