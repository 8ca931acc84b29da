"""Our anipose reader and writer, alignment and triangulation against aniposelib's own files and
outputs (tests/fixtures/aniposelib, written by aniposelib 0.8.0 in a venv of its own with
tests/fixtures/aniposelib/make_fixtures.py; see that script for how to re-run it).

The writer's test needs no aniposelib here: the fixtures hold the rigs given to our writer, the
text it wrote and what aniposelib's ``CameraGroup.load`` read from that text. The test writes
the rigs with our writer now and checks that the text is the one aniposelib read, and that what
aniposelib read is the rig; a change to the writer fails until make_fixtures.py is re-run."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from mvgformer.geometry import Camera, read_calibration, stack_cameras, triangulate, write_calibration
from mvgformer.geometry.alignment import align_cameras, tilt_degrees, tilt_warning
from mvgformer.geometry.undistort import undistort_points

HERE = Path(__file__).resolve().parents[1] / "fixtures" / "aniposelib"
OUT = json.loads((HERE / "outputs.json").read_text())
READ = json.loads((HERE / "ours_read.json").read_text())  # what aniposelib read from our writer's files
CASES = json.loads((HERE / "writer_cases.json").read_text())["cases"]  # the rigs given to our writer


def project(cameras, points):
    return np.stack([c.project(torch.tensor(points, dtype=torch.float64))[0].numpy() for c in cameras])


@pytest.mark.parametrize(
    "name,points,expected", [("zup", "points_zup", "project_zup"), ("cam0", "points_cam0", "project_cam0")]
)
def test_our_reader_projects_as_aniposelib_does(name, points, expected):
    cameras = read_calibration(HERE / f"{name}.toml")
    assert [c.name for c in cameras] == [f"ceiling{k}" for k in range(6)]
    np.testing.assert_allclose(project(cameras, OUT[points]), np.array(OUT[expected]), atol=1e-6)


def rig_cameras(case) -> list:
    """The case's rig as cameras, from its plain numbers (Rodrigues by OpenCV)."""
    return [
        Camera(
            name=c["name"],
            K=np.array(c["matrix"], float),
            R=cv2.Rodrigues(np.array(c["rvec"], float))[0],
            t=np.array(c["tvec"], float),
            dist=np.array(c["dist"], float),
            width=c["size"][0],
            height=c["size"][1],
        )
        for c in case["cameras"]
    ]


NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?\d+[eE][-+]?\d+")


def assert_same_toml(text: str, reference: str, where: str) -> None:
    """The same file up to the last digits of its floats: identical text once every float is a
    placeholder, and the floats equal to 1e-12 (relative)."""
    assert NUMBER.sub("<float>", text) == NUMBER.sub("<float>", reference), (
        f"{where}: our anipose writer no longer writes the file aniposelib read; if the change is "
        "meant, re-run both steps of tests/fixtures/aniposelib/make_fixtures.py"
    )
    ours, theirs = (np.array([float(v) for v in NUMBER.findall(t)]) for t in (text, reference))
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-9, err_msg=where)


@pytest.mark.parametrize("case", CASES, ids=[c["file"] for c in CASES])
def test_aniposelib_reads_the_rig_from_what_our_writer_writes_now(case, tmp_path):
    """Our writer writes the rig now; aniposelib (in its own venv, make_fixtures.py) read that same
    file, and what it read is the rig: its camera order, names, sizes, matrices, distortions,
    rotations and translations (in the unit written), and its projections are OpenCV's."""
    written = write_calibration(rig_cameras(case), tmp_path / case["file"], "anipose", units=case["units"])
    read = READ["files"][case["file"]]
    assert_same_toml(written.read_text(), read["text"], case["file"])
    rig = case["cameras"]
    assert read["names"] == [c["name"] for c in rig] == [c["name"] for c in read["cameras"]]
    assert read["metadata"]["units"] == case["units"]
    mm = {"mm": 1.0, "cm": 10.0, "m": 1000.0}[case["units"]]
    for got, want in zip(read["cameras"], rig):
        assert list(got["size"]) == want["size"]
        np.testing.assert_allclose(got["matrix"], want["matrix"], atol=1e-12)
        np.testing.assert_allclose(got["distortions"], want["dist"], atol=1e-15)
        R_got, R_want = (cv2.Rodrigues(np.array(v, float))[0] for v in (got["rotation"], want["rvec"]))
        # 1e-7: OpenCV's matrix -> Rodrigues vector keeps ~1e-8 near a half turn (ceiling4 of rig.json)
        np.testing.assert_allclose(R_got, R_want, atol=1e-7)
        np.testing.assert_allclose(np.array(got["translation"]) * mm, want["tvec"], atol=1e-6)
    points = np.array(case["points"], float)
    for uv, want in zip(np.array(read["project"]), rig):
        ref, _ = cv2.projectPoints(points, *(np.array(want[k], float) for k in ("rvec", "tvec", "matrix", "dist")))
        np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-4)  # px


def test_our_triangulation_matches_aniposelibs():
    cameras = read_calibration(HERE / "zup.toml")
    cams = stack_cameras(cameras, torch.float64)
    uv = torch.tensor(OUT["project_zup"], dtype=torch.float64)  # (V, N, 2) distorted pixels
    P = torch.stack([c.projection_matrix() for c in cameras])
    # converged undistortion: the true points
    X, valid = triangulate(undistort_points(uv, cams["K"], cams["dist"], iterations=50), P)  # (N, 3)
    assert bool(valid.all())
    np.testing.assert_allclose(X.numpy(), np.array(OUT["points_zup"]), atol=1e-3)
    # aniposelib undistorts with OpenCV's default five fixed-point steps, unguarded: the same here
    # gives its triangulation (its points sit up to ~30 mm off where the lenses distort most)
    five = undistort_points(uv, cams["K"], cams["dist"], iterations=5, guard=False)
    X5, _ = triangulate(five, P, normalize=False)
    np.testing.assert_allclose(X5.numpy(), np.array(OUT["triangulate_zup"]), atol=0.05)


def test_camera0_world_warns_and_aligns_back_to_the_z_up_rig():
    zup, cam0 = read_calibration(HERE / "zup.toml"), read_calibration(HERE / "cam0.toml")
    assert tilt_warning(zup, "zup.toml") is None and tilt_degrees(zup) < 1e-6
    warning = tilt_warning(cam0, "cam0.toml")
    assert warning is not None and warning.startswith("cam0.toml:")
    aligned, _ = align_cameras(cam0)
    a = np.stack([c.position for c in zup])
    b = np.stack([c.position for c in aligned])
    a0, b0 = a - a.mean(0), b - b.mean(0)
    u, _, vt = np.linalg.svd(b0[:, :2].T @ a0[:, :2])
    b0[:, :2] = b0[:, :2] @ (u @ vt)  # the yaw about z that aniposelib's camera 0 frame left
    assert np.linalg.norm(a0 - b0, axis=1).max() < 1.0
