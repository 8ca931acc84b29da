"""Pictures of predictions on a rig's own footage: skeletons reprojected into every view, the
views tiled into one image, and a 3D view with the cameras (``mvgformer-predict viz=true``)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import List, Mapping, Sequence

import cv2
import numpy as np
import torch

from ..geometry import Camera
from .views import PRED_COLORS, draw_poses_2d, project_to_view


def draw_overlays(
    images: Sequence[np.ndarray], poses: np.ndarray, cams: Mapping[str, torch.Tensor], limbs
) -> List[np.ndarray]:
    """Each original view (H, W, 3) RGB with the (P, J, 3) poses reprojected, as new images."""
    out = [im.copy() for im in images]
    if len(poses) == 0:
        return out
    eye = torch.eye(3, dtype=torch.float64).expand(len(images), 3, 3)
    uv, front = project_to_view(
        torch.as_tensor(poses, dtype=torch.float64), cams["K"], cams["R"], cams["t"], cams["dist"], eye
    )  # (V, P, J, 2), (V, P, J)
    for v, image in enumerate(out):
        scale = max(1, round(max(image.shape[:2]) / 500))
        for p in range(len(poses)):
            draw_poses_2d(
                image,
                uv[v, p : p + 1].numpy(),
                front[v, p : p + 1].numpy(),
                PRED_COLORS[p % len(PRED_COLORS)],
                limbs,
                thickness=scale,
                radius=scale + 1,
            )
    return out


def tile(images: Sequence[np.ndarray], names: Sequence[str], width: int = 480) -> np.ndarray:
    """The views in a grid of up to 3 columns, each resized to ``width`` pixels, named."""
    cols = min(3, len(images))
    rows = math.ceil(len(images) / cols)
    resized = [cv2.resize(im, (width, max(1, round(im.shape[0] * width / im.shape[1])))) for im in images]
    h = max(r.shape[0] for r in resized)
    canvas = np.zeros((rows * h, cols * width, 3), np.uint8)
    for i, (im, name) in enumerate(zip(resized, names)):
        y, x = (i // cols) * h, (i % cols) * width
        canvas[y : y + im.shape[0], x : x + width] = im
        cv2.putText(canvas, name, (x + 6, y + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
    return canvas


def write_frame_viz(
    folder: Path, frame: int, drawn: Sequence[np.ndarray], cameras: Sequence[Camera], poses: np.ndarray, with_3d: bool
) -> None:
    """``<frame>_views.jpg`` (the drawn views tiled) and with ``with_3d`` ``<frame>_3d.png``."""
    folder.mkdir(parents=True, exist_ok=True)
    grid = tile(drawn, [c.name for c in cameras])
    cv2.imwrite(str(folder / f"{frame:06d}_views.jpg"), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
    if with_3d:
        from .skeleton3d import plot_skeletons_3d

        centres = np.stack([c.position for c in cameras])
        plot_skeletons_3d(
            pred=poses,
            cameras=centres,
            title=f"frame {frame}: {len(poses)} persons",
            path=folder / f"{frame:06d}_3d.png",
        )
