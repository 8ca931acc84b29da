"""A learning-free last step of the decoder: move each refined 2D joint to where the backbone's
own heatmap of that joint and the decoder's estimate agree, and triangulate again with the
heatmap's height there as evidence.

The decoder's 2D joints and the heatmap peaks are two measurements of one joint with independent
errors (docs/results.md, "A decoder as accurate as its evidence"). In a window of ``radius``
heatmap pixels around each projected joint the step maximises the log posterior: the log heatmap
(a Gaussian around its peak) plus a Gaussian prior of std ``sigma`` around the projection. Its
maximum lies between the two, nearer the sharper one; a nearby person's same joint, or a far
stronger peak, is discounted by the prior. The maximum pixel is refined by a parabola through the
log posterior (exact for a Gaussian heatmap), as the proposals' peaks are.
"""

from __future__ import annotations

from typing import Dict, Tuple

import torch
from torch import Tensor

from ..geometry.network_views import project_to_views, triangulate_from_views, view_weights
from ..proposals.peaks import log_parabola_step

STEP_WEIGHTS = ("heatmap", "product")
MIN_LOG = -1e4  # the log posterior of a window pixel outside the heatmap
MIN_PEAK = 0.05  # a view whose heatmap peak near a joint is lower than this is no evidence of it


def check_step_settings(weights: str, radius: int, sigma: float, iterations: int) -> None:
    """Refuse settings of the step that cannot run, naming the ``model.net.final_step_*`` entry."""
    if weights not in STEP_WEIGHTS:
        raise ValueError(f"final_step_weights must be one of {STEP_WEIGHTS}, got '{weights}'")
    if int(radius) < 0 or float(sigma) <= 0 or int(iterations) < 1:
        raise ValueError(
            "final_step_radius must be >= 0, final_step_sigma > 0 and final_step_iterations >= 1, got "
            f"{radius}, {sigma}, {iterations}"
        )


@torch.no_grad()
def snap_to_peaks(
    heatmaps: Tensor, uv: Tensor, stride: float, radius: int = 4, sigma: float = 2.0
) -> Tuple[Tensor, Tensor]:
    """Each 2D point's maximum of its own joint heatmap times a Gaussian prior around the point.

    Args:
        heatmaps: (B, V, J, H_h, W_h) the backbone's joint heatmaps.
        uv: (B, V, L, 2) network-input pixels, point index ``r * J + j`` (its joint is ``j``).
        stride: network-input pixels per heatmap pixel.
        radius: half-size of the search window, heatmap pixels (the window is 2 radius + 1 wide).
        sigma: the prior's standard deviation, heatmap pixels.
    Returns:
        uv_peak (B, V, L, 2) network-input pixels; value (B, V, L) the heatmap at the chosen
        pixel (>= 0; 0 where the window lies outside the heatmap).
    """
    if radius < 0:
        raise ValueError(f"peak snap radius must be >= 0, got {radius}")
    if sigma <= 0:
        raise ValueError(f"peak snap sigma must be > 0, got {sigma}")
    B, V, J, Hh, Wh = heatmaps.shape
    L = uv.shape[2]
    R = L // J
    hm = heatmaps.float().clamp(min=0)
    xy = (uv.float() + 0.5) / stride - 0.5  # heatmap pixels (pixel centres at integers)
    xy = xy.view(B, V, R, J, 2).permute(0, 1, 3, 2, 4)  # (B, V, J, R, 2): grouped by joint heatmap
    centre = xy.round()
    d = torch.arange(-radius, radius + 1, device=uv.device, dtype=xy.dtype)
    wx = centre[..., 0:1] + d  # (B, V, J, R, S) candidate columns
    wy = centre[..., 1:2] + d  # (B, V, J, R, S) candidate rows
    S = d.numel()
    cx = wx[..., None, :].expand(*wx.shape[:-1], S, S)  # (B, V, J, R, S, S) [row, col]
    cy = wy[..., :, None].expand(*wy.shape[:-1], S, S)
    inside = (cx >= 0) & (cx <= Wh - 1) & (cy >= 0) & (cy <= Hh - 1)
    ix = cx.clamp(0, Wh - 1).long()
    iy = cy.clamp(0, Hh - 1).long()
    flat = hm.flatten(3)  # (B, V, J, H_h * W_h)
    idx = (iy * Wh + ix).flatten(3)  # (B, V, J, R * S * S)
    val = flat.gather(3, idx).view_as(cx) * inside  # (B, V, J, R, S, S)
    # log posterior: log heatmap + log Gaussian prior around the projection (MIN_LOG outside)
    log_val = val.clamp(min=1e-6).log()
    dist2 = (cx - xy[..., 0, None, None]) ** 2 + (cy - xy[..., 1, None, None]) ** 2
    log_post = torch.where(inside, log_val - dist2 / (2 * sigma**2), torch.full_like(val, MIN_LOG))
    best = log_post.flatten(-2).argmax(-1)  # (B, V, J, R)
    px = cx.flatten(-2).gather(-1, best[..., None]).squeeze(-1)  # (B, V, J, R)
    py = cy.flatten(-2).gather(-1, best[..., None]).squeeze(-1)
    value = val.flatten(-2).gather(-1, best[..., None]).squeeze(-1)
    # sub-pixel: a parabola through the log posterior at the chosen pixel's neighbours (exact for a
    # Gaussian heatmap times the Gaussian prior)
    logh = hm.clamp(min=1e-6).log().flatten(3)  # (B, V, J, H_h * W_h)

    def at(dy: int, dx: int) -> Tensor:
        yy = (py + dy).clamp(0, Hh - 1)
        xx = (px + dx).clamp(0, Wh - 1)
        lh = logh.gather(3, (yy.long() * Wh + xx.long()).flatten(3)).view_as(px)
        return lh - ((px + dx - xy[..., 0]) ** 2 + (py + dy - xy[..., 1]) ** 2) / (2 * sigma**2)

    c = at(0, 0)
    sx = log_parabola_step(at(0, -1), c, at(0, 1))
    sy = log_parabola_step(at(-1, 0), c, at(1, 0))
    peak = torch.stack([px + sx, py + sy], -1)  # (B, V, J, R, 2) heatmap pixels
    uv_peak = (peak + 0.5) * stride - 0.5
    uv_peak = uv_peak.permute(0, 1, 3, 2, 4).reshape(B, V, L, 2).to(uv.dtype)  # (B, V, L, 2)
    value = value.permute(0, 1, 3, 2).reshape(B, V, L).to(uv.dtype)  # (B, V, L)
    return uv_peak, value


