"""The geometry module's per-view weights (view_weights): a distribution over the views, and
heatmap evidence that lets the triangulation follow the views whose 2D joints are right."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvgformer.geometry.network_views import VIEW_WEIGHTS, triangulate_from_views, view_weights


def _look_at(centre: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-to-camera rotation of a z-up camera at ``centre`` looking at ``target``."""
    z = target - centre
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


def _rig(V: int = 4):
    """V pinhole cameras (no distortion, network input = image) on a circle around the origin."""
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    Ks, Rs, ts = [], [], []
    for v in range(V):
        a = 2 * np.pi * v / V
        c = np.array([4000 * np.cos(a), 4000 * np.sin(a), 1500.0])
        R = _look_at(c, np.array([0.0, 0.0, 900.0]))
        Ks.append(K), Rs.append(R), ts.append(-R @ c)
    cams = {
        "K": torch.tensor(np.stack(Ks))[None].float(),
        "R": torch.tensor(np.stack(Rs))[None].float(),
        "t": torch.tensor(np.stack(ts))[None].float(),
        "dist": torch.zeros(1, V, 5),
        "image_size": torch.tensor([[640.0, 480.0]]).expand(1, V, 2).clone(),
        "affine": torch.eye(3).expand(1, V, 3, 3).clone(),
    }
    P = np.stack([K @ np.hstack([R, t[:, None]]) for K, R, t in zip(Ks, Rs, ts)])  # (V, 3, 4)
    return cams, P


def _dlt(P: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Unweighted DLT (Hartley & Zisserman 12.2) of one point from its views, numpy."""
    rows = []
    for Pv, (u, v) in zip(P, uv):
        rows += [u * Pv[2] - Pv[0], v * Pv[2] - Pv[1]]
    X = np.linalg.svd(np.stack(rows))[2][-1]
    return X[:3] / X[3]


def test_heatmap_evidence_makes_the_triangulation_follow_the_clean_views():
    cams, P = _rig(4)
    rng = np.random.default_rng(0)
    X = rng.uniform([-800, -800, 300], [800, 800, 1600], size=(6, 3))  # (L, 3) world mm
    Xh = np.hstack([X, np.ones((6, 1))])
    uv = np.einsum("vij,lj->vli", P, Xh)
    uv = uv[..., :2] / uv[..., 2:]  # (V, L, 2) exact projections
    bad = uv.copy()
    bad[2] += 60.0  # view 2's 2D joints far off ...
    heat = np.full((4, 6), 0.9)
    heat[2] = 0.01  # ... where its heatmap has (almost) no evidence
    clean = np.stack([_dlt(P[[0, 1, 3]], uv[[0, 1, 3], i]) for i in range(6)])  # the clean views alone
    uv_t = torch.tensor(bad)[None].float()
    logits = torch.zeros(1, 4, 6)  # a learned confidence that cannot tell the views apart
    for mode, tol in (("heatmap", 5.0), ("product", 5.0)):
        w = view_weights(mode, logits, torch.tensor(heat)[None].float())
        Xw, ok = triangulate_from_views(uv_t, w, cams)
        assert ok.all()
        err = np.linalg.norm(Xw[0].numpy() - clean, axis=-1)
        assert err.max() < tol, (mode, err)
    Xl, _ = triangulate_from_views(uv_t, view_weights("learned", logits), cams)
    assert np.linalg.norm(Xl[0].numpy() - clean, axis=-1).min() > 20.0  # uniform weights are pulled off


@pytest.mark.parametrize("mode", VIEW_WEIGHTS)
def test_view_weights_are_a_distribution_over_the_views(mode):
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(2, 5, 7, generator=g) * 3
    heat = torch.rand(2, 5, 7, generator=g) - 0.2  # some negative heatmap values too
    w = view_weights(mode, logits, heat, heat_gain=torch.tensor(0.7))
    assert (w >= 0).all()
    torch.testing.assert_close(w.sum(1), torch.ones(2, 7))
    present = torch.rand(2, 5, 7, generator=g) > 0.4
    present[0, :, 0] = False  # a point no view has
    wp = view_weights(mode, logits, heat, heat_gain=0.7, present=present)
    assert (wp[~present] == 0).all()
    has = present.any(1)
    torch.testing.assert_close(wp.sum(1)[has], torch.ones(int(has.sum())))
    assert (wp.sum(1)[~has] == 0).all()


def test_view_weights_hand_computed():
    logits = torch.tensor([[[0.0], [1.0], [2.0]]])  # (1, V=3, L=1)
    heat = torch.tensor([[[0.5], [0.25], [0.0]]])
    e = np.exp([0.0, 1.0, 2.0])
    np.testing.assert_allclose(view_weights("learned", logits)[0, :, 0], e / e.sum(), rtol=1e-6)
    h = np.array([0.5, 0.25, 1e-3])  # floored at HEAT_FLOOR
    np.testing.assert_allclose(view_weights("heatmap", heat=heat)[0, :, 0], h / h.sum(), rtol=1e-5)
    np.testing.assert_allclose(view_weights("product", logits, heat)[0, :, 0], e * h / (e * h).sum(), rtol=1e-5)
    g = e * h**0.5
    np.testing.assert_allclose(view_weights("gated", logits, heat, 0.5)[0, :, 0], g / g.sum(), rtol=1e-5)


def test_view_weights_name_what_they_miss():
    with pytest.raises(ValueError, match="view_weights must be one of"):
        view_weights("softmax", torch.zeros(1, 2, 1))
    with pytest.raises(ValueError, match="needs the heatmap evidence"):
        view_weights("product", torch.zeros(1, 2, 1))
