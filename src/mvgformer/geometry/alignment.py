"""World alignment: a calibration rewritten in a z-up world with the floor at z = 0.

Calibration tools leave the world where calibration put it: aniposelib in camera 0's frame,
EasyMocap on the board. The synthetic engine, the capture-space rules and the query grid assume
z up with the floor at z = 0, so such a world is aligned first:

- **up** is estimated from the cameras' orientations (:mod:`.up_direction`: every camera's x
  axis, image-up and viewing direction, combined robustly, with an uncertainty in degrees). When
  the cameras do not determine it (one camera, cameras of one orientation, cameras that
  disagree) the estimate is *ambiguous*: aligning then refuses with :class:`AmbiguousUpError`,
  naming the file and asking for ``up=`` rather than guessing. ``up=+y`` (or ``-x``, ...) names
  it instead. An estimate within 5 degrees of a world axis is taken to be that axis: a
  calibration's world is usually axis-aligned (z up, or y down), and a few degrees of camera roll
  would otherwise tilt an upright world (the example rig's cameras give 2.7 degrees).
- the world is turned by the smallest rotation taking up to +z (so the yaw about the vertical is
  kept), and shifted along z so that the floor is at z = 0: ``floor`` is a height along up in
  the original world (mm), or the median height of given 3D floor points (the origin is kept
  otherwise: x, y of the original origin stay at 0).

:class:`WorldAlignment` maps points both ways, so predictions made in the aligned world go back
to the user's frame, and records itself (:meth:`WorldAlignment.record`) for the outputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from .camera import Camera
from .up_direction import UpEstimate, up_estimate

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
    """The world's up direction (3,) unit: the best guess of :func:`up_estimate`, also when it is
    ambiguous (use :func:`resolve_up` to refuse then)."""
    return up_estimate(cameras).up


class AmbiguousUpError(ValueError):
    """The cameras do not determine the world's up direction; the message asks for it."""

    def __init__(self, message: str, estimate: UpEstimate):
        super().__init__(message)
        self.estimate = estimate


def _undetermined(estimate: UpEstimate, where: str) -> str:
    guess = np.round(estimate.up, 3).tolist()
    return (
        f"{where}: the cameras do not determine the world's up direction: {estimate.reason} "
        f"(best guess {guess}, uncertain by {estimate.uncertainty_deg:.0f} deg)"
    )


def ambiguity_message(estimate: UpEstimate, where: str, option: str = "up") -> str:
    """What to say when ``where``'s cameras leave up open: why, how uncertain, and ``option=``."""
    return (
        f"{_undetermined(estimate, where)}; rather than guess, give it with {option}=+z "
        "(or -y, +x, ...: the axis of this file's world that points up)"
    )


def resolve_up(
    cameras: Sequence[Camera], up: Optional[np.ndarray] = None, where: str = "the cameras", option: str = "up"
) -> Tuple[np.ndarray, Optional[UpEstimate]]:
    """(up (3,) unit, the estimate or None when given): ``up`` as given, else estimated and
    snapped to a world axis within 5 degrees; :class:`AmbiguousUpError` when ambiguous."""
    if up is not None:
        return np.asarray(up, float) / np.linalg.norm(up), None
    estimate = up_estimate(cameras)
    if estimate.ambiguous:
        raise AmbiguousUpError(ambiguity_message(estimate, where, option), estimate)
    return snap_to_axis(estimate.up), estimate


def angle_from_z(up: np.ndarray) -> float:
    """Angle between ``up`` (3,) unit and +z, degrees."""
    return math.degrees(math.acos(float(np.clip(up[2], -1.0, 1.0))))


def tilt_degrees(cameras: Sequence[Camera]) -> float:
    """Angle between the estimated up direction and +z, degrees."""
    return angle_from_z(estimate_up(cameras))


def up_line(cameras: Sequence[Camera]) -> str:
    """One line for ``calib show``: the estimated up, its uncertainty and angle from +z."""
    estimate = up_estimate(cameras)
    tilt = "" if estimate.ambiguous else f"; {angle_from_z(estimate.up):.1f} deg from +z"
    return f"up from the cameras' orientations: {estimate.describe()}{tilt}"


