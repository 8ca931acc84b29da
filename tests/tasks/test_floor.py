"""Which detections ``floor=auto`` reads its ankles from (:func:`mvgformer.tasks.floor.confident`), and
up from people standing on a floor (:func:`mvgformer.tasks.floor.people_up`)."""

from __future__ import annotations

import numpy as np

from mvgformer.geometry.joints import PANOPTIC15
from mvgformer.tasks.floor import confident

L_ANKLE, R_ANKLE = PANOPTIC15.joints.index("l_ankle"), PANOPTIC15.joints.index("r_ankle")


def confident_ankles(people: np.ndarray) -> np.ndarray:
    """(2M,) ankle heights of the detections :func:`confident` keeps."""
    return confident(people)[:, [L_ANKLE, R_ANKLE], 2].ravel()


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


def standing(
    rng: np.random.Generator, n: int, up: np.ndarray, extent: float = 3000.0, noise: float = 20.0, lean: float = 2.0
) -> np.ndarray:
    """``n`` detections (n, J, 4) standing on the plane through the origin with normal ``up``:
    ankles 70 mm above it (+- ``noise`` mm), mid-hip 900 mm along ``up`` and the neck 550 mm above
    it (torsos leaning ``lean`` degrees at random), feet spread over ``extent`` mm."""
    up = up / np.linalg.norm(up)
    a = np.cross(up, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(up, a)  # a, b span the floor
    out = np.zeros((n, PANOPTIC15.num_joints, 4))
    for i in range(n):
        foot = rng.uniform(-extent / 2, extent / 2, 2) @ np.stack([a, b])  # (3,)
        for ankle, side in ((L_ANKLE, 1), (R_ANKLE, -1)):
            out[i, ankle, :3] = foot + side * 100 * a + (70 + rng.normal(0, noise)) * up
        tilt = np.radians(lean) * rng.normal(size=2) @ np.stack([a, b])
        axis = (up + tilt) / np.linalg.norm(up + tilt)
        out[i, PANOPTIC15.index("mid_hip"), :3] = foot + 900 * up
        out[i, PANOPTIC15.index("neck"), :3] = foot + 900 * up + 550 * axis
        out[i, :, 3] = 0.5
    return out


def angle(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1.0, 1.0))))


def test_up_from_people_standing_on_a_tilted_floor():
    from mvgformer.tasks.floor import people_up

    rng = np.random.default_rng(0)
    up = np.array([np.sin(np.radians(3.0)), 0.0, np.cos(np.radians(3.0))])  # 3 degrees off +z
    exact = standing(rng, 10, up, noise=0.0, lean=0.0)
    assert angle(people_up(exact), up) < 0.01  # the plane's normal and the torsos are both up
    people = standing(rng, 20, up)
    people[0, L_ANKLE, 2] += 600.0  # one ankle lifted far off the floor: dropped by the fit
    found = people_up(people)
    assert found is not None and found[2] > 0
    # the torsos' mean of 20 leans of 2 degrees is off by ~0.45 degrees, the ankles' plane by less
    # than 0.1; their average by about half the torsos'. The tilt itself is 3 degrees.
    assert angle(found, up) < 0.75, angle(found, up)


def test_too_few_people_or_feet_in_a_line_do_not_measure_up():
    from mvgformer.tasks.floor import MIN_PEOPLE, people_up

    rng = np.random.default_rng(1)
    up = np.array([0.0, 0.0, 1.0])
    assert people_up(standing(rng, MIN_PEOPLE - 1, up)) is None
    in_a_line = standing(rng, 12, up)
    in_a_line[:, :, 1] = rng.uniform(-200, 200, (12, 1))  # every foot within 0.4 m across: no plane
    assert people_up(in_a_line) is None
    assert people_up(standing(rng, 12, up)) is not None
