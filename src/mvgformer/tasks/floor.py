"""The floor of a calibration's world from the people in its footage (``floor=auto``).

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
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path
from typing import Optional, Sequence, Tuple

import numpy as np
from omegaconf import OmegaConf

from ..geometry import Camera, write_calibration
from ..geometry.alignment import resolve_up, world_alignment
from ..geometry.calibration import axes_meeting_point
from ..geometry.joints import PANOPTIC15

log = logging.getLogger(__name__)

ANKLE_HEIGHT = 70.0  # mm: the median ankle height of the synthetic engine's people (measured, 71 mm)
MIN_RELATIVE_SCORE = 0.25  # detections scoring below this fraction of the best one's are not people
ANKLES = (PANOPTIC15.joints.index("l_ankle"), PANOPTIC15.joints.index("r_ankle"))


class FloorError(ValueError):
    """The footage gave no people to find the floor from."""


def confident_ankles(people: np.ndarray) -> np.ndarray:
    """Heights (z, mm) of the ankles of the detections ``people`` (N, J, 4: x, y, z and the
    person's score) that score at least :data:`MIN_RELATIVE_SCORE` times the best one; (2M,)."""
    if len(people) == 0:
        return np.zeros(0)
    scores = people[:, 0, 3]  # (N,)
    kept = people[scores >= MIN_RELATIVE_SCORE * scores.max()]  # (M, J, 4)
    return kept[:, list(ANKLES), 2].ravel()


def _ankle_heights(cameras: Sequence[Camera], ckpt: str, footage: str, frames: str, work: Path) -> np.ndarray:
    """Heights (z, mm) in the world of ``cameras`` of the confident detections' ankles (2M,)."""
    from .predict import predict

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
    return confident_ankles(result["poses"][result["valid"]])  # poses (F, P, J, 4) -> (N, J, 4)


def estimate_floor(
    cameras: Sequence[Camera],
    ckpt: str,
    footage: str,
    up: Optional[np.ndarray] = None,
    frames: str = "0:40:4",
    passes: int = 2,
    where: str = "the calibration",
) -> Tuple[float, int]:
    """(floor height along up in the cameras' own world, mm; ankles it was measured from).
    ``up`` None: estimated from the cameras (an error naming ``where`` when they do not determine it)."""
    up, _ = resolve_up(cameras, up, where, "up")
    floor = float(axes_meeting_point(cameras) @ up) - 1000.0
    count = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(int(passes)):
            alignment = world_alignment(cameras, up, floor)
            aligned = [alignment.camera(c) for c in cameras]
            heights = _ankle_heights(aligned, ckpt, footage, frames, Path(tmp) / f"pass{k}")
            if len(heights) == 0:
                raise FloorError(
                    f"floor=auto: {ckpt} found nobody in frames {frames} of {footage}; give floor=HEIGHT or frames="
                )
            floor += float(np.median(heights)) - ANKLE_HEIGHT
            count = len(heights)
            log.info("floor=auto pass %d: %d ankles, floor at %.1f mm along up", k + 1, count, floor)
    return floor, count
