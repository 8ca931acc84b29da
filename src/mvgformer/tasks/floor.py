"""The floor, and optionally up, of a calibration's world from the people in its footage
(``floor=auto``, ``up=people``).

A calibration from the wild rarely says where the floor is. With the world turned z-up
(:mod:`mvgformer.geometry.alignment`), a first pass of a checkpoint over some frames finds the
people, and the floor lies one ankle height below their ankles:

1. a provisional floor 1 m below the point closest to all optical axes (cameras look at people,
   whose middle is about 1 m up);
2. ``mvgformer-predict`` on ``frames`` of the footage through the provisionally aligned cameras;
3. floor = provisional floor + median height of the ankles of the confident detections (score at
   least :data:`MIN_RELATIVE_SCORE` of the best one's) - :data:`ANKLE_HEIGHT`; repeated once from
   that floor (the capture space then sits where the people are).

The detections kept are those a user would keep: the faint ones (scores of 0.003-0.014 where the
people score 0.2-0.56) are queries left on no one, whose ankles hang anywhere from 0.4 m below
the floor to 0.5 m above it. Counted in, they moved the floor by 10-30 mm from one checkpoint to
the next (and between the float32 and float16 copies of one); see ``benchmarks/floor_passes.py``.

With ``refine_up`` (``up=people`` in ``mvgformer-calib align``, ``align_up=people`` in
``mvgformer-predict``) each pass also measures up in the provisionally aligned world from the same
people (:func:`people_up`): the normal of the plane their ankles stand on, averaged with the mean
direction of their torsos (mid-hip to neck). The cameras' orientations alone leave up a few
degrees off (2.5 degrees on the test's camera-0 frame of CMU0, where the people give 0.5-1.1
degrees by either measure, docs/your_own_cameras.md), and a tilted world costs the model accuracy.
A people's up within :data:`AXIS_DEG` of a world axis is taken to be that axis (a calibration's
world is usually axis-aligned); one more than :data:`MAX_UP_CHANGE_DEG` from the cameras' is
not used (a warning says so).
"""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np
from omegaconf import DictConfig, OmegaConf

from ..geometry import Camera, write_calibration
from ..geometry.alignment import resolve_up, snap_to_axis, world_alignment
from ..geometry.calibration import axes_meeting_point
from ..geometry.joints import PANOPTIC15
from ..geometry.up_direction import angle_degrees

log = logging.getLogger(__name__)

ANKLE_HEIGHT = 70.0  # mm: the median ankle height of the synthetic engine's people (measured, 71 mm)
MIN_RELATIVE_SCORE = 0.25  # detections scoring below this fraction of the best one's are not people
ANKLES = (PANOPTIC15.joints.index("l_ankle"), PANOPTIC15.joints.index("r_ankle"))
NECK, MID_HIP = PANOPTIC15.joints.index("neck"), PANOPTIC15.joints.index("mid_hip")
MIN_PEOPLE = 6  # confident detections needed to measure up from the people
MIN_SPREAD = 1000.0  # mm: the ankles' extent needed across the floor, in its narrower direction
AXIS_DEG = 2.0  # a people's up this close to a world axis is taken to be that axis
MAX_UP_CHANGE_DEG = 10.0  # a people's up further than this from the cameras' is not used


class FloorError(ValueError):
    """The footage gave no people to find the floor from."""


def confident(people: np.ndarray) -> np.ndarray:
    """The detections of ``people`` (N, J, 4: x, y, z and the person's score) that score at least
    :data:`MIN_RELATIVE_SCORE` times the best one; (M, J, 4)."""
    if len(people) == 0:
        return people
    scores = people[:, 0, 3]  # (N,)
    return people[scores >= MIN_RELATIVE_SCORE * scores.max()]


def people_up(people: np.ndarray) -> Optional[np.ndarray]:
    """Up (3,) unit with a positive z, from detections ``people`` (M, J, >= 3) standing on one
    floor: the normal of the plane through their ankles (least squares, twice dropping ankles more
    than 2.5 robust standard deviations off it) averaged with their mean torso direction (mid-hip
    to neck, unit). None when there are fewer than :data:`MIN_PEOPLE` or their ankles span less
    than :data:`MIN_SPREAD` mm in the floor's narrower direction.

    Equal weights, not each estimate's own variance: a checkpoint trained in z-up worlds pulls its
    ankles toward the height it expects, so in a tilted world the plane follows the tilt less than
    its residual says (with inverse-variance weights the test's camera-0 frame ended 2.3 degrees
    off, with equal ones 0.6; the cameras alone 2.5)."""
    if len(people) < MIN_PEOPLE:
        return None
    ankles = people[:, list(ANKLES), :3].reshape(-1, 3)  # (2M, 3)
    keep = np.ones(len(ankles), dtype=bool)
    for _ in range(3):
        centre = ankles[keep].mean(0)
        _, _, axes = np.linalg.svd(ankles[keep] - centre, full_matrices=False)
        off = (ankles - centre) @ axes[2]  # (2M,) distance from the plane
        mad = 1.4826 * np.median(np.abs(off[keep] - np.median(off[keep])))
        keep = np.abs(off - np.median(off[keep])) <= 2.5 * max(mad, 1.0)
    centre = ankles[keep].mean(0)
    _, _, axes = np.linalg.svd(ankles[keep] - centre, full_matrices=False)
    if np.ptp((ankles[keep] - centre) @ axes[1]) < MIN_SPREAD:
        return None
    normal = axes[2] if axes[2][2] > 0 else -axes[2]
    torso = people[:, NECK, :3] - people[:, MID_HIP, :3]  # (M, 3)
    torso = (torso / np.linalg.norm(torso, axis=1, keepdims=True).clip(min=1e-9)).mean(0)
    up = normal + torso / max(np.linalg.norm(torso), 1e-9)
    return up / np.linalg.norm(up)


