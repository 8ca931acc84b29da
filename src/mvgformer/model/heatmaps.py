"""Joint heatmaps: Gaussian targets for the backbone's 2D pre-training task, and the evidence the
decoder reads from the backbone's heatmaps at its refined 2D joints (``view_weights``)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def gaussian_heatmaps(joints: Tensor, visible: Tensor, size: tuple, stride: float, sigma: float = 2.0) -> Tensor:
    """Per-joint heatmaps: the max over persons of a Gaussian at each visible joint.

    Args:
        joints: (N, P, J, 2) network-input pixels.
        visible: (N, P, J) bool.
        size: (H_h, W_h) heatmap size. stride: input pixels per heatmap pixel.
        sigma: Gaussian std in heatmap pixels.
    Returns:
        (N, J, H_h, W_h) in [0, 1].
    """
    Hh, Wh = size
    ys = torch.arange(Hh, dtype=joints.dtype, device=joints.device)
    xs = torch.arange(Wh, dtype=joints.dtype, device=joints.device)
    # heatmap pixel centres in input pixels: (i + 0.5) * stride - 0.5
    centre = (joints + 0.5) / stride - 0.5  # (N, P, J, 2) in heatmap pixels
    dx = (xs.view(1, 1, 1, 1, Wh) - centre[..., 0:1, None]) ** 2  # (N, P, J, 1, Wh)
    dy = (ys.view(1, 1, 1, Hh, 1) - centre[..., 1:2, None]) ** 2  # (N, P, J, Hh, 1)
    g = torch.exp(-(dx + dy) / (2 * sigma**2)) * visible[..., None, None].to(joints.dtype)  # (N, P, J, Hh, Wh)
    return g.amax(1) if g.shape[1] > 0 else g.new_zeros(g.shape[0], g.shape[2], Hh, Wh)


def heatmap_evidence(heatmaps: Tensor, window: int = 3) -> Tensor:
    """The evidence map of :func:`heatmap_at`: each pixel the maximum of its ``window`` x
    ``window`` neighbourhood (so a 2D point a pixel or two off its peak still reads the peak),
    clamped at 0.

    Args:
        heatmaps: (B, V, J, H_h, W_h).
        window: odd neighbourhood size in heatmap pixels (1: the heatmap itself).
    Returns:
        (B, V, J, H_h, W_h).
    """
    if window < 1 or window % 2 == 0:
        raise ValueError(f"heatmap_window must be odd and >= 1, got {window}")
    hm = heatmaps.detach().float().clamp(min=0)
    if window == 1:
        return hm
    flat = hm.flatten(0, 1)  # (B*V, J, H_h, W_h)
    return F.max_pool2d(flat, window, stride=1, padding=window // 2).view_as(hm)


def heatmap_at(evidence: Tensor, uv: Tensor, stride: float) -> Tensor:
    """Each point's own joint heatmap, read (bilinearly) at its 2D position in every view.

    Args:
        evidence: (B, V, J, H_h, W_h) from :func:`heatmap_evidence`.
        uv: (B, V, L, 2) network-input pixels, point index ``r * J + j`` (its joint is ``j``).
        stride: network-input pixels per heatmap pixel.
    Returns:
        (B, V, L) the values, 0 outside the heatmap. No gradient flows to ``uv``.
    """
    B, V, J, Hh, Wh = evidence.shape
    L = uv.shape[2]
    R = L // J
    xy = (uv.detach().float() + 0.5) / stride - 0.5  # heatmap pixels (pixel centres at integers)
    size = torch.tensor([Wh, Hh], dtype=xy.dtype, device=xy.device)
    grid = (2 * xy + 1) / size - 1  # grid_sample's align_corners=False coordinates
    grid = grid.view(B, V, R, J, 2).permute(0, 1, 3, 2, 4).reshape(B * V * J, 1, R, 2)  # (B*V*J, 1, R, 2)
    val = F.grid_sample(evidence.reshape(B * V * J, 1, Hh, Wh), grid, align_corners=False)  # (B*V*J, 1, 1, R)
    return val.view(B, V, J, R).permute(0, 1, 3, 2).reshape(B, V, L).to(uv.dtype)  # (B, V, L)
