"""The public entry point for calibration files: detect, read, write, summarise.

Formats (``FORMATS``): ``panoptic``, ``shelf_campus``, ``anipose``, ``easymocap``, ``xrprimer`` and
``opencv``, one module each in :mod:`.formats`, whose table :func:`detect_format`,
:func:`read_calibration` and :func:`write_calibration` dispatch through (suffix first, then
content; ``format=`` skips the detection). :func:`read_calibration` is what rigs, synthetic
datasets, suites and ``mvgformer-predict`` use for a user's calibration, and ``mvgformer-calib``
converts and shows files; this module adds the summary it shows.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .camera import Camera
from .formats import (
    FORMATS,
    CalibrationError,
    detect_format,
    format_from_name,
    read_calibration,
    write_calibration,
)

__all__ = [
    "FORMATS",
    "CalibrationError",
    "axes_meeting_point",
    "calibration_summary",
    "detect_format",
    "format_from_name",
    "read_calibration",
    "write_calibration",
]


# ----------------------------------------------------------------------------- summary
def axes_meeting_point(cameras: Sequence[Camera]) -> np.ndarray:
    """The point closest (least squares) to every camera's optical axis, world mm (3,)."""
    A, b = np.zeros((3, 3)), np.zeros(3)
    for cam in cameras:
        centre, axis = cam.position, cam.R[2]  # the optical axis is the third row of R
        proj = np.eye(3) - np.outer(axis, axis)  # projects onto the plane normal to the axis
        A += proj
        b += proj @ centre
    return np.linalg.lstsq(A, b, rcond=None)[0]


def calibration_summary(cameras: Sequence[Camera], title: str = "") -> str:
    """A text summary: one line per camera (name, image size, centre in mm, viewing direction,
    focal length) and the point closest to all optical axes."""
    lines = [title] if title else []
    lines.append(f"{len(cameras)} cameras")
    lines.append(f"{'name':>12} {'size':>11} {'centre x, y, z (mm)':>28} {'looks along':>22} {'f (px)':>8}")
    for cam in cameras:
        c = cam.position
        d = cam.R[2]
        lines.append(
            f"{cam.name:>12} {cam.width:>5}x{cam.height:<5} {c[0]:>9.1f} {c[1]:>9.1f} {c[2]:>9.1f} "
            f"{d[0]:>7.3f}{d[1]:>7.3f}{d[2]:>7.3f} {cam.K[0, 0]:>8.1f}"
        )
    if len(cameras) >= 2:
        p = axes_meeting_point(cameras)
        dist = [float(np.linalg.norm(np.cross(p - c.position, c.R[2]))) for c in cameras]
        lines.append(
            f"closest point to all optical axes: ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm; "
            f"its distance to each axis: {', '.join(f'{d:.0f}' for d in dist)} mm"
        )
    return "\n".join(lines)
