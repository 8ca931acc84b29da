"""The heatmap evidence the decoder reads at its refined 2D joints (view_weights)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvgformer.model.heatmaps import gaussian_heatmaps, heatmap_at, heatmap_evidence


def _bilinear(img: np.ndarray, x: float, y: float) -> float:
    """numpy bilinear read of img (H, W) at pixel coordinates (x, y), 0 outside."""
    H, W = img.shape
    x0, y0 = int(np.floor(x)), int(np.floor(y))
    out = 0.0
    for dx in (0, 1):
        for dy in (0, 1):
            xi, yi = x0 + dx, y0 + dy
            w = (1 - abs(x - xi)) * (1 - abs(y - yi))
            if 0 <= xi < W and 0 <= yi < H:
                out += w * img[yi, xi]
    return out


def test_each_point_reads_its_own_joint_heatmap_in_each_view():
    g = torch.Generator().manual_seed(0)
    B, V, J, Hh, Wh, stride = 1, 2, 3, 12, 16, 4.0
    hm = torch.rand(B, V, J, Hh, Wh, generator=g)
    uv = torch.rand(B, V, 2 * J, 2, generator=g) * torch.tensor([Wh * stride, Hh * stride])  # R = 2 queries
    got = heatmap_at(heatmap_evidence(hm, window=1), uv, stride)  # (B, V, R*J)
    for v in range(V):
        for point in range(2 * J):
            j = point % J
            x, y = (uv[0, v, point].numpy() + 0.5) / stride - 0.5
            assert got[0, v, point].item() == pytest.approx(_bilinear(hm[0, v, j].numpy(), x, y), abs=1e-5)


def test_a_joint_on_its_peak_reads_one_and_far_from_it_nothing():
    stride = 4.0
    joints = torch.tensor([[[[41.5, 29.5], [101.5, 61.5]]]])  # (N=1, P=1, J=2, 2) input px, on pixel centres
    hm = gaussian_heatmaps(joints, torch.ones(1, 1, 2, dtype=torch.bool), (24, 32), stride)[None]  # (1, 1, 2, 24, 32)
    on = heatmap_at(heatmap_evidence(hm, 1), joints.view(1, 1, 2, 2), stride)
    torch.testing.assert_close(on, torch.ones(1, 1, 2), atol=1e-4, rtol=0)
    near = joints.view(1, 1, 2, 2) + torch.tensor([4.0, 0.0])  # one heatmap pixel off
    assert (heatmap_at(heatmap_evidence(hm, 1), near, stride) < 0.9).all()
    assert (heatmap_at(heatmap_evidence(hm, 3), near, stride) > 0.99).all()  # the window's maximum
    swapped = joints.view(1, 1, 2, 2).flip(2)  # each joint read on the other joint's peak
    assert (heatmap_at(heatmap_evidence(hm, 3), swapped, stride) < 1e-3).all()


def test_the_window_must_be_odd():
    with pytest.raises(ValueError, match="heatmap_window must be odd"):
        heatmap_evidence(torch.zeros(1, 1, 1, 4, 4), 2)