@torch.no_grad()
def peak_step(
    points: Tensor,
    view_conf: Tensor,
    heatmaps: Tensor,
    cams: Dict[str, Tensor],
    net_size: Tuple[int, int],
    weights: str = "product",
    radius: int = 4,
    sigma: float = 2.0,
    iterations: int = 2,
) -> Tuple[Tensor, Tensor, Tensor]:
    """Re-triangulate 3D joints from their own heatmap peaks, ``iterations`` times.

    Each round projects every joint into each view, snaps it to its heatmap's peak nearby
    (:func:`snap_to_peaks`) and triangulates the peaks, weighted by the peak's height
    (``weights="heatmap"``) or by its product with ``view_conf`` (``"product"``). A view counts
    only where the joint projects inside it with a peak of at least :data:`MIN_PEAK`; a joint
    with fewer than two such views keeps its position.

    Args:
        points: (B, L, 3) world mm, point index ``r * J + j``.
        view_conf: (B, V, L) the decoder's view weights of those points (used by ``product``).
        heatmaps: (B, V, J, H_h, W_h). cams: camera tensors. net_size: (W_n, H_n).
    Returns:
        points (B, L, 3), uv (B, V, L, 2) network pixels of the last round's peaks, and its
        weights (B, V, L) (a distribution over the views where the joint has evidence).
    """
    check_step_settings(weights, radius, sigma, iterations)
    stride = net_size[0] / heatmaps.shape[-1]
    net = torch.tensor(net_size, dtype=torch.float32, device=heatmaps.device)
    points = points.float()
    logits = view_conf.float().clamp(min=1e-12).log() if weights == "product" else None
    uv = w = None
    for _ in range(iterations):
        r, inside = project_to_views(points, cams, net_size)  # (B, V, L, 2) in [0, 1], (B, V, L)
        uv, height = snap_to_peaks(heatmaps, r * net, stride, radius, sigma)
        evident = inside & (height >= MIN_PEAK)  # (B, V, L)
        w = view_weights(weights, logits, height, present=evident)  # (B, V, L), 0 where not evident
        X, valid = triangulate_from_views(uv, w, cams)
        keep = valid & (evident.sum(1) >= 2)  # (B, L)
        points = torch.where(keep.unsqueeze(-1), X.float(), points)
    return points, uv, w
