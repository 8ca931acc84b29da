"""Which detections ``floor=auto`` reads its ankles from (:func:`mvgformer.tasks.floor.confident_ankles`)."""

from __future__ import annotations

import numpy as np

from mvgformer.geometry.joints import PANOPTIC15
from mvgformer.tasks.floor import confident_ankles

L_ANKLE, R_ANKLE = PANOPTIC15.joints.index("l_ankle"), PANOPTIC15.joints.index("r_ankle")


def person(left: float, right: float, score: float) -> np.ndarray:
    """A detection (J, 4) whose ankles are at heights ``left``, ``right`` mm, every other joint at 1 m."""
    out = np.zeros((PANOPTIC15.num_joints, 4))
    out[:, 2] = 1000.0
    out[L_ANKLE, 2], out[R_ANKLE, 2] = left, right
    out[:, 3] = score
    return out


def test_faint_detections_do_not_count():
    # two people (0.5 and 0.2: 0.2 >= 0.25 * 0.5) and a query left on no one (0.01), whose ankles
    # hang 400 mm up; by hand, the ankles read are 60, 80, 70, 75
    people = np.stack([person(60, 80, 0.5), person(70, 75, 0.2), person(400, 450, 0.01)])
    heights = confident_ankles(people)
    assert sorted(heights.tolist()) == [60.0, 70.0, 75.0, 80.0]
    assert np.median(heights) == 72.5  # with the faint one counted the median would be 77.5


def test_a_detection_just_under_a_quarter_of_the_best_is_left_out():
    people = np.stack([person(60, 80, 0.8), person(500, 500, 0.19)])  # 0.19 < 0.25 * 0.8
    assert sorted(confident_ankles(people).tolist()) == [60.0, 80.0]


def test_the_best_detection_always_counts_and_no_detection_gives_no_ankles():
    assert sorted(confident_ankles(person(65, 90, 0.003)[None]).tolist()) == [65.0, 90.0]
    assert confident_ankles(np.zeros((0, PANOPTIC15.num_joints, 4))).shape == (0,)
