"""The learning-free geometry module: projection of 3D joints into the views and triangulation
of the refined 2D joints back to 3D (``docs/protocol.md`` section 1.4, steps A and F).

Camera tensors follow the data contract: ``K``, ``R`` (B, V, 3, 3), ``t`` (B, V, 3), ``dist``
(B, V, 5), ``image_size`` (B, V, 2) original pixels, ``affine`` (B, V, 3, 3) original to
network-input pixels. It runs in the inputs' precision, and in float32 under autocast / for half inputs.
"""

from __future__ import annotations

from typing import Dict, Tuple

import torch
from torch import Tensor

from .camera_batch import CameraBatch
from .projection import apply_intrinsics, distort_normalized, world_to_camera
from .triangulation import triangulate, triangulate_unnormalized_svd
from .undistort import undistort_points

Cameras = Dict[str, Tensor]


def _precision(x: Tensor) -> torch.dtype:
    """float32 for half / bfloat16 inputs (geometry never runs in low precision), else x's."""
    return torch.float32 if x.dtype in (torch.float16, torch.bfloat16) else x.dtype


def _cameras(cams: Cameras, dtype: torch.dtype = torch.float32) -> CameraBatch:
    return CameraBatch.from_batch(cams).to(dtype)


PROJECTIONS = ("masked", "official")
OFFICIAL_DEPTH_EPS = 1e-5  # the published projection divides by z + 1e-5, whatever the sign of z


def _official_projection(camera: CameraBatch, points: Tensor) -> Tuple[Tensor, Tensor]:
    """The published projection: ``x / (z + 1e-5)`` without a depth test, the distortion, K;
    "inside" is the image test alone (a joint behind a camera can be inside)."""
    V = camera.num_views
    pts = points.unsqueeze(-3).expand(*points.shape[:-2], V, *points.shape[-2:])  # (*, V, N, 3)
    x_cam = world_to_camera(pts, camera.R, camera.t)
    xy = x_cam[..., :2] / (x_cam[..., 2:] + OFFICIAL_DEPTH_EPS)
    uv = apply_intrinsics(distort_normalized(xy, camera.dist), camera.K)
    size = camera.image_size.unsqueeze(-2)  # (*, V, 1, 2)
    inside = ((uv >= 0) & (uv < size)).all(-1)
    return uv, inside


def project_to_views(
    points: Tensor, cams: Cameras, net_size: Tuple[int, int], method: str = "masked"
) -> Tuple[Tensor, Tensor]:
    """Project world points into every view's network input.

    Args:
        points: (B, L, 3) world mm.
        cams: camera tensors (see module docstring).
        net_size: (W_n, H_n) network input size.
    Returns:
        r: (B, V, L, 2) network-input coordinates normalised by ``net_size`` (unclamped [0, 1]
            inside the input). Before the affine, pixels are clamped to
            ``[-1, max(W_img, H_img)]`` as the published model does.
        inside: (B, V, L) bool, in front of the camera and inside the original image
            (``method="official"``: the published projection, see :func:`_official_projection`).
    """
    with torch.autocast(device_type=points.device.type, enabled=False):
        dtype = _precision(points)
        camera = _cameras(cams, dtype)
        if method == "official":
            uv, inside = _official_projection(camera, points.to(dtype))
        else:
            uv, depth = camera.project(points.to(dtype))  # (B, V, L, 2), (B, V, L)
            inside = camera.in_image(uv, depth)
        size = camera.image_size.unsqueeze(2)  # (B, V, 1, 2)
        uv = torch.minimum(uv.clamp(min=-1.0), size.max(-1, keepdim=True).values)
        r = camera.to_network(uv) / torch.tensor(net_size, dtype=uv.dtype, device=uv.device)
    return r, inside


TRIANGULATIONS = ("normalized", "official")


def triangulate_from_views(
    uv_net: Tensor, weights: Tensor, cams: Cameras, undistort_iterations: int = 5, method: str = "normalized"
) -> Tuple[Tensor, Tensor]:
    """Triangulate network-input 2D joints with per-view weights.

    Args:
        uv_net: (B, V, L, 2) refined 2D points in network-input pixels.
        weights: (B, V, L) non-negative per-view confidences.
        cams: camera tensors.
        undistort_iterations: fixed-point steps of the undistortion.
        method: ``normalized`` (this code's conditioned solve) or ``official`` (the published
            unnormalised SVD DLT, :func:`~mvgformer.geometry.triangulation.triangulate_unnormalized_svd`,
            after an undistortion without OpenCV's guard).
    Returns:
        X: (B, L, 3) world mm, valid: (B, L) bool.
    """
    with torch.autocast(device_type=uv_net.device.type, enabled=False):
        dtype = _precision(uv_net)
        camera = _cameras(cams, dtype)
        uv = camera.to_original(uv_net.to(dtype))  # original pixels, distorted
        uv = undistort_points(uv, camera.K, camera.dist, undistort_iterations, guard=method != "official")
        if method == "official":
            return triangulate_unnormalized_svd(uv, camera.projection_matrices(), weights.to(dtype))
        return triangulate(uv, camera.projection_matrices(), weights.to(dtype))


VIEW_WEIGHTS = ("learned", "heatmap", "product", "gated")
HEAT_FLOOR = 1e-3  # heatmap evidence below this counts as this (no view's weight is exactly 0)


def view_weights(
    mode: str,
    logits: Tensor | None = None,
    heat: Tensor | None = None,
    heat_gain: Tensor | float = 1.0,
    present: Tensor | None = None,
) -> Tensor:
    """Per-view triangulation weights of each point: a distribution over the views (dim 1).

    Args:
        mode: ``learned`` (the published softmax over views of a learned confidence logit),
            ``heatmap`` (the joint's heatmap evidence at its 2D point, normalised over views),
            ``product`` (their product, renormalised: ``softmax(logit + log h)``) or ``gated``
            (``softmax(logit + a * log h)``, ``a`` = ``heat_gain``, learned by the decoder).
        logits: (B, V, L) confidence logits (all modes but ``heatmap``).
        heat: (B, V, L) non-negative heatmap values (all modes but ``learned``), floored at
            :data:`HEAT_FLOOR`.
        heat_gain: a scalar (tensor) for ``gated``.
        present: (B, V, L) bool, the views that have a 2D point at all (the baseline's
            candidates); the others get weight 0. None: every view has one (the decoder).
    Returns:
        (B, V, L) weights >= 0 summing to 1 over the views (0 everywhere where no view is present).
    """
    if mode not in VIEW_WEIGHTS:
        raise ValueError(f"view_weights must be one of {VIEW_WEIGHTS}, got '{mode}'")
    if mode != "learned" and heat is None:
        raise ValueError(f"view_weights='{mode}' needs the heatmap evidence (heat)")
    if mode != "heatmap" and logits is None:
        raise ValueError(f"view_weights='{mode}' needs the learned confidence logits")
    if mode == "learned":
        z = logits
    else:
        log_heat = heat.clamp(min=HEAT_FLOOR).log()  # (B, V, L)
        if mode == "heatmap":
            z = log_heat  # softmax: h / sum_v h
        else:
            z = logits + (log_heat if mode == "product" else heat_gain * log_heat)
    if present is None:
        return z.softmax(dim=1)
    w = z.masked_fill(~present, -float("inf")).softmax(dim=1)
    return torch.nan_to_num(w, nan=0.0)  # no view present: all 0
