"""2D joint candidates from heatmaps: local maxima with sub-pixel refinement."""

from __future__ import annotations

from typing import Tuple

import torch
import torch.nn.functional as F
from torch import Tensor


def log_parabola_step(lo: Tensor, c: Tensor, hi: Tensor) -> Tensor:
    """Sub-pixel offset, in [-0.5, 0.5] pixels, of the vertex of the parabola through the log
    heatmap values ``lo``, ``c``, ``hi`` at -1, 0, +1 (exact for a Gaussian peak); 0 where
    ``c`` is not a strict maximum of the three. Any matching shapes."""
    denom = lo + hi - 2 * c  # <= 0 at a maximum
    step = torch.where(denom < -1e-6, 0.5 * (lo - hi) / denom.clamp(max=-1e-6), torch.zeros_like(c))
    return step.clamp(-0.5, 0.5)


@torch.no_grad()
def heatmap_peaks(
    heatmaps: Tensor, stride: float, threshold: float = 0.2, max_peaks: int = 8, window: int = 3
) -> Tuple[Tensor, Tensor, Tensor]:
    """The strongest local maxima of every heatmap, in network-input pixels.

    A pixel is a peak when it is the maximum of its ``window`` x ``window`` neighbourhood (odd)
    and exceeds ``threshold``. Its position is refined per axis by a parabola through the log heatmap (exact
    for a Gaussian peak), clamped to half a heatmap pixel.

    Args:
        heatmaps: (N, J, H_h, W_h).
        stride: input pixels per heatmap pixel.
        threshold: minimum heatmap value of a peak.
        max_peaks: M, peaks kept per heatmap (the strongest).
        window: the non-maximum suppression window, heatmap pixels (odd).
    Returns:
        uv (N, J, M, 2) network-input pixels; score (N, J, M) heatmap values; valid (N, J, M) bool.
    """
    N, J, H, W = heatmaps.shape
    hm = heatmaps.float()
    if window < 1 or window % 2 == 0:
        raise ValueError(f"heatmap_peaks: window must be odd and >= 1, got {window}")
    is_max = hm == F.max_pool2d(hm, window, stride=1, padding=window // 2)
    # a plateau (equal neighbours) gives one peak: drop maxima equal to their left or upper neighbour
    is_max[..., :, 1:] &= hm[..., :, 1:] != hm[..., :, :-1]
    is_max[..., 1:, :] &= hm[..., 1:, :] != hm[..., :-1, :]
    cand = torch.where(is_max & (hm > threshold), hm, torch.zeros_like(hm)).flatten(2)  # (N, J, H*W)
    M = min(max_peaks, H * W)
    score, idx = cand.topk(M, dim=-1)  # (N, J, M)
    valid = score > 0
    y, x = idx // W, idx % W
    logh = hm.clamp(min=1e-6).log()
    pad = F.pad(logh, (1, 1, 1, 1), mode="replicate").flatten(2)  # (N, J, (H+2)*(W+2))

    def at(dy: int, dx: int) -> Tensor:
        return pad.gather(-1, (y + 1 + dy) * (W + 2) + (x + 1 + dx))

    c = at(0, 0)
    subpix = [log_parabola_step(lo, c, hi) for lo, hi in ((at(0, -1), at(0, 1)), (at(-1, 0), at(1, 0)))]
    xy = torch.stack([x.float() + subpix[0], y.float() + subpix[1]], -1)  # heatmap pixels
    uv = (xy + 0.5) * stride - 0.5  # heatmap pixel centres -> input pixels
    return uv, score, valid
