"""World alignment: rigs written in camera 0's frame or in a randomly rotated world come back
z-up (camera centres within 1 mm after removing yaw and origin), the floor goes to z = 0, pixels
do not change (checked with OpenCV's projectPoints), and the tilt warning appears exactly when
the world is tilted.

The up estimate on seeded random rigs of each kind a user may have (a generator with a few
degrees of camera roll, as real rigs have: CMU Panoptic's 31 cameras 2.7 deg rms, 5.4 at most),
in a z-up world and in camera 0's frame, against the up the generator built them with: each is
right within the kind's stated tolerance and within its own reported uncertainty, or reported
ambiguous (which the kinds whose orientations do not fix up always are); never a confident
wrong answer."""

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


# ----------------------------------------------------------------------------- random rigs
ROLL_SD = 2.0  # deg, the cameras' roll noise (clipped at 3 sd)


def camera(name: str, centre, yaw: float, pitch: float, roll: float) -> Camera:
    """A camera of a z-up world at ``centre`` (mm) looking along ``yaw`` (deg about z), ``pitch``
    deg below the horizon, rolled by ``roll`` deg about its optical axis (positive: image
    clockwise)."""
    y, p, r = (math.radians(v) for v in (yaw, pitch, roll))
    forward = np.array([math.cos(p) * math.cos(y), math.cos(p) * math.sin(y), -math.sin(p)])
    right = np.array([math.sin(y), -math.cos(y), 0.0])  # horizontal, forward x z-up
    down = np.cross(forward, right)
    turn = np.array([[math.cos(r), -math.sin(r), 0.0], [math.sin(r), math.cos(r), 0.0], [0.0, 0.0, 1.0]])
    R = turn @ np.stack([right, down, forward])
    K = np.array([[1200.0, 0, 960], [0, 1200.0, 540], [0, 0, 1]])
    return Camera(name, K, R, -R @ np.asarray(centre, float), np.zeros(5), 1920, 1080)


def _on_circle(angle: float, radius: float, height: float) -> list:
    a = math.radians(angle)
    return [radius * math.cos(a), radius * math.sin(a), height]


def random_rig(kind: str, rng: np.random.Generator) -> list:
    """Cameras of one kind in a z-up world (see KINDS)."""

    def roll() -> float:
        return float(np.clip(rng.normal(0.0, ROLL_SD), -3 * ROLL_SD, 3 * ROLL_SD))

    def upright(name, angle, pitch):  # on a 4 m circle, facing its centre give or take
        return camera(
            name, _on_circle(angle, 4000, rng.uniform(1000, 3000)), angle + 180 + rng.uniform(-10, 10), pitch, roll()
        )

    def portrait(angle):
        side = float(rng.choice([-90.0, 90.0]))
        return camera(
            "portrait", _on_circle(angle, 4000, rng.uniform(1000, 3000)), angle + 180, rng.uniform(0, 40), side + roll()
        )

    if kind == "rolled ring":
        n = int(rng.integers(3, 9))
        return [upright(f"c{k}", 360 * k / n + rng.uniform(-20, 20), rng.uniform(-10, 45)) for k in range(n)]
    if kind == "ceiling":  # 60-90 deg down from 3-4.5 m: image-up nearly horizontal
        n = int(rng.integers(3, 9))
        return [
            camera(
                f"c{k}",
                _on_circle(360 * k / n + rng.uniform(-20, 20), 2000, rng.uniform(3000, 4500)),
                360 * k / n + 180 + rng.uniform(-30, 30),
                rng.uniform(60, 90),
                roll(),
            )
            for k in range(n)
        ]
    if kind == "nearly straight down":  # 2-6 cameras within 4 deg of straight down, each its own yaw
        n = int(rng.integers(2, 7))
        return [
            camera(
                f"c{k}", [*rng.uniform(-2000, 2000, 2), 3500.0], rng.uniform(0, 360), 90 + rng.uniform(-4, 4), roll()
            )
            for k in range(n)
        ]
    if kind == "portrait on a 90 deg arc":
        cams = [upright(f"c{k}", 45 * k + rng.uniform(-5, 5), rng.uniform(0, 40)) for k in range(3)]
        cams.insert(int(rng.integers(0, 4)), portrait(rng.uniform(0, 90)))
        return cams
    if kind == "portrait in a ring of four":
        cams = [upright(f"c{k}", 90 * k + rng.uniform(-15, 15), rng.uniform(0, 40)) for k in range(4)]
        cams.insert(int(rng.integers(0, 5)), portrait(rng.uniform(0, 360)))
        return cams
    if kind == "parallel pair":  # one orientation, pitched 20 deg down, 30 cm apart
        yaw, r = rng.uniform(0, 360), roll()
        return [camera(f"c{k}", [300.0 * k, 0.0, 1500.0], yaw, 20.0, r) for k in range(2)]
    if kind == "parallel ceiling":  # one orientation, straight down
        yaw, r = rng.uniform(0, 360), roll()
        return [camera(f"c{k}", [1000.0 * k, 0.0, 3500.0], yaw, 90.0, r) for k in range(int(rng.integers(2, 5)))]
    if kind == "single":
        return [camera("c0", [0.0, 0.0, 2000.0], rng.uniform(0, 360), rng.uniform(-10, 80), roll())]
    raise ValueError(kind)


