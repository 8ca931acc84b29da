"""The learning-free last step (model.net.final_step=peaks): joints snapped to their own heatmap
peaks and triangulated again."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvgformer.model.heatmaps import gaussian_heatmaps
from mvgformer.model.peak_snap import peak_step, snap_to_peaks

STRIDE = 4.0


def _heatmaps(peaks: torch.Tensor, size=(24, 32), sigma: float = 2.0) -> torch.Tensor:
    """(1, 1, J, H_h, W_h) one view's heatmaps with a Gaussian at each (J, 2) input-pixel peak."""
    J = peaks.shape[0]
    return gaussian_heatmaps(peaks.view(1, 1, J, 2), torch.ones(1, 1, J, dtype=torch.bool), size, STRIDE, sigma)[None]


def test_a_point_lands_where_the_heatmap_and_its_prior_agree_to_a_fraction_of_a_pixel():
    peaks = torch.tensor([[41.3, 29.9], [90.2, 50.7]])  # off the pixel centres, input px
    hm = _heatmaps(peaks, sigma=2.0)
    start = peaks + torch.tensor([[7.0, -5.0], [-9.0, 6.0]])  # 1.5-2.5 heatmap pixels away
    for sigma, share in ((2.0, 0.5), (1.0, 0.2), (100.0, 1.0)):
        uv, value = snap_to_peaks(hm, start.view(1, 1, 2, 2), STRIDE, radius=4, sigma=sigma)
        # a Gaussian heatmap (std 2 heatmap px) times a Gaussian prior (std sigma) around the start
        # peaks at the precision-weighted mean: start + sigma^2 / (sigma^2 + 2^2) (peak - start)
        want = start + share * (peaks - start)
        torch.testing.assert_close(uv.view(2, 2), want, atol=0.1, rtol=0)
    assert (value > 0.9).all()  # sigma 100: on the peaks


def test_each_point_reads_its_own_joint_and_the_prior_prefers_the_near_peak():
    # joint 0's heatmap has a weak peak (0.6) one heatmap pixel from the point and a full one 4 away;
    # joint 1's heatmap has its peak where the point is, which joint 0 must not read
    hm = torch.zeros(1, 1, 2, 24, 32)
    hm[0, 0, 0, 10, 11] = 0.6
    hm[0, 0, 0, 10, 15] = 1.0
    hm[0, 0, 1, 10, 10] = 1.0
    point = torch.tensor([[10.0, 10.0]]) * STRIDE + (STRIDE - 1) / 2  # heatmap pixel (10, 10) in input px
    uv, value = snap_to_peaks(hm, point.expand(2, 2).reshape(1, 1, 2, 2), STRIDE, radius=5, sigma=2.0)
    # posteriors: 0.6 exp(-1 / 8) = 0.53 against 1.0 exp(-16 / 8) = 0.14
    assert value[0, 0, 0].item() == pytest.approx(0.6)
    assert uv[0, 0, 0, 0].item() == pytest.approx(11 * STRIDE + (STRIDE - 1) / 2, abs=0.5 * STRIDE)
    assert value[0, 0, 1].item() == pytest.approx(1.0)
    # with a flat prior (large sigma) the full peak wins
    _, flat = snap_to_peaks(hm, point.expand(2, 2).reshape(1, 1, 2, 2), STRIDE, radius=5, sigma=100.0)
    assert flat[0, 0, 0].item() == pytest.approx(1.0)


def test_a_window_outside_the_heatmap_reads_nothing_and_bad_settings_are_named():
    hm = torch.ones(1, 1, 1, 8, 8)
    uv, value = snap_to_peaks(hm, torch.tensor([[[[-100.0, -100.0]]]]), STRIDE, radius=2)
    assert value.item() == 0.0
    with pytest.raises(ValueError, match="radius"):
        snap_to_peaks(hm, uv, STRIDE, radius=-1)
    with pytest.raises(ValueError, match="sigma"):
        snap_to_peaks(hm, uv, STRIDE, sigma=0.0)


