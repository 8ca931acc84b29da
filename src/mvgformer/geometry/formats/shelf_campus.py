"""Shelf / Campus ``calibration_*.json``: reader and writer.

``{"0": {R, T, fx, fy, cx, cy, k, p}, ...}`` with R world-to-camera and T the camera centre in mm,
so ``t = -R T`` (``docs/protocol.md`` section 3.3). The files do not hold the image size; the
caller gives it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..camera import Camera
from .common import CalibrationError, Format, PathLike, Probe, field, load_json, make_camera, write_json


def read_shelf_campus_calibration(path: PathLike, image_size: Tuple[int, int]) -> List[Camera]:
    """Read a Shelf or Campus ``calibration_*.json``.

    Args:
        path: the file.
        image_size: (width, height) of the dataset's images (Shelf 1032x776, Campus 360x288).
    Returns:
        Cameras named by their keys ("0", "1", ...) in numeric order.
    """
    path = Path(path)
    data = load_json(path)
    if not isinstance(data, dict) or not data:
        raise CalibrationError(f"{path}: expected an object keyed by camera index '0', '1', ...")
    cameras = []
    for key in sorted(data, key=lambda k: (not str(k).isdigit(), int(k) if str(k).isdigit() else 0, str(k))):
        entry = data[key]
        if not isinstance(entry, dict):
            raise CalibrationError(f"{path}: camera '{key}': entry is not an object")
        R = field(entry, "R", (3, 3), path, key)
        T = field(entry, "T", (3,), path, key)
        fx, fy, cx, cy = (float(field(entry, k, (1,), path, key)[0]) for k in ("fx", "fy", "cx", "cy"))
        k = field(entry, "k", (3,), path, key)
        p = field(entry, "p", (2,), path, key)
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        cameras.append(
            make_camera(
                path,
                name=str(key),
                K=K,
                R=R,
                t=-R @ T,
                dist=np.array([k[0], k[1], p[0], p[1], k[2]]),
                width=int(image_size[0]),
                height=int(image_size[1]),
            )
        )
    return cameras


def write_shelf_campus_calibration(cameras: Sequence[Camera], path: PathLike) -> Path:
    """Write cameras in the Shelf / Campus format (the inverse of the reader); returns ``path``.

    Keys are the camera names when they are "0", "1", ..., else the camera's position.
    """
    out: Dict[str, Any] = {}
    for index, cam in enumerate(cameras):
        key = cam.name if cam.name.isdigit() else str(index)
        if abs(cam.K[0, 1]) > 0:
            raise CalibrationError(f"{path}: camera '{cam.name}': the Shelf/Campus format has no skew")
        center = cam.position
        out[key] = {
            "R": cam.R.tolist(),
            "T": center[:, None].tolist(),
            "fx": float(cam.K[0, 0]),
            "fy": float(cam.K[1, 1]),
            "cx": float(cam.K[0, 2]),
            "cy": float(cam.K[1, 2]),
            "k": [[float(cam.dist[0])], [float(cam.dist[1])], [float(cam.dist[4])]],
            "p": [[float(cam.dist[2])], [float(cam.dist[3])]],
        }
    write_json(out, path)
    return Path(path)


def _read(path: Path, units: Optional[str], image_size: Optional[Tuple[int, int]]) -> List[Camera]:
    if image_size is None:
        raise CalibrationError(
            f"{path}: the Shelf/Campus format stores no image size: it needs image_size=[width,height]"
        )
    return read_shelf_campus_calibration(path, image_size)


def _claims(probe: Probe) -> bool:
    data = probe.json()
    return isinstance(data, dict) and bool(data) and all(isinstance(v, dict) and "fx" in v for v in data.values())


FORMAT = Format(
    name="shelf_campus",
    read=_read,
    write=lambda cameras, path, units: write_shelf_campus_calibration(cameras, path),
    default_units="mm",
    units_fixed=True,
    suffixes=(".json",),
    claims=_claims,
    hint="Shelf/Campus camera keys with 'fx'",
)
