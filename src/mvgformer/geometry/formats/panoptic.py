"""CMU Panoptic ``calibration_<seq>.json``: reader and writer.

``{"cameras": [{name, type, resolution, panel, node, K, distCoef, R, t}]}``, world-to-camera with
t in cm, Panoptic axes (y down). Internally ``X_world = (x, z, -y) * 10``, so
``R = R_pan @ M``, ``t = 10 t_pan`` with ``M = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]``
(``docs/protocol.md`` section 3.1).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..camera import Camera
from .common import CalibrationError, Format, PathLike, Probe, field, load_json, make_camera, write_json

# Panoptic axes -> internal world axes (x, y, z) -> (x, z, -y), as a right-multiplied matrix.
PANOPTIC_AXES = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
PANOPTIC_CM_TO_MM = 10.0


def read_panoptic_calibration(path: PathLike, camera_type: Optional[str] = "hd") -> List[Camera]:
    """Read a CMU Panoptic calibration file.

    Args:
        path: ``calibration_<seq>.json``.
        camera_type: keep only cameras of this ``type`` ("hd", "vga", "kinect-color"), or None
            for all.
    Returns:
        Cameras in file order, named ``"PP_NN"`` (panel, node), in the internal convention.
    """
    path = Path(path)
    data = load_json(path)
    if not isinstance(data, dict) or not isinstance(data.get("cameras"), list):
        raise CalibrationError(f"{path}: expected an object with a list field 'cameras'")
    cameras = []
    for index, entry in enumerate(data["cameras"]):
        if not isinstance(entry, dict):
            raise CalibrationError(f"{path}: camera #{index}: entry is not an object")
        name = str(entry.get("name", f"#{index}"))
        if camera_type is not None and entry.get("type", camera_type) != camera_type:
            continue
        for key in ("panel", "node"):
            if key not in entry:
                raise CalibrationError(f"{path}: camera '{name}': missing field '{key}'")
        if "name" not in entry:
            name = f"{int(entry['panel']):02d}_{int(entry['node']):02d}"
        res = field(entry, "resolution", (2,), path, name)
        K = field(entry, "K", (3, 3), path, name)
        dist = field(entry, "distCoef", (5,), path, name)
        R_pan = field(entry, "R", (3, 3), path, name)
        t_pan = field(entry, "t", (3,), path, name)
        cameras.append(
            make_camera(
                path,
                name=name,
                K=K,
                R=R_pan @ PANOPTIC_AXES,
                t=t_pan * PANOPTIC_CM_TO_MM,
                dist=dist,
                width=int(res[0]),
                height=int(res[1]),
            )
        )
    if not cameras:
        raise CalibrationError(f"{path}: no cameras of type {camera_type!r}")
    return cameras


def _panel_node(name: str, index: int) -> Tuple[int, int]:
    parts = name.split("_")
    if len(parts) == 2 and all(p.isdigit() for p in parts):
        return int(parts[0]), int(parts[1])
    return 0, index


def write_panoptic_calibration(cameras: Sequence[Camera], path: PathLike, camera_type: str = "hd") -> Path:
    """Write cameras as a Panoptic calibration file (the inverse of the reader); returns ``path``."""
    entries = []
    for index, cam in enumerate(cameras):
        panel, node = _panel_node(cam.name, index)
        entries.append(
            {
                "name": cam.name,
                "type": camera_type,
                "resolution": [cam.width, cam.height],
                "panel": panel,
                "node": node,
                "K": cam.K.tolist(),
                "distCoef": cam.dist.tolist(),
                "R": (cam.R @ PANOPTIC_AXES.T).tolist(),
                "t": (cam.t[:, None] / PANOPTIC_CM_TO_MM).tolist(),
            }
        )
    write_json({"calibDataSource": "mvgformer", "cameras": entries}, path)
    return Path(path)


def _claims(probe: Probe) -> bool:
    data = probe.json()
    return isinstance(data, dict) and isinstance(data.get("cameras"), list)


FORMAT = Format(
    name="panoptic",
    read=lambda path, units, image_size: read_panoptic_calibration(path),
    write=lambda cameras, path, units: write_panoptic_calibration(cameras, path),
    default_units="cm",
    units_fixed=True,
    suffixes=(".json",),
    claims=_claims,
    hint="Panoptic has a 'cameras' list",
)
