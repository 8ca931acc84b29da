"""XRPrimer / XRMoCap camera JSON: reader and writer.

One JSON per camera (a folder of them, or a JSON list) with ``class_name``, ``name``, ``width``,
``height``, ``intrinsic`` (3x3 or 4x4), ``extrinsic_r``, ``extrinsic_t``, ``world2cam`` (false:
camera to world), ``convention``, ``k1``..``k6``, ``p1``, ``p2``; unit: metres (XRMoCap's
datasets).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..camera import Camera
from .common import (
    CalibrationError,
    Format,
    PathLike,
    Probe,
    field,
    load_json,
    make_camera,
    plain_distortion,
    unique_names,
    unit_scale,
    write_json,
)

XRPRIMER_CLASSES = ("PinholeCameraParameter", "FisheyeCameraParameter")


def _entries(path: Path) -> List[Tuple[Path, Mapping[str, Any]]]:
    if path.is_dir():
        files = sorted(path.glob("*.json"))
        if not files:
            raise CalibrationError(f"{path}: no XRPrimer camera files (*.json) in the folder")
        return [(f, load_json(f)) for f in files]
    data = load_json(path)
    if isinstance(data, list):
        return [(path, d) for d in data]
    return [(path, data)]


def _camera(where: Path, entry: Any, index: int, scale: float) -> Camera:
    if not isinstance(entry, dict):
        raise CalibrationError(f"{where}: camera #{index}: entry is not an object")
    name = str(entry.get("name", f"#{index}"))
    cls = entry.get("class_name", "PinholeCameraParameter")
    if cls not in XRPRIMER_CLASSES:
        raise CalibrationError(
            f"{where}: camera '{name}': field 'class_name' is '{cls}'; supported: {', '.join(XRPRIMER_CLASSES)}"
        )
    convention = entry.get("convention", "opencv")
    if convention != "opencv":
        raise CalibrationError(
            f"{where}: camera '{name}': field 'convention' is '{convention}'; only 'opencv' "
            f"cameras are supported (convert it with XRPrimer first)"
        )
    for key in ("width", "height"):
        if key not in entry:
            raise CalibrationError(f"{where}: camera '{name}': missing field '{key}'")
    raw = np.asarray(entry.get("intrinsic", []), dtype=np.float64)
    if raw.shape == (4, 4):
        K = np.array([raw[0, :3], raw[1, :3], [0.0, 0.0, 1.0]])
    else:
        K = field(entry, "intrinsic", (3, 3), where, name)
    R = field(entry, "extrinsic_r", (3, 3), where, name)
    T = field(entry, "extrinsic_t", (3,), where, name) * scale
    if not bool(entry.get("world2cam", True)):  # camera-to-world: invert
        R, T = R.T, -R.T @ T
    coeffs = [float(entry.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")]
    dist = plain_distortion(np.array(coeffs), where, name, "k1..k6, p1, p2")
    return make_camera(
        where, name=name, K=K, R=R, t=T, dist=dist, width=int(entry["width"]), height=int(entry["height"])
    )


def read_xrprimer_calibration(path: PathLike, units: Optional[str] = None) -> List[Camera]:
    """Read XRPrimer camera JSON: a folder of per-camera files (name order), one file, or a list.

    Translations are in metres unless ``units`` says otherwise.
    """
    path = Path(path)
    if not path.exists():
        raise CalibrationError(f"{path}: calibration file not found")
    scale = unit_scale(units or "m", str(path))
    return [_camera(where, entry, i, scale) for i, (where, entry) in enumerate(_entries(path))]


def xrprimer_entry(cam: Camera, units: str = "m") -> Dict[str, Any]:
    """One camera as an XRPrimer ``FisheyeCameraParameter`` object (it carries distortion)."""
    scale = unit_scale(units, cam.name)
    k1, k2, p1, p2, k3 = (float(v) for v in cam.dist)
    K4 = [
        [cam.K[0, 0], cam.K[0, 1], cam.K[0, 2], 0.0],
        [0.0, cam.K[1, 1], cam.K[1, 2], 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
    ]
    return {
        "class_name": "FisheyeCameraParameter",
        "name": cam.name,
        "height": cam.height,
        "width": cam.width,
        "intrinsic": K4,
        "extrinsic_r": cam.R.tolist(),
        "extrinsic_t": (cam.t / scale).tolist(),
        "convention": "opencv",
        "world2cam": True,
        "k1": k1,
        "k2": k2,
        "k3": k3,
        "k4": 0.0,
        "k5": 0.0,
        "k6": 0.0,
        "p1": p1,
        "p2": p2,
    }


def write_xrprimer_calibration(cameras: Sequence[Camera], path: PathLike, units: str = "m") -> Path:
    """Write a folder with one XRPrimer JSON per camera (``<name>.json``), or one list file when
    ``path`` ends in ``.json``; returns ``path``."""
    path = Path(path)
    unique_names(cameras, path)
    entries = [xrprimer_entry(c, units) for c in cameras]
    if path.suffix == ".json":
        write_json(entries, path)
        return path
    path.mkdir(parents=True, exist_ok=True)
    for i, (cam, entry) in enumerate(zip(cameras, entries)):
        safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in cam.name)
        write_json(entry, path / f"{i:02d}_{safe}.json")
    return path


def _claims(probe: Probe) -> bool:
    if probe.path.is_dir():
        return any(probe.path.glob("*.json"))
    data = probe.json()
    entries = data if isinstance(data, list) else [data]
    return bool(entries) and all(isinstance(e, dict) and ("extrinsic_r" in e or "class_name" in e) for e in entries)


FORMAT = Format(
    name="xrprimer",
    read=lambda path, units, image_size: read_xrprimer_calibration(path, units),
    write=write_xrprimer_calibration,
    default_units="m",
    suffixes=(".json",),
    claims=_claims,
    hint="XRPrimer 'extrinsic_r'",
    folder="per-camera *.json files (XRPrimer)",
)
