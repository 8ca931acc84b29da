"""``mvgformer-calib align floor=auto``: the floor from the ankles of the people that the packaged
model finds in synthetic footage, rendered through the example rig (z-up, floor at z = 0) whose
calibration is then written with the origin 1.234 m above the floor. Up is not given: the
estimate from the cameras is what the floor is measured along."""

from __future__ import annotations

import numpy as np
import pytest

from mvgformer.data.synthetic.export import export_dataset
from mvgformer.geometry import read_calibration, write_calibration
from mvgformer.tasks.calib import UsageError
from mvgformer.tasks.calib import run as calib
from mvgformer.tasks.locations import repo_root

from .conftest import one_thread

SHIFT = 1234.0


# Measured on this footage with the packaged model (python benchmarks/floor_passes.py --passes
# 1,2,3; up estimated), the floor's error after:
#   the provisional floor alone (1 m below the optical axes' meeting point)  328 mm
#   one correction pass                                                       12.8 mm
#   two passes (floor=auto)                                                    9.3 mm
#   three                                                                     14.0 mm
# with the model shipped since the sixth session of 2026-12-24; the one before it +3.6 mm after
# two, two other fine-tunes +2.1 and +4.3 mm. Before only the confident detections counted, the
# faint ones moved it: 13.2 mm with the model before, 1.2-33.1 mm with the fine-tunes. A model
# from before 2026-12-20 took 228 / 146 / 69 / 29 mm after one / two / three / five passes (its
# ankles moved by only part of a change of the floor). The tolerance is the target, 30
# mm: a broken correction leaves the provisional floor's 328 mm.
FLOOR_TOLERANCE = 30.0


def test_floor_auto_recovers_the_floor_from_the_people(tmp_path):
    rig = repo_root() / "docs" / "examples" / "user_rig.toml"
    cameras = read_calibration(rig)
    export_dataset(
        "panoptic",
        tmp_path / "footage",
        num_frames=12,
        seed=7,
        rig=str(rig),
        image_size=(640, 360),
        sequence="mine",
        scene={"max_people": 3},
        progress=False,
    )
    # the same cameras, the world's origin 1.234 m above the floor: z_file = z - 1234
    raised = [
        c.__class__(c.name, c.K, c.R, c.t + c.R @ np.array([0.0, 0.0, SHIFT]), c.dist, c.width, c.height)
        for c in read_calibration(tmp_path / "footage" / "mine" / "calibration_mine.json")
    ]
    src = write_calibration(raised, tmp_path / "raised.toml", "anipose")
    out = tmp_path / "aligned.toml"
    with one_thread():
        message = calib(
            [
                "align",
                f"in={src}",
                f"out={out}",
                "floor=auto",
                "ckpt=packaged",
                f"input={tmp_path / 'footage' / 'mine' / 'hdImgs'}",
                "frames=0:12:2",  # no up=: estimated (and snapped to +z, the rig is z-up)
            ]
        )
    assert "ankles" in message and "from the cameras" in message
    heights = np.array([c.position[2] for c in read_calibration(out)])
    expected = np.array([c.position[2] for c in cameras])
    offset = heights - expected
    assert np.ptp(offset) < 1.0  # one shift for every camera: only the floor moved
    assert np.abs(offset).max() < FLOOR_TOLERANCE, offset.round(1)
    # the test's power: the provisional floor alone (numpy, from the optical axes) is further off
    assert abs(provisional_floor(raised) + SHIFT) > FLOOR_TOLERANCE + 30.0
    assert np.abs(offset).max() < SHIFT / 2  # far closer than the 1.234 m the file was off


def provisional_floor(cameras) -> float:
    """1 m below the point closest (least squares) to every optical axis, z of the file's world."""
    A, b = np.zeros((3, 3)), np.zeros(3)
    for c in cameras:
        axis = c.R[2]  # the optical axis in the world
        P = np.eye(3) - np.outer(axis, axis)
        A, b = A + P, b + P @ (-c.R.T @ c.t)
    return float(np.linalg.solve(A, b)[2]) - 1000.0


def test_up_from_the_people_levels_a_tilted_world_better_than_the_cameras(tmp_path):
    """CMU0 footage whose calibration is written in camera 0's frame (as aniposelib leaves it):
    the cameras' orientations give up 2.5 deg off; ``up=people`` refines it with the plane the
    people's ankles stand on and their torsos, and finds the floor with it."""
    from mvgformer.data.arrangements import load_arrangement
    from mvgformer.geometry.alignment import estimate_up

    export_dataset(
        "panoptic",
        tmp_path / "footage",
        num_frames=20,
        seed=1000,
        cameras=list(load_arrangement("CMU0").cameras),
        image_size=(256, 144),
        sequence="mine",
        scene={"max_people": 3},
        progress=False,
    )
    z_up = read_calibration(tmp_path / "footage" / "mine" / "calibration_mine.json")
    R0, t0 = z_up[0].R, z_up[0].t
    cam0 = [c.__class__(c.name, c.K, c.R @ R0.T, c.t - c.R @ R0.T @ t0, c.dist, c.width, c.height) for c in z_up]
    src = write_calibration(cam0, tmp_path / "cam0.toml", "anipose")
    true_up = R0 @ np.array([0.0, 0.0, 1.0])  # +z of the world, in camera 0's frame
    cameras_off = np.degrees(np.arccos(estimate_up(cam0) @ true_up))
    out = tmp_path / "aligned.toml"
    common = [f"in={src}", "ckpt=packaged", f"input={tmp_path / 'footage' / 'mine' / 'hdImgs'}", "frames=0:20:2"]
    with one_thread():
        message = calib(["align", *common, f"out={out}", "up=people"])
    assert "from the people" in message and "ankles" in message
    aligned = read_calibration(out)
    Q = aligned[0].R.T @ cam0[0].R  # X_aligned = Q X + d: camera 0's rotation R_aligned = R Q^T
    people_off = np.degrees(np.arccos(np.clip((Q @ true_up)[2], -1.0, 1.0)))  # the true up against +z
    # measured with the packaged model: 2.49 deg from the cameras, under 1 deg with the people
    print(f"up off: cameras {cameras_off:.2f} deg, people {people_off:.2f} deg")
    assert cameras_off > 2.0  # the test's power: the cameras alone leave it this far off
    assert people_off < 1.5, people_off
    # the floor at z = 0: the true floor (z = 0 of the z-up world) is a plane through camera 0's
    # frame point t0 (the z-up origin) with normal true_up; in the aligned world its height is
    floor_z = (Q @ t0 + (aligned[0].R.T @ (cam0[0].t - aligned[0].t)))[2]  # d = R_al^T (t - t_al)
    assert abs(floor_z) < FLOOR_TOLERANCE, floor_z
    with pytest.raises(UsageError, match="up=people finds the floor"):
        calib(["align", *common, f"out={out}", "up=people", "floor=-100"])
