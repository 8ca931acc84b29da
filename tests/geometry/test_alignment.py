"""World alignment: rigs written in camera 0's frame or in a randomly rotated world come back
z-up (camera centres within 1 mm after removing yaw and origin), the floor goes to z = 0, pixels
do not change (checked with OpenCV's projectPoints), and the tilt warning appears exactly when
the world is tilted."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mvgformer.geometry import Camera, load_rig, read_calibration, write_calibration
from mvgformer.geometry.alignment import (
    align_cameras,
    estimate_up,
    parse_up,
    tilt_degrees,
    tilt_warning,
    world_alignment,
)
from mvgformer.tasks.calib import run as calib


def upright(centre, target) -> np.ndarray:
    """World-to-camera R of an upright camera (no roll) at centre looking at target, z up."""
    f = np.asarray(target, float) - centre
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    return np.stack([r, np.cross(f, r), f])


def z_up_rig(n=6, seed=0):
    rng = np.random.default_rng(seed)
    cams = []
    for k in range(n):
        a = 2 * math.pi * k / n + rng.uniform(-0.3, 0.3)
        c = np.array([1000 + 4500 * math.cos(a), -500 + 4500 * math.sin(a), rng.uniform(1200, 3200)])
        R = upright(c, [1000 + rng.uniform(-300, 300), -500 + rng.uniform(-300, 300), 900.0])
        K = np.array([[1200.0, 0, 960], [0, 1200.0, 540], [0, 0, 1]])
        cams.append(Camera(f"c{k}", K, R, -R @ c, np.array([-0.1, 0.02, 0, 0, 0]), 1920, 1080))
    return cams


def in_world(cams, Q, d):
    """The same cameras in the world X' = Q X + d."""
    out = []
    for c in cams:
        R = c.R @ Q.T
        out.append(Camera(c.name, c.K, R, c.t - R @ d, c.dist, c.width, c.height))
    return out


def centres(cams):
    return np.stack([c.position for c in cams])


def residual_after_yaw_and_origin(a, b) -> float:
    """Largest distance between point sets a, b (N, 3) after the best yaw about z and shift."""
    a0, b0 = a - a.mean(0), b - b.mean(0)
    h = b0[:, :2].T @ a0[:, :2]
    u, _, vt = np.linalg.svd(h)
    rot = u @ vt
    if np.linalg.det(rot) < 0:
        rot = u @ np.diag([1, -1]) @ vt
    b2 = b0.copy()
    b2[:, :2] = b0[:, :2] @ rot
    return float(np.linalg.norm(a0 - b2, axis=1).max())


def camera0_frame(cams):
    return in_world(cams, cams[0].R, cams[0].t)


def random_world(cams, seed=1):
    Q = Rotation.random(random_state=seed).as_matrix()
    return in_world(cams, Q, np.array([3000.0, -7000.0, 2500.0])), Q


@pytest.mark.parametrize("which", ["camera0", "random"])
def test_a_tilted_world_aligns_back_to_the_z_up_rig(which):
    rig = z_up_rig()
    tilted = camera0_frame(rig) if which == "camera0" else random_world(rig)[0]
    assert tilt_degrees(tilted) > 30.0
    aligned, _ = align_cameras(tilted)
    assert tilt_degrees(aligned) < 1e-6
    assert residual_after_yaw_and_origin(centres(rig), centres(aligned)) < 1.0
    # heights differ by one constant (the unknown floor): z up, not down
    dz = centres(aligned)[:, 2] - centres(rig)[:, 2]
    assert np.ptp(dz) < 1.0


def test_the_floor_goes_to_z_0_and_pixels_do_not_change():
    rig = z_up_rig()
    tilted, Q = random_world(rig)
    d = np.array([3000.0, -7000.0, 2500.0])
    floor_points = np.array([[0.0, 0.0, 0.0], [2000.0, 500.0, 0.0], [-1000.0, 3000.0, 0.0]]) @ Q.T + d
    aligned, alignment = align_cameras(tilted, floor=floor_points)
    np.testing.assert_allclose(centres(aligned)[:, 2], centres(rig)[:, 2], atol=1.0)
    # a height instead of points: the same
    height = float(np.median(floor_points @ estimate_up(tilted)))
    np.testing.assert_allclose(world_alignment(tilted, floor=height).d, alignment.d)
    # the same physical point lands on the same pixel (OpenCV) in both worlds; and back again
    X = np.array([[1200.0, -300.0, 900.0], [500.0, 200.0, 1700.0]]) @ Q.T + d  # in the tilted world
    for before, after in zip(tilted, aligned):
        a, _ = cv2.projectPoints(X, cv2.Rodrigues(before.R)[0], before.t, before.K, before.dist)
        b, _ = cv2.projectPoints(alignment.to_aligned(X), cv2.Rodrigues(after.R)[0], after.t, after.K, after.dist)
        np.testing.assert_allclose(a, b, atol=1e-6)
    np.testing.assert_allclose(alignment.to_original(alignment.to_aligned(X)), X, atol=1e-9)