#: ``mvgformer.tasks.predict.predict``'s signature: (config, output folder); passed in by the callers
#: (calib, predict) so that this module, which predict uses, does not import it
Predictor = Callable[[DictConfig, Path], Any]


def _detections(
    predict: Predictor, cameras: Sequence[Camera], ckpt: str, footage: str, frames: str, work: Path
) -> np.ndarray:
    """The :func:`confident` detections (M, J, 4) of ``ckpt`` in ``frames`` of ``footage``, in the
    world of ``cameras``."""
    calibration = write_calibration(list(cameras), work / "calibration.toml", "anipose")
    cfg = OmegaConf.create(
        {
            "ckpt": ckpt,
            "input": footage,
            "calibration": str(calibration),
            "calibration_format": "anipose",
            "frames": frames,
            "space": "auto",
            "progress_bar": False,
            "postprocess": {"score_threshold": None},
        }
    )
    out = work / "pass"
    out.mkdir(parents=True, exist_ok=True)
    predict(cfg, out)
    result = np.load(out / "poses.npz")
    return confident(result["poses"][result["valid"]])  # poses (F, P, J, 4) -> (N, J, 4)


@dataclass(frozen=True)
class PeopleWorld:
    """What the people of the footage say about the world: ``floor`` (mm along ``up``, in the
    cameras' own world), ``up`` (3,) unit, the ``ankles`` the floor was measured from, and whether
    up came from the people (``up_from_people``) and how far it moved from the start (degrees)."""

    floor: float
    up: np.ndarray
    ankles: int
    up_from_people: bool = False
    up_moved_deg: float = 0.0


def estimate_world(
    predict: Predictor,
    cameras: Sequence[Camera],
    ckpt: str,
    footage: str,
    up: Optional[np.ndarray] = None,
    frames: str = "0:40:4",
    passes: int = 2,
    where: str = "the calibration",
    refine_up: bool = False,
) -> PeopleWorld:
    """The floor (and with ``refine_up`` up) from ``passes`` runs of ``ckpt`` over ``frames`` of
    ``footage`` through ``predict`` (:func:`mvgformer.tasks.predict.predict`; module doc). ``up``
    None: estimated from the cameras (an error naming ``where`` when they do not determine it); it
    is where ``refine_up`` starts."""
    up, _ = resolve_up(cameras, up, where, "up")
    start = up
    floor = float(axes_meeting_point(cameras) @ up) - 1000.0
    count, from_people = 0, False
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(int(passes)):
            alignment = world_alignment(cameras, up, floor)
            aligned = [alignment.camera(c) for c in cameras]
            people = _detections(predict, aligned, ckpt, footage, frames, Path(tmp) / f"pass{k}")  # (M, J, 4) aligned
            if len(people) == 0:
                raise FloorError(
                    f"floor=auto: {ckpt} found nobody in frames {frames} of {footage}; give floor=HEIGHT or frames="
                )
            ankles = people[:, list(ANKLES), :3].reshape(-1, 3)  # (2M, 3) in the aligned world
            on_floor = np.array([*ankles[:, :2].mean(0), np.median(ankles[:, 2]) - ANKLE_HEIGHT])  # (3,)
            new_up = up
            if refine_up:
                measured = people_up(people)
                if measured is None:
                    log.warning(
                        "up=people: %d confident people in frames %s of %s (ankles spanning under %.0f mm) do not "
                        "measure up; kept the cameras' estimate",
                        len(people),
                        frames,
                        footage,
                        MIN_SPREAD,
                    )
                else:
                    candidate = snap_to_axis(alignment.Q.T @ measured, AXIS_DEG)  # back in the cameras' world
                    moved = float(angle_degrees(candidate, start))
                    if moved > MAX_UP_CHANGE_DEG:
                        log.warning(
                            "up=people: the people's up is %.1f deg from the cameras' (more than %.0f); kept the "
                            "cameras' estimate",
                            moved,
                            MAX_UP_CHANGE_DEG,
                        )
                    else:
                        new_up, from_people = candidate, True
            point = alignment.to_original(on_floor)  # a point of the floor in the cameras' world
            up, floor = new_up, float(point @ new_up)
            count = len(ankles)
            log.info(
                "floor=auto pass %d: %d ankles, floor at %.1f mm along up %s", k + 1, count, floor, np.round(up, 4)
            )
    return PeopleWorld(floor, up, count, from_people, float(angle_degrees(up, start)))
