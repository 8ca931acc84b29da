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

import numpy as np
import torch
from torch import Tensor

from ..geometry.network_views import project_to_views, triangulate_from_views, view_weights


@dataclass
class JointPoints:
    """The 3D points found for the J joint types of one sample (padded to K per type)."""

    xyz: Tensor  # (J, K, 3) world mm
    score: Tensor  # (J, K) mean score of the supporting 2D candidates
    views: Tensor  # (J, K) number of supporting views
    valid: Tensor  # (J, K) bool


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
    ok = valid[ha_v, :, ha_m] & valid[hb_v, :, hb_m]  # (H, J)
    # only the hypotheses of two valid candidates are computed: N of them, in (h, j) order
    hyp_h, hyp_j = ok.nonzero().unbind(1)  # (N,), (N,)
    N = hyp_h.numel()
    nid = torch.arange(N)
    av, bv, am, bm = ha_v[hyp_h], hb_v[hyp_h], ha_m[hyp_h], hb_m[hyp_h]  # (N,) each
    # two-view triangulation of every hypothesis: its two cameras as a batch of N pairs
    pair = torch.stack([av, bv], 1)  # (N, 2) views
    pair_cams = {k: cams[k][0][pair] for k in cams}  # (N, 2, ...)
    pts = torch.stack([uv[av, hyp_j, am], uv[bv, hyp_j, bm]], 1)[:, :, None]  # (N, 2, 1, 2)
    X, tri_ok = triangulate_from_views(pts, torch.ones(N, 2, 1, dtype=uv.dtype), pair_cams, undistort_iterations)
    X, tri_ok = X[:, 0], tri_ok[:, 0]  # (N, 3), (N,)
    r, inside = project_to_views(X[None], cams, net_size)  # (1, V, N, 2), (1, V, N)
    proj = r[0] * torch.tensor(net_size, dtype=r.dtype)  # (V, N, 2)
    cand = uv[:, hyp_j]  # (V, N, M, 2) the candidates of each hypothesis' joint
    d = (proj[:, :, None] - cand).norm(dim=-1)  # (V, N, M)
    d = torch.where(valid[:, hyp_j], d, torch.full_like(d, float("inf")))
    dmin, nearest = d.min(-1)  # (V, N)
    support = (dmin < max_px) & inside[0] & tri_ok[None]
    # the generating candidates must support their own hypothesis (epipolar consistency)
    own = support[av, nid] & support[bv, nid]  # (N,)
    support = support & own[None]

    # greedy acceptance per joint type (numpy: a scalar loop over the supported hypotheses)
    support_np, nearest_np = support.numpy(), nearest.numpy()  # (V, N)
    score_np = score.numpy()  # (V, J, M)
    hyp_j_np = hyp_j.numpy()
    av_np, bv_np, am_np, bm_np = av.numpy(), bv.numpy(), am.numpy(), bm.numpy()
    accepted = []  # (joint, views, candidates) of every accepted point
    for j in range(J):
        mine = np.nonzero(hyp_j_np == j)[0]  # this joint's hypotheses, in ascending h
        sup_j, near_j = support_np[:, mine], nearest_np[:, mine]  # (V, N_j)
        count = sup_j.sum(0)  # (N_j,)
        cand_score = np.where(sup_j, np.take_along_axis(score_np[:, j], near_j, axis=1), 0.0).sum(0)
        used = np.zeros((V, M), dtype=bool)
        for i in np.argsort(-(count * 1e3 + cand_score), kind="stable"):
            if count[i] < min_views:
                break
            n = mine[i]  # its index among the N hypotheses
            if used[av_np[n], am_np[n]] or used[bv_np[n], bm_np[n]]:
                continue
            views = np.nonzero(sup_j[:, i])[0]
            cands = near_j[views, i]
            free = ~used[views, cands]
            views, cands = views[free], cands[free]
            if views.size < min_views:
                continue
            used[views, cands] = True
            accepted.append((j, views, cands))

    # re-triangulate every accepted point from all its supporting candidates, in one solve
    n = len(accepted)
    p2 = torch.zeros(V, max(n, 1), 2, dtype=uv.dtype)
    wk = torch.zeros(V, max(n, 1), dtype=uv.dtype)
    joint = torch.tensor([j for j, _, _ in accepted], dtype=torch.long)
    for k, (j, views, cands) in enumerate(accepted):
        views_t, cands_t = torch.from_numpy(views), torch.from_numpy(cands)
        p2[views_t, k] = uv[views_t, j, cands_t]
        wk[views_t, k] = score[views_t, j, cands_t]
    # the fusion the decoder's view_weights=heatmap uses: each view weighted by its heatmap value
    fused = view_weights("heatmap", heat=wk[None], present=wk[None] > 0)  # (1, V, n)
    Xk, okk = triangulate_from_views(p2[None], fused, cams, undistort_iterations)
    Xk, okk = Xk[0, :n], okk[0, :n]
    nviews = (wk[:, :n] > 0).sum(0)
    sk = wk[:, :n].sum(0) / nviews.clamp(min=1)
    joint, Xk, sk, nviews = joint[okk], Xk[okk], sk[okk], nviews[okk]
    per_joint = torch.bincount(joint, minlength=J)
    K = max(1, int(per_joint.max()) if joint.numel() else 1)
    slot = torch.arange(joint.numel()) - (torch.cumsum(per_joint, 0) - per_joint)[joint]  # rank within its joint
    xyz = uv.new_zeros(J, K, 3)
    sc = uv.new_zeros(J, K)
    nv = torch.zeros(J, K, dtype=torch.long)
    vd = torch.zeros(J, K, dtype=torch.bool)
    xyz[joint, slot], sc[joint, slot], nv[joint, slot], vd[joint, slot] = Xk, sk, nviews, True
    return JointPoints(xyz=xyz, score=sc, views=nv, valid=vd)