def tilt_warning(cameras: Sequence[Camera], where: str) -> Optional[str]:
    """A warning naming ``where`` when the world looks tilted by more than 30 deg, or when the
    cameras do not determine up (so that a tilted world cannot be seen); else None."""
    estimate = up_estimate(cameras)
    if estimate.ambiguous:
        return (
            f"{_undetermined(estimate, where)}, so whether the world is z-up with the floor at z = 0 (as the capture "
            f"space and the synthetic engine assume) cannot be checked; if it is not, align it giving up: "
            f"`mvgformer-calib align in={where} out=... up=+z` (or -y, +x, ...; align=true align_up=... in "
            "mvgformer-predict)"
        )
    tilt = angle_from_z(estimate.up)
    if tilt <= TILT_WARNING_DEG:
        return None
    up = np.round(estimate.up, 3).tolist()
    return (
        f"{where}: the cameras' up direction is {tilt:.0f} deg from +z (estimated up {up} +- "
        f"{estimate.uncertainty_deg:.1f} deg): the world is not z-up with the floor at z = 0, which the capture "
        f"space and the synthetic engine assume; align it with `mvgformer-calib align in={where} out=...` (or "
        "align=true in mvgformer-predict)"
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
    """``X_aligned = Q X + d``: rotation Q (3, 3), shift d (3,) mm; ``up`` (3,) the original
    world's up that Q turns to +z, ``estimate`` the estimate it came from (None: given)."""

    Q: np.ndarray
    d: np.ndarray
    up: Optional[np.ndarray] = None
    estimate: Optional[UpEstimate] = None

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

    def turned_degrees(self) -> float:
        """The angle of the rotation Q, degrees."""
        return math.degrees(math.acos(float(np.clip((np.trace(self.Q) - 1) / 2, -1, 1))))

    def record(self) -> Dict[str, Any]:
        """The alignment as plain JSON values: ``rotation`` (3x3), ``offset`` (mm), ``up``,
        ``up_from`` ("given" or "estimated") and the estimate's ``up_uncertainty_deg``."""
        up = self.Q[2] if self.up is None else self.up  # Q takes up to +z: up is Q's last row
        out: Dict[str, Any] = {
            "transform": "X_aligned = rotation @ X + offset (X in the calibration's world, mm)",
            "rotation": np.asarray(self.Q, float).round(9).tolist(),
            "offset": np.asarray(self.d, float).round(6).tolist(),
            "up": np.asarray(up, float).round(9).tolist(),
            "up_from": "given" if self.estimate is None else "estimated",
        }
        if self.estimate is not None:
            out["up_estimated"] = np.asarray(self.estimate.up, float).round(9).tolist()
            out["up_uncertainty_deg"] = round(float(self.estimate.uncertainty_deg), 3)
        return out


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
    cameras: Sequence[Camera],
    up: Optional[np.ndarray] = None,
    floor: Union[None, float, np.ndarray] = None,
    where: str = "the cameras",
    option: str = "up",
) -> WorldAlignment:
    """The alignment of ``cameras``' world: ``up`` (estimated when None, snapped to a world axis
    within 5 degrees; :class:`AmbiguousUpError` naming ``where`` and ``option`` when the cameras
    do not determine it) to +z, floor to z = 0."""
    up, estimate = resolve_up(cameras, up, where, option)
    Q = rotation_between(up, np.array([0.0, 0.0, 1.0]))
    return WorldAlignment(Q, np.array([0.0, 0.0, -floor_height(up, floor)]), up, estimate)


def align_cameras(
    cameras: Sequence[Camera],
    up: Optional[np.ndarray] = None,
    floor: Union[None, float, np.ndarray] = None,
    where: str = "the cameras",
    option: str = "up",
) -> tuple:
    """(aligned cameras, :class:`WorldAlignment`); see :func:`world_alignment`."""
    alignment = world_alignment(cameras, up, floor, where, option)
    return [alignment.camera(c) for c in cameras], alignment
