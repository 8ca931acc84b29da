"""The rig-randomized dataset: unseen cameras that see their space, people inside it, varying
views, random world yaw and origin, determinism, and batching by view count.

Projections are checked with OpenCV's ``projectPoints`` (an independent implementation), the
capture-space rule against hand-computed boxes."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch

from mvgformer.data import AnyRigDataset, MultiViewDataModule, collate_samples
from mvgformer.data.synthetic import people_space
from mvgformer.geometry import available_rigs, load_rig

N = 40  # rigs drawn per test (no rendering unless needed)


@pytest.fixture(scope="module")
def dataset():
    return AnyRigDataset(num_frames=1000, seed=3, input_size=(128, 72), scene={"max_people": 4})


@pytest.fixture(scope="module")
def frames(dataset):
    return [dataset.frame(i) for i in range(N)]


def _project(cam, points):
    rvec, _ = cv2.Rodrigues(cam.R)
    uv, _ = cv2.projectPoints(points.reshape(-1, 1, 3), rvec, cam.t.reshape(3, 1), cam.K, cam.dist)
    depth = (points @ cam.R.T + cam.t)[:, 2]
    return uv.reshape(-1, 2), depth


def test_no_camera_is_one_of_a_packaged_rig(frames):
    packaged = [c for name in available_rigs() for c in load_rig(name).cameras]
    centres = np.array([c.position for c in packaged])
    for frame in frames:
        for cam in frame.cameras:
            assert np.linalg.norm(centres - cam.position, axis=1).min() > 50.0
            assert not any(np.allclose(cam.K, p.K) and np.allclose(cam.R, p.R, atol=1e-3) for p in packaged)


def test_every_camera_sees_the_capture_space(frames):
    for frame in frames:
        (cx, cy, _), (sx, sy, _) = frame.space.center, frame.space.size
        gx, gy = np.meshgrid(np.linspace(cx - sx / 2, cx + sx / 2, 9), np.linspace(cy - sy / 2, cy + sy / 2, 9))
        floor = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 1000.0)], 1)
        for cam in frame.cameras:
            uv, depth = _project(cam, np.array([[cx, cy, 1000.0]]))
            w, h = cam.image_size
            assert depth[0] > 0 and 0 <= uv[0, 0] < w and 0 <= uv[0, 1] < h, (frame.rig.name, cam.name)
            uv, depth = _project(cam, floor)
            inside = (depth > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
            assert inside.mean() >= 0.5, (cam.name, inside.mean())


def test_spaces_are_3_to_12_m_and_people_stand_inside(dataset, frames):
    sizes = np.array([f.space.size[:2] for f in frames])
    assert sizes.min() >= 3000.0 and sizes.max() <= 12000.0
    assert sizes.max() > 9000.0 and sizes.min() < 5000.0  # the range is used
    for i in range(6):
        s = dataset[i]
        roots = s["poses_3d"][s["person_valid"]][:, 2, :2]  # mid-hip (P, 2)
        lo = s["space_center"][:2] - s["space_size"][:2] / 2 + 300.0
        hi = s["space_center"][:2] + s["space_size"][:2] / 2 - 300.0
        assert len(roots) >= 1 and bool(((roots >= lo) & (roots <= hi)).all())


def test_views_per_sample_lie_in_range_and_vary(dataset):
    counts = [dataset.num_views(i) for i in range(200)]
    assert min(counts) >= 3 and max(counts) <= 10
    assert len(set(counts)) >= 6
    assert all(len(dataset.frame(i).cameras) == counts[i] for i in range(10))


def test_world_yaw_and_origin_are_random(frames):
    centres = np.array([f.space.center[:2] for f in frames])
    assert centres.std(0).min() > 1500.0  # the space lies anywhere within 5 m of the origin
    # the direction from the space centre to the first camera: spread over the whole circle
    angles = np.array([math.atan2(*(f.cameras[0].position[:2] - np.array(f.space.center[:2]))[::-1]) for f in frames])
    resultant = abs(np.exp(1j * angles).mean())
    assert resultant < 0.35
    assert np.histogram(angles, bins=4, range=(-math.pi, math.pi))[0].min() >= 3


def test_same_seed_and_index_give_the_same_sample():
    a = AnyRigDataset(num_frames=10, seed=5, input_size=(96, 64))
    b = AnyRigDataset(num_frames=10, seed=5, input_size=(96, 64))
    sa, sb = a[7], b[7]
    for key in ("images", "K", "R", "t", "dist", "poses_3d", "space_center", "space_size"):
        assert torch.equal(sa[key], sb[key]), key
    assert not torch.equal(a[6]["K"][0], sa["K"][0])
    c = AnyRigDataset(num_frames=10, seed=6, input_size=(96, 64))
    assert not np.allclose(c.frame(7).cameras[0].t, a.frame(7).cameras[0].t)


def test_the_sample_space_is_the_people_space_of_its_area(frames):
    for frame in frames[:5]:
        x0, x1, y0, y1 = frame.area.bounds
        expected = people_space((x0, x1, y0, y1))
        assert np.allclose(expected.center, frame.space.center) and np.allclose(expected.size, frame.space.size)
        assert np.allclose(frame.space.size[:2], (x1 - x0 + 600.0, y1 - y0 + 600.0))
        assert frame.space.center[2] == 800.0 and frame.space.size[2] == 2000.0


def test_view_counts_are_grouped_per_block_and_mixed_batches_refused():
    ds = AnyRigDataset(num_frames=64, seed=2, input_size=(96, 64), views_block=4)
    counts = [ds.num_views(i) for i in range(64)]
    assert all(len(set(counts[b : b + 4])) == 1 for b in range(0, 64, 4))
    assert len(set(counts)) > 1
    mixed = next(i for i in range(63) if counts[i] != counts[i + 1])
    with pytest.raises(ValueError, match="views"):
        collate_samples([ds[mixed], ds[mixed + 1]])


def test_the_datamodule_serves_one_view_count_per_batch():
    dm = MultiViewDataModule(
        train={"_target_": "mvgformer.data.AnyRigDataset", "num_frames": 12, "seed": 4, "input_size": [96, 64]},
        batch_size=3,
        num_workers=0,
    )
    dm.setup("fit")
    views = [batch["images"].shape[1] for batch in dm.train_dataloader()]
    assert len(views) == 4 and dm.train_set.views_block == 3
    assert [dm.train_set.num_views(3 * k) for k in range(4)] == views


def test_bad_options_name_the_field():
    with pytest.raises(ValueError, match="views_range"):
        AnyRigDataset(views_range=(0, 4))
    with pytest.raises(ValueError, match="space_range"):
        AnyRigDataset(space_range=(5000, 3000))
    with pytest.raises(ValueError, match="scene.area"):
        AnyRigDataset(scene={"area": [0, 1, 0, 1]})
    with pytest.raises(ValueError, match="unknown option"):
        AnyRigDataset(scene={"max_poeple": 3})