# kind: (tolerance in deg of a confident answer, the least share of confident answers); None:
# the orientations do not fix up, every answer must be "ambiguous". Measured over seeds 0-299 in
# both frames (600 rigs a kind): largest errors 4.8 deg (rolled ring), 1.6 (ceiling), 0.3 (nearly
# straight down), 7.0 (portrait on the arc), 4.5 (portrait in the ring), never above the reported
# uncertainty; confident shares 99.2, 99.7, 67.7, 88.5, 100 %; the last three kinds 0 %.
KINDS = {
    "rolled ring": (6.0, 0.9),
    "ceiling": (3.0, 0.9),
    "nearly straight down": (1.0, 0.5),
    "portrait on a 90 deg arc": (8.0, 0.6),
    "portrait in a ring of four": (6.0, 0.9),
    "parallel pair": None,
    "parallel ceiling": None,
    "single": None,
}
FRAMES = ("z-up", "camera 0")


def in_frame(cams: list, frame: str):
    """(cameras, their world's true up (3,)) in the z-up world or in camera 0's frame."""
    if frame == "z-up":
        return cams, np.array([0.0, 0.0, 1.0])
    return camera0_frame(cams), cams[0].R @ np.array([0.0, 0.0, 1.0])


def degrees_between(a, b) -> float:
    return math.degrees(math.acos(float(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def check_kind(kind: str, frame: str, seeds) -> None:
    """Every rig of ``kind``: aligned along an up right within the tolerance, or refused (align
    asks for up=); then the report: refused rigs are ambiguous, the others right within their
    own uncertainty, which is under the ambiguity line."""
    expect = KINDS[kind]
    rigs = [in_frame(random_rig(kind, np.random.default_rng(seed)), frame) for seed in seeds]
    refused, failures = [], []
    for seed, (cams, truth) in zip(seeds, rigs):
        error = degrees_between(estimate_up(cams), truth)
        try:
            align_cameras(cams)
        except ValueError as exc:  # the cameras cannot tell: align refuses rather than guess
            assert "do not determine" in str(exc) and "up=+z" in str(exc), exc
            refused.append(seed)
            continue
        if expect is None or error > expect[0]:
            failures.append((seed, round(error, 1)))
    assert not failures, f"{kind} ({frame}): aligned along a wrong up (seed, error in deg): {failures}"
    if expect is not None:
        confident = len(seeds) - len(refused)
        assert confident >= expect[1] * len(seeds), f"{kind} ({frame}): only {confident} of {len(seeds)} confident"

    from mvgformer.geometry.up_direction import AMBIGUOUS_DEG, up_estimate

    for seed, (cams, truth) in zip(seeds, rigs):
        report = up_estimate(cams)
        assert report.ambiguous == (seed in refused), (seed, report)
        if report.ambiguous:
            assert report.uncertainty_deg > AMBIGUOUS_DEG and report.reason, (seed, report)
        else:
            assert degrees_between(report.up, truth) <= report.uncertainty_deg <= AMBIGUOUS_DEG, (seed, report)


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("kind", list(KINDS))
def test_up_on_random_rigs_is_right_or_ambiguous(kind, frame):
    check_kind(kind, frame, range(12))


@pytest.mark.slow
@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("kind", list(KINDS))
def test_up_on_many_random_rigs_is_right_or_ambiguous(kind, frame):
    check_kind(kind, frame, range(12, 112))


def test_ceiling_cameras_in_a_z_up_world_need_no_turning():
    """The review's case: ceiling cameras in a correct z-up world were turned upside down half of
    the time; now the alignment leaves them where they are (up snaps to +z)."""
    for seed in range(20):
        cams = random_rig("ceiling", np.random.default_rng(seed))
        aligned, alignment = align_cameras(cams)
        np.testing.assert_allclose(alignment.Q, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(centres(aligned), centres(cams), atol=1e-6)


def test_one_rolled_camera_does_not_tilt_the_others_answer():
    """A portrait camera among upright ones is named as the camera that does not fit; the answer
    is the upright cameras' own (to within their roll noise)."""
    from mvgformer.geometry.up_direction import up_estimate

    rolls = (1.5, -1.0, 2.0)  # deg: upright, give or take
    upright_only = [camera(f"c{k}", _on_circle(45 * k, 4000, 2000), 45 * k + 180, 15.0, rolls[k]) for k in range(3)]
    with_portrait = upright_only + [camera("portrait", _on_circle(20, 4000, 1500), 200, 10.0, 90.0)]
    a, b = up_estimate(upright_only), up_estimate(with_portrait)
    assert b.outliers == ("portrait",) and not b.ambiguous
    assert degrees_between(a.up, b.up) < 0.5
    assert degrees_between(b.up, [0, 0, 1]) < b.uncertainty_deg


def test_an_ambiguous_rig_is_refused_unless_up_is_given():
    cams = random_rig("parallel pair", np.random.default_rng(0))
    with pytest.raises(ValueError) as err:
        align_cameras(cams, where="pair.toml")
    text = str(err.value)
    assert text.startswith("pair.toml: ") and "parallel" in text and "uncertain by" in text and "up=+z" in text
    warning = tilt_warning(cams, "pair.toml")  # calib show / predict without align say it too
    assert warning is not None and "cannot be checked" in warning and "up=" in warning
    aligned, alignment = align_cameras(cams, up=parse_up("+z"))  # given: no estimate, no question
    np.testing.assert_allclose(alignment.Q, np.eye(3), atol=1e-12)


def test_the_alignment_records_its_rotation_and_offset():
    """The record says X_aligned = rotation @ X + offset; checked on points with numpy."""
    rig = z_up_rig()
    tilted, Q = random_world(rig)
    d = np.array([3000.0, -7000.0, 2500.0])
    alignment = world_alignment(tilted, floor=float(np.array([0.0, 0, 1]) @ Q.T @ d))
    record = alignment.record()
    R, offset = np.array(record["rotation"]), np.array(record["offset"])
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-8)
    X = np.array([[1200.0, -300.0, 900.0], [500.0, 200.0, 1700.0]])  # in the z-up world
    tilted_X = X @ Q.T + d
    # z-up again: heights as in the rig (up to a yaw about z: only z is compared)
    np.testing.assert_allclose((tilted_X @ R.T + offset)[:, 2], X[:, 2], atol=1.0)
    np.testing.assert_allclose(record["up"], Q @ [0, 0, 1.0], atol=1e-3)
    assert record["up_from"] == "estimated" and 0 < record["up_uncertainty_deg"] < 10