def _look_at(centre: np.ndarray, target: np.ndarray) -> np.ndarray:
    z = target - centre
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def _rig(V: int = 4, scale: float = 0.25):
    """V pinhole cameras around the origin, a 160 x 96 network input (image 640 x 384, affine x
    ``scale``: 1/4 by default)."""
    K = np.array([[400.0, 0, 320], [0, 400.0, 192], [0, 0, 1]])
    A = np.diag([scale, scale, 1.0])
    Rs, ts, Ps = [], [], []
    for v in range(V):
        a = 2 * np.pi * v / V + 0.3
        c = np.array([4500 * np.cos(a), 4500 * np.sin(a), 1600.0])
        R = _look_at(c, np.array([0.0, 0.0, 900.0]))
        Rs.append(R), ts.append(-R @ c), Ps.append(A @ K @ np.hstack([R, (-R @ c)[:, None]]))
    cams = {
        "K": torch.tensor(K).float().expand(1, V, 3, 3).clone(),
        "R": torch.tensor(np.stack(Rs))[None].float(),
        "t": torch.tensor(np.stack(ts))[None].float(),
        "dist": torch.zeros(1, V, 5),
        "image_size": torch.tensor([[640.0, 384.0]]).expand(1, V, 2).clone(),
        "affine": torch.tensor(A).float().expand(1, V, 3, 3).clone(),
    }
    return cams, np.stack(Ps)  # network-pixel projection matrices (V, 3, 4)


def test_the_step_recovers_the_joints_from_their_peaks_and_ignores_a_view_without_evidence():
    J, V = 3, 4
    cams, P = _rig(V)
    rng = np.random.default_rng(0)
    X = rng.uniform([-600, -600, 400], [600, 600, 1500], size=(J, 3))  # (J, 3) one person, world mm
    proj = np.einsum("vij,lj->vli", P, np.hstack([X, np.ones((J, 1))]))
    uv = proj[..., :2] / proj[..., 2:]  # (V, J, 2) network px
    hm = torch.cat([_heatmaps(torch.tensor(uv[v]).float(), size=(24, 40)) for v in range(V)], 1)  # (1, V, J, 24, 40)
    hm[0, 1, 2] = 0.0  # joint 2 is occluded in view 1: no evidence there
    start = torch.tensor(X + rng.normal(0, 40.0, size=X.shape)).float()[None]  # (1, J, 3) 40 mm off
    conf = torch.full((1, V, J), 1.0 / V)
    truth = torch.tensor(X).float()
    one, _, _ = peak_step(start, conf, hm, cams, (160, 96), iterations=1)
    got, peaks, w = peak_step(start, conf, hm, cams, (160, 96), iterations=8)
    e0, e1, err = ((p[0] - truth).norm(dim=-1) for p in (start, one, got))
    # each round moves every view's point part of the way to its peak (the prior is re-centred on
    # the new projection), so the rounds converge on the peaks' triangulation: 40 mm -> a few mm
    assert (e1 < e0).all() and (err < e1).all(), (e0, e1, err)
    assert (err < 5.0).all(), err
    torch.testing.assert_close(w.sum(1), torch.ones(1, J))
    assert w[0, 1, 2].item() == 0.0  # the view without evidence has no weight
    torch.testing.assert_close(peaks[0, 0], torch.tensor(uv[0]).float(), atol=0.3, rtol=0)


def test_a_joint_with_one_view_of_evidence_keeps_its_position():
    J, V = 1, 3
    cams, P = _rig(V)
    X = np.array([[100.0, -50.0, 1000.0]])
    proj = np.einsum("vij,lj->vli", P, np.hstack([X, np.ones((1, 1))]))
    uv = proj[..., :2] / proj[..., 2:]
    hm = torch.cat([_heatmaps(torch.tensor(uv[v]).float(), size=(24, 40)) for v in range(V)], 1)
    hm[0, 1:] = 0.0  # only view 0 sees it
    start = torch.tensor(X + 30.0).float()[None]
    got, _, _ = peak_step(start, torch.full((1, V, J), 1.0 / V), hm, cams, (160, 96))
    torch.testing.assert_close(got, start)
    with pytest.raises(ValueError, match="final_step_weights"):
        peak_step(start, torch.full((1, V, J), 1.0 / V), hm, cams, (160, 96), weights="mean")