def test_a_given_up_axis_and_its_spelling():
    rig = z_up_rig()
    y_down = in_world(rig, np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]), np.zeros(3))  # z up -> -y
    assert np.allclose(estimate_up(y_down), [0, -1, 0], atol=1e-9)
    aligned, _ = align_cameras(y_down, up=parse_up("-y"))
    assert residual_after_yaw_and_origin(centres(rig), centres(aligned)) < 1.0
    with pytest.raises(ValueError, match="expected"):
        parse_up("up")


def test_the_warning_appears_exactly_when_the_world_is_tilted(tmp_path):
    for name in ("panoptic", "shelf", "campus"):
        assert tilt_warning(load_rig(name).cameras, name) is None
    rig = z_up_rig()
    assert tilt_warning(rig, "rig.toml") is None
    slight = in_world(rig, Rotation.from_euler("x", 20, degrees=True).as_matrix(), np.zeros(3))
    assert tilt_warning(slight, "rig.toml") is None  # 20 deg: below the 30 deg line
    steep = in_world(rig, Rotation.from_euler("x", 40, degrees=True).as_matrix(), np.zeros(3))
    warning = tilt_warning(steep, "rig.toml")
    assert warning is not None and warning.startswith("rig.toml: ") and "40 deg from +z" in warning


def test_calib_align_writes_a_z_up_file_and_show_warns_only_before(tmp_path):
    rig = z_up_rig()
    tilted = write_calibration(camera0_frame(rig), tmp_path / "tilted.toml", "anipose")
    shown = calib(["show", f"in={tilted}"])
    assert "WARNING" in shown and str(tilted) in shown
    out = tmp_path / "aligned.toml"
    message = calib(["align", f"in={tilted}", f"out={out}", f"floor={-centres(rig)[0, 2]}"])
    assert message.startswith("wrote 6 cameras as anipose") and "world turned by" in message
    aligned = read_calibration(out)
    assert tilt_degrees(aligned) < 1e-3 and "WARNING" not in calib(["show", f"in={out}"])
    # the floor: camera 0 stood at its height above the floor, the origin was camera 0
    np.testing.assert_allclose(centres(aligned)[:, 2], centres(rig)[:, 2], atol=1.0)
    points = tmp_path / "floor.txt"
    np.savetxt(points, camera_points_on_floor(rig))
    aligned_again = read_calibration(calib_out(tmp_path, tilted, f"floor={points}"))
    np.testing.assert_allclose(centres(aligned_again)[:, 2], centres(rig)[:, 2], atol=1.0)


def camera_points_on_floor(rig):
    """Floor points of the z-up rig (z = 0) written in camera 0's frame."""
    floor = np.array([[0.0, 0.0, 0.0], [1500.0, 700.0, 0.0], [-900.0, 2500.0, 0.0], [300.0, -2000.0, 0.0]])
    return floor @ rig[0].R.T + rig[0].t


def calib_out(tmp_path, src, *args):
    out = tmp_path / "again.toml"
    calib(["align", f"in={src}", f"out={out}", *args])
    return out


def test_the_example_user_rig_is_z_up():
    from mvgformer.tasks.locations import repo_root

    assert tilt_degrees(read_calibration(repo_root() / "docs" / "examples" / "user_rig.toml")) < 5.0


def test_an_estimate_near_a_world_axis_snaps_to_it():
    from mvgformer.geometry.alignment import snap_to_axis

    tilt = Rotation.from_euler("x", 3, degrees=True).as_matrix()
    rig = in_world(z_up_rig(), tilt, np.zeros(3))  # 3 deg off z: what a few degrees of camera roll give
    aligned, alignment = align_cameras(rig)
    assert np.allclose(alignment.Q, np.eye(3))  # left as it is
    np.testing.assert_allclose(snap_to_axis(np.array([0.05, -0.9987, 0.0])), [0, -1, 0])
    steep = in_world(z_up_rig(), Rotation.from_euler("x", 8, degrees=True).as_matrix(), np.zeros(3))
    assert not np.allclose(align_cameras(steep)[1].Q, np.eye(3))
