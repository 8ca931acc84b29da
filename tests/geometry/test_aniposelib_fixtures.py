"""Our anipose reader and writer, alignment and triangulation against aniposelib's own files and
outputs (tests/fixtures/aniposelib, written by aniposelib 0.8.0 in a venv of its own with
tests/fixtures/aniposelib/make_fixtures.py; see that script for how to re-run it)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from mvgformer.geometry import read_calibration, stack_cameras, triangulate
from mvgformer.geometry.alignment import align_cameras, tilt_degrees, tilt_warning
from mvgformer.geometry.undistort import undistort_points

HERE = Path(__file__).resolve().parents[1] / "fixtures" / "aniposelib"
OUT = json.loads((HERE / "outputs.json").read_text())


def project(cameras, points):
    return np.stack([c.project(torch.tensor(points, dtype=torch.float64))[0].numpy() for c in cameras])


@pytest.mark.parametrize(
    "name,points,expected", [("zup", "points_zup", "project_zup"), ("cam0", "points_cam0", "project_cam0")]
)
def test_our_reader_projects_as_aniposelib_does(name, points, expected):
    cameras = read_calibration(HERE / f"{name}.toml")
    assert [c.name for c in cameras] == [f"ceiling{k}" for k in range(6)]
    np.testing.assert_allclose(project(cameras, OUT[points]), np.array(OUT[expected]), atol=1e-6)


def test_aniposelib_reads_our_writer_exactly():
    rig = json.loads((HERE / "rig.json").read_text())
    cameras = read_calibration(HERE / "ours.toml")
    assert OUT["ours_names"] == [c["name"] for c in rig["cameras"]] == [c.name for c in cameras]
    np.testing.assert_allclose(np.array(OUT["project_ours"]), project(cameras, OUT["points_zup"]), atol=1e-6)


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
