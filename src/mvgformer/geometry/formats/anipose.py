"""aniposelib's ``calibration.toml``: reader and writer.

One ``[cam_N]`` table per camera with ``name``, ``size`` [w, h], ``matrix``, ``distortions``,
``rotation`` (Rodrigues vector, world to camera), ``translation``; unit: the board's, mm by
default (``[metadata] units`` when present, which the writer records). aniposelib's
``CameraGroup.load`` orders the cameras by their table names sorted as text (``cam_10`` before
``cam_2``); the reader does the same, and the writer pads the numbers so that the order is kept.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, List, Optional, Sequence

import cv2
import numpy as np

from ..camera import Camera
from .common import CalibrationError, Format, PathLike, field, make_camera, plain_distortion, rodrigues, unit_scale

try:  # Python 3.11+; older interpreters read TOML with the tomli package, if installed
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - depends on the interpreter
    try:
        import tomli as tomllib  # type: ignore[no-redef]
    except ModuleNotFoundError:
        tomllib = None  # type: ignore[assignment]


def read_anipose_calibration(path: PathLike, units: Optional[str] = None) -> List[Camera]:
    """Read aniposelib's ``calibration.toml`` (one ``[cam_N]`` table per camera, in the order
    aniposelib's ``CameraGroup.load`` gives: the table names sorted as text, so ``cam_10``
    comes before ``cam_2``).

    Args:
        units: the translation's unit; default ``[metadata] units`` if the file has it, else mm.
    """
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    if tomllib is None:  # pragma: no cover - depends on the interpreter
        raise CalibrationError(f"{path}: reading TOML needs Python 3.11+ or the tomli package (pip install tomli)")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"{path}: not valid TOML ({exc})") from None
    meta = data.get("metadata") if isinstance(data.get("metadata"), dict) else {}
    scale = unit_scale(units or meta.get("units", "mm"), str(path))
    keys = [k for k in data if k != "metadata"]
    if not keys:
        raise CalibrationError(f"{path}: no camera tables ([cam_0], [cam_1], ...)")
    cameras = []
    for key in sorted(keys):
        entry = data[key]
        if not isinstance(entry, dict):
            raise CalibrationError(f"{path}: '{key}' is not a camera table")
        name = str(entry.get("name", key))
        if entry.get("fisheye", False):
            raise CalibrationError(f"{path}: camera '{name}': fisheye cameras are not supported")
        size = field(entry, "size", (2,), path, name)
        if "distortions" not in entry:
            raise CalibrationError(f"{path}: camera '{name}': missing field 'distortions'")
        dist = plain_distortion(
            field(entry, "distortions", (np.size(entry["distortions"]),), path, name), path, name, "distortions"
        )
        cameras.append(
            make_camera(
                path,
                name=name,
                K=field(entry, "matrix", (3, 3), path, name),
                R=rodrigues(field(entry, "rotation", (3,), path, name)),
                t=field(entry, "translation", (3,), path, name) * scale,
                dist=dist,
                width=int(size[0]),
                height=int(size[1]),
            )
        )
    return cameras


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[ " + ", ".join(_toml_value(v) for v in list(value)) + ",]"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def write_anipose_calibration(cameras: Sequence[Camera], path: PathLike, units: str = "mm") -> Path:
    """Write ``calibration.toml`` in aniposelib's layout; ``[metadata] units`` records the unit.

    The tables are ``cam_0`` ... ``cam_9``, zero-padded from 11 cameras on (``cam_00`` ...
    ``cam_10``) so that aniposelib, which sorts their names as text, keeps the cameras' order.
    Returns ``path``."""
    scale = unit_scale(units, str(path))
    digits = len(str(len(cameras) - 1))  # cam_00 ... cam_10: sorted as text, as aniposelib sorts, in order
    lines: List[str] = []
    for index, cam in enumerate(cameras):
        rvec = cv2.Rodrigues(np.asarray(cam.R, dtype=np.float64))[0].reshape(3)
        lines += [
            f"[cam_{index:0{digits}d}]",
            f"name = {_toml_value(cam.name)}",
            f"size = {_toml_value([cam.width, cam.height])}",
            f"matrix = {_toml_value(cam.K.tolist())}",
            f"distortions = {_toml_value(cam.dist.tolist())}",
            f"rotation = {_toml_value(rvec.tolist())}",
            f"translation = {_toml_value((cam.t / scale).tolist())}",
            "",
        ]
    lines += ["[metadata]", "adjusted = false", "error = 0.0", f"units = {_toml_value(units)}", ""]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path


FORMAT = Format(
    name="anipose",
    read=lambda path, units, image_size: read_anipose_calibration(path, units),
    write=write_anipose_calibration,
    default_units="mm",
    suffixes=(".toml",),
    named=lambda path: path.suffix.lower() == ".toml",
)
