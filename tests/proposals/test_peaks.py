"""heatmap_peaks against Gaussians placed at known sub-pixel positions (numpy)."""

import numpy as np
import torch

from mvgformer.proposals import heatmap_peaks


def _gauss(h, w, centres, sigma=2.0, amp=None):
    ys, xs = np.mgrid[0:h, 0:w]
    out = np.zeros((h, w))
    for i, (cx, cy) in enumerate(centres):
        a = 1.0 if amp is None else amp[i]
        out = np.maximum(out, a * np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2) / (2 * sigma**2)))
    return out


def test_subpixel_positions_in_input_pixels():
    centres = [(10.3, 7.8), (30.65, 20.2), (55.5, 33.45)]
    hm = torch.tensor(_gauss(48, 80, centres))[None, None].float()
    uv, score, valid = heatmap_peaks(hm, stride=4.0, threshold=0.2, max_peaks=5)
    assert valid[0, 0].sum() == 3 and not valid[0, 0, 3:].any()
    got = sorted(uv[0, 0][valid[0, 0]].tolist())
    want = sorted([((cx + 0.5) * 4 - 0.5, (cy + 0.5) * 4 - 0.5) for cx, cy in centres])
    np.testing.assert_allclose(got, want, atol=0.02)  # log-parabola is exact for a Gaussian
    assert torch.all(score[0, 0, :3] > 0.9)


def test_threshold_and_order():
    hm = torch.tensor(_gauss(32, 32, [(5, 5), (20, 20), (26, 8)], amp=[0.9, 0.15, 0.5]))[None, None].float()
    uv, score, valid = heatmap_peaks(hm, stride=1.0, threshold=0.2, max_peaks=3)
    assert valid[0, 0].tolist() == [True, True, False]  # the 0.15 peak is below the threshold
    np.testing.assert_allclose(score[0, 0, :2].numpy(), [0.9, 0.5], atol=1e-4)
    np.testing.assert_allclose(uv[0, 0, 0].numpy(), [5, 5], atol=1e-3)
    uv, score, valid = heatmap_peaks(hm, stride=1.0, threshold=0.1, max_peaks=1)
    assert uv.shape == (1, 1, 1, 2) and float(score[0, 0, 0]) > 0.89


def test_flat_heatmap_has_no_peaks():
    uv, score, valid = heatmap_peaks(torch.zeros(2, 3, 8, 8), stride=4.0)
    assert not valid.any() and torch.isfinite(uv).all()
