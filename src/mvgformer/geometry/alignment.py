"""World alignment: a calibration rewritten in a z-up world with the floor at z = 0.

Calibration tools leave the world where calibration put it: aniposelib in camera 0's frame,
EasyMocap on the board. The synthetic engine, the capture-space rules and the query grid assume
z up with the floor at z = 0, so such a world is aligned first:

- **up** is estimated from the cameras' orientations. Cameras are mounted upright with little
  roll, so each camera's x axis (the first row of R, in world coordinates) is horizontal,
  whatever its pitch: up is the direction most perpendicular to all x axes (the smallest right
  singular vector of the stacked axes), signed to agree with the cameras' image-up directions
  (minus the second rows of R). With fewer than two distinct x axes the mean image-up is used.
  ``up=+y`` (or ``-x``, ...) names it instead. An estimate within 5 degrees of a world axis is
  taken to be that axis: a calibration's world is usually axis-aligned (z up, or y down), and a
  few degrees of camera roll would otherwise tilt an upright world (the example rig's cameras
  give 2.7 degrees).
- the world is turned by the smallest rotation taking up to +z (so the yaw about the vertical is
  kept), and shifted along z so that the floor is at z = 0: ``floor`` is a height along up in
  the original world (mm), or the median height of given 3D floor points (the origin is kept
  otherwise: x, y of the original origin stay at 0).

:class:`WorldAlignment` maps points both ways, so predictions made in the aligned world go back
to the user's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional, Sequence, Union

import numpy as np

from .camera import Camera

TILT_WARNING_DEG = 30.0  # a calibration whose estimated up is further from +z gets a warning
SNAP_DEG = 5.0  # an estimated up this close to a world axis is taken to be that axis
AXES = {"x": 0, "y": 1, "z": 2}


def parse_up(text: str) -> np.ndarray:
    """``+x``, ``-y``, ``z`` ... as a unit vector (3,)."""
    text = str(text).strip().lower()
    sign = -1.0 if text.startswith("-") else 1.0
    axis = text.lstrip("+-")
    if axis not in AXES:
        raise ValueError(f"up={text}: expected +x, -x, +y, -y, +z or -z")
    out = np.zeros(3)
    out[AXES[axis]] = sign
    return out


def estimate_up(cameras: Sequence[Camera]) -> np.ndarray:
    """The world's up direction (3,) unit, from upright cameras (see the module docstring)."""
    if not cameras:
        raise ValueError("estimate_up: no cameras")
    x_axes = np.stack([c.R[0] for c in cameras])  # (V, 3) camera x axes in the world
    image_up = -np.stack([c.R[1] for c in cameras]).mean(0)  # cameras' y axes point down
    _, sv, vt = np.linalg.svd(x_axes)
    if len(cameras) >= 2 and sv[1] > 0.05:  # two or more distinct x axes
        up = vt[-1]
    else:
        up = image_up
    up = up / np.linalg.norm(up)
    return up if float(up @ image_up) >= 0 else -up


def tilt_degrees(cameras: Sequence[Camera]) -> float:
    """Angle between the estimated up direction and +z, degrees."""
    return math.degrees(math.acos(float(np.clip(estimate_up(cameras)[2], -1.0, 1.0))))


def tilt_warning(cameras: Sequence[Camera], where: str) -> Optional[str]:
    """A warning naming ``where`` when the world looks tilted by more than 30 deg, else None."""
    tilt = tilt_degrees(cameras)
    if tilt <= TILT_WARNING_DEG:
        return None
    up = np.round(estimate_up(cameras), 3).tolist()
    return (
        f"{where}: the cameras' up direction is {tilt:.0f} deg from +z (estimated up {up}): the world is "
        "not z-up with the floor at z = 0, which the capture space and the synthetic engine assume; "
        f"align it with `mvgformer-calib align in={where} out=...` (or align=true in mvgformer-predict)"
    )


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking unit vector ``a`` to unit vector ``b``."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    if c < -1.0 + 1e-12:  # opposite: half a turn about any axis perpendicular to a
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


@dataclass(frozen=True)
class WorldAlignment:
    """``X_aligned = Q X + d``: rotation Q (3, 3), shift d (3,) mm."""

    Q: np.ndarray
    d: np.ndarray

    def to_aligned(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points of the original world in the aligned one."""
        return np.asarray(points, float) @ self.Q.T + self.d

    def to_original(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points of the aligned world back in the original one."""
        return (np.asarray(points, float) - self.d) @ self.Q

    def camera(self, cam: Camera) -> Camera:
        """The camera in the aligned world (same image, same pixels for the same physical point)."""
        R = cam.R @ self.Q.T
        return replace(cam, R=R, t=cam.t - R @ self.d)


def floor_height(up: np.ndarray, floor: Union[None, float, np.ndarray]) -> float:
    """The floor's height along ``up`` (mm): a number as given, the median of (N, 3) points, 0."""
    if floor is None:
        return 0.0
    if np.ndim(floor) == 0:
        return float(floor)
    points = np.asarray(floor, float).reshape(-1, 3)
    if len(points) == 0:
        raise ValueError("floor: no floor points")
    return float(np.median(points @ up))


def snap_to_axis(up: np.ndarray, degrees: float = SNAP_DEG) -> np.ndarray:
    """``up`` replaced by the nearest signed world axis when within ``degrees`` of it."""
    k = int(np.argmax(np.abs(up)))
    if math.degrees(math.acos(min(1.0, abs(float(up[k]))))) <= degrees:
        axis = np.zeros(3)
        axis[k] = math.copysign(1.0, float(up[k]))
        return axis
    return up


def world_alignment(
    cameras: Sequence[Camera], up: Optional[np.ndarray] = None, floor: Union[None, float, np.ndarray] = None
) -> WorldAlignment:
    """The alignment of ``cameras``' world: ``up`` (estimated when None, snapped to a world axis
    within 5 degrees) to +z, floor to z = 0."""
    up = snap_to_axis(estimate_up(cameras)) if up is None else np.asarray(up, float) / np.linalg.norm(up)
    Q = rotation_between(up, np.array([0.0, 0.0, 1.0]))
    return WorldAlignment(Q, np.array([0.0, 0.0, -floor_height(up, floor)]))


def align_cameras(
    cameras: Sequence[Camera], up: Optional[np.ndarray] = None, floor: Union[None, float, np.ndarray] = None
) -> tuple:
    """(aligned cameras, :class:`WorldAlignment`)."""
    alignment = world_alignment(cameras, up, floor)
    return [alignment.camera(c) for c in cameras], alignment
