"""The rig-randomized dataset: unseen cameras that see their space, people inside it, varying
views, random world yaw and origin, frames deterministic in (seed, index) alone whatever the
batch size or process count, room seeds that never collide, and batching by view count.

Projections are checked with OpenCV's ``projectPoints`` (an independent implementation), the
capture-space rule against hand-computed boxes, camera poses with numpy."""

from __future__ import annotations

import dataclasses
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


def _axis(cam):
    """The optical axis in world coordinates: the camera's +z, R^T (0, 0, 1)."""
    return cam.R.T @ np.array([0.0, 0.0, 1.0])


def _same_camera(a, b, mm=100.0, deg=2.0):
    """Whether ``a`` stands where ``b`` stands (centre within ``mm``) looking the same way (``deg``)."""
    cos = float(_axis(a) @ _axis(b))
    return np.linalg.norm(a.position - b.position) < mm and cos > math.cos(math.radians(deg))


def _moved(cam, dx_mm=0.0, yaw_deg=0.0, pitch_deg=0.0):
    """``cam`` moved by ``dx_mm`` along world x, turned by ``yaw_deg`` about the world vertical
    and ``pitch_deg`` about its own x axis, around its centre."""
    a, b = math.radians(yaw_deg), math.radians(pitch_deg)
    yaw = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
    pitch = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(b), -math.sin(b)], [0.0, math.sin(b), math.cos(b)]])
    R = pitch @ cam.R @ yaw.T
    return dataclasses.replace(cam, R=R, t=-R @ (cam.position + np.array([dx_mm, 0.0, 0.0])))


def test_no_camera_is_one_of_a_packaged_rig(frames):
    packaged = [c for name in available_rigs() for c in load_rig(name).cameras]
    assert len(packaged) == 31 + 5 + 3
    for frame in frames:
        for cam in frame.cameras:
            assert not any(_same_camera(cam, p) for p in packaged), cam.name
    # the criterion catches a copy of a packaged camera, even a slightly moved and turned one
    assert all(_same_camera(_moved(p, 40.0, 0.5, 0.5), p) for p in packaged)
    assert not any(_same_camera(_moved(p, 1000.0), p) for p in packaged)


def test_a_camera_that_duplicates_an_excluded_one_is_drawn_again():
    from mvgformer.data.synthetic.anyrig import packaged_twin, sample_anyrig

    packaged = {f"{n}/{c.name}": c for n in available_rigs() for c in load_rig(n).cameras}
    for name, cam in packaged.items():  # the generator's default exclusion: every packaged camera
        assert packaged_twin(_moved(cam, 40.0, 0.5)) == name
        assert packaged_twin(_moved(cam, 1000.0)) is None and packaged_twin(_moved(cam, yaw_deg=10.0)) is None
    # a rig drawn with its own first draw excluded: every camera is drawn again, away from it
    first, _ = sample_anyrig(np.random.default_rng(11), 6)
    again, _ = sample_anyrig(np.random.default_rng(11), 6, exclude=first.cameras)
    for cam in again.cameras:
        assert not any(_same_camera(cam, f) for f in first.cameras), cam.name
    same, _ = sample_anyrig(np.random.default_rng(11), 6)  # the exclusion is all that changed
    assert all(np.allclose(a.R, b.R) and np.allclose(a.t, b.t) for a, b in zip(first.cameras, same.cameras))


def _people_volume(frame):
    """(7 x 7 x 3, 3) points where the people are: their floor area at 0, 0.9 and 1.8 m."""
    x0, x1, y0, y1 = frame.area.bounds
    gx, gy, gz = np.meshgrid(np.linspace(x0, x1, 7), np.linspace(y0, y1, 7), [0.0, 900.0, 1800.0])
    return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], 1)


def _coverage(cam, frame):
    """(fraction of the people volume inside the image, the area centre's offset from the image
    centre in half-widths / half-heights, the larger of the two; 9 behind the camera)."""
    w, h = cam.image_size
    uv, depth = _project(cam, _people_volume(frame))
    inside = (depth > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    x0, x1, y0, y1 = frame.area.bounds
    c, d = _project(cam, np.array([[(x0 + x1) / 2, (y0 + y1) / 2, 900.0]]))
    offset = max(abs(c[0, 0] - w / 2) / (w / 2), abs(c[0, 1] - h / 2) / (h / 2)) if d[0] > 0 else 9.0
    return float(inside.mean()), float(offset)


def _sees_the_space(cam, frame) -> bool:
    """The people area's centre in the central half of the image and >= 2/3 of the volume inside."""
    seen, offset = _coverage(cam, frame)
    return offset < 0.5 and seen >= 2 / 3


def test_every_camera_sees_the_capture_space(frames):
    # measured on 1913 cameras of seed 3: seen >= 0.71 (median 0.99), offset <= 0.33
    seen = []
    for frame in frames:
        for cam in frame.cameras:
            assert _sees_the_space(cam, frame), (cam.name, _coverage(cam, frame))
            seen.append(_coverage(cam, frame)[0])
    assert np.median(seen) >= 0.95 and np.mean(np.array(seen) >= 0.9) >= 0.8
    # a camera pointed wrongly fails: turned 30 deg sideways, or 20 deg up or down
    for turn in ({"yaw_deg": 30.0}, {"pitch_deg": 20.0}, {"pitch_deg": -20.0}):
        failed = [not _sees_the_space(_moved(cam, **turn), f) for f in frames for cam in f.cameras]
        assert np.mean(failed) > 0.75, (turn, np.mean(failed))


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


def _fov_deg(cam):
    """Horizontal field of view from the intrinsics, 2 atan(W / 2 fx), degrees."""
    return math.degrees(2.0 * math.atan(0.5 * cam.image_size[0] / cam.K[0, 0]))


def test_distance_range_places_the_cameras_that_many_half_diagonals_away():
    ds = AnyRigDataset(num_frames=50, seed=3, distance_range=(1.5, 1.5))
    for i in range(10):
        frame = ds.frame(i)
        centre, size = np.asarray(frame.space.center), np.asarray(frame.space.size)
        half_diag = 0.5 * math.hypot(size[0], size[1])
        for cam in frame.cameras:
            position = -cam.R.T @ cam.t  # camera centre, numpy from R and t
            assert math.hypot(*(position[:2] - centre[:2])) == pytest.approx(1.5 * half_diag, rel=1e-6)


def test_fov_range_scales_the_field_of_view_of_the_same_cameras():
    # the same draws (seed, index) with fov_range (0.5, 0.5) and (1, 1): the cameras stand at the
    # same places looking at the same targets, so an unclipped field of view halves
    narrow, wide = (AnyRigDataset(num_frames=50, seed=3, fov_range=(f, f)) for f in (0.5, 1.0))
    ratios = []
    for i in range(10):
        for a, b in zip(narrow.frame(i).cameras, wide.frame(i).cameras):
            np.testing.assert_allclose(a.position, b.position, atol=1e-6)
            fa, fb = _fov_deg(a), _fov_deg(b)
            assert 35.0 - 1e-6 <= fa <= fb <= 100.0 + 1e-6
            if 35.0 + 1e-3 < fa and fb < 100.0 - 1e-3:
                ratios.append(fa / fb)
    assert len(ratios) > 20 and np.allclose(ratios, 0.5, rtol=1e-6)


def test_closer_tighter_framing_shows_people_larger():
    # a 1.7 m segment at the people area's centre, projected with OpenCV: the default any-rig
    # framing against the real-rig framing (conf/data/synthetic_anyrig.yaml's comment)
    def heights(ds):
        out = []
        for i in range(20):
            frame = ds.frame(i)
            x, y = np.asarray(frame.space.center)[:2]
            for cam in frame.cameras:
                uv, depth = _project(cam, np.array([[x, y, 0.0], [x, y, 1700.0]]))
                scale = min(320.0 / cam.image_size[0], 192.0 / cam.image_size[1])
                if (depth > 0).all():
                    out.append(np.linalg.norm(uv[0] - uv[1]) * scale)
        return np.median(out)

    default = heights(AnyRigDataset(num_frames=50, seed=3))
    framed = heights(
        AnyRigDataset(num_frames=50, seed=3, space_range=(3000, 6000), distance_range=(1.0, 1.9), fov_range=(0.5, 1.0))
    )
    print(f"median person height, network px: default framing {default:.0f}, real-rig framing {framed:.0f}")
    assert framed > 1.8 * default, (default, framed)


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


def test_mixed_view_counts_are_refused():
    ds = AnyRigDataset(num_frames=64, seed=2, input_size=(96, 64))
    counts = [ds.num_views(i) for i in range(64)]
    assert len(set(counts)) > 1
    mixed = next(i for i in range(63) if counts[i] != counts[i + 1])
    with pytest.raises(ValueError, match="views"):
        collate_samples([ds[mixed], ds[mixed + 1]])


# two rooms: the room textures are the slow part of a first frame
ANYRIG_SPEC = {
    "_target_": "mvgformer.data.AnyRigDataset",
    "num_frames": 8,
    "seed": 1,
    "rooms": 2,
    "input_size": [64, 40],
}


def _served(loader):
    """{frame index: (views, K, t, poses_3d)} of every frame a loader serves (batches of one count)."""
    out = {}
    for batch in loader:
        assert batch["images"].shape[1] == batch["K"].shape[1]
        for b, index in enumerate(batch["frame_index"].tolist()):
            out[index] = (batch["images"].shape[1], batch["K"][b], batch["t"][b], batch["poses_3d"][b])
    return out


def _same_frames(a, b):
    assert a.keys() == b.keys()
    for i in a:
        assert a[i][0] == b[i][0], (i, a[i][0], b[i][0])
        assert torch.allclose(a[i][1], b[i][1]) and torch.allclose(a[i][2], b[i][2]), i
        p, q = a[i][3], b[i][3]
        n = min(len(p), len(q))  # person padding differs with the batch
        assert torch.allclose(p[:n], q[:n]) and not p[n:].any() and not q[n:].any(), i


def test_a_frame_depends_on_seed_and_index_alone_not_on_the_batch_size():
    # seed 1, index 1 had 10 views with views_block=1 and 5 with views_block=4
    ds = AnyRigDataset(**{k: v for k, v in ANYRIG_SPEC.items() if k != "_target_"})
    direct = {i: (len(ds.frame(i).cameras), ds[i]["K"], ds[i]["t"], ds[i]["poses_3d"]) for i in range(8)}
    for batch_size in (1, 2, 4):
        dm = MultiViewDataModule(train=ANYRIG_SPEC, batch_size=batch_size, num_workers=0, shuffle=False)
        dm.setup("fit")
        _same_frames(direct, _served(dm.train_dataloader()))


def test_a_frame_depends_on_seed_and_index_alone_not_on_the_process_count():
    from lightning.fabric.utilities.data import _replace_dunder_methods
    from lightning.pytorch.utilities.data import _update_dataloader
    from torch.utils.data import BatchSampler, DataLoader
    from torch.utils.data.distributed import DistributedSampler

    single = MultiViewDataModule(train=ANYRIG_SPEC, batch_size=2, num_workers=0)
    single.setup("fit")
    alone = _served(single.train_dataloader())
    dm = MultiViewDataModule(train=ANYRIG_SPEC, batch_size=2, num_workers=0)
    dm.setup("fit")
    with _replace_dunder_methods(DataLoader, "dataset"), _replace_dunder_methods(BatchSampler):
        loader = dm.train_dataloader()  # as the trainer requests it
    shares = []
    for rank in range(2):  # what Lightning's DDP makes of the loader on each of two processes
        sampler = DistributedSampler(dm.train_set, num_replicas=2, rank=rank, shuffle=True, seed=0)
        shares.append(_served(_update_dataloader(loader, sampler)))
    assert set(shares[0]) | set(shares[1]) == set(range(8))
    for share in shares:
        _same_frames({i: alone[i] for i in share}, share)


def test_evaluation_with_batches_of_two_runs_on_any_rig_frames():
    import lightning as L

    from mvgformer.tasks.checkpoint import build_module, load_checkpoint

    spec = {**ANYRIG_SPEC, "num_frames": 6, "seed": 0, "input_size": [160, 96]}
    dm = MultiViewDataModule(eval_sets={"anyrig": spec}, eval_batch_size=2, num_workers=0)
    dm.setup("test")
    counts = [dm.eval_datasets["anyrig"].num_views(i) for i in range(6)]
    assert counts == [6, 5, 7, 4, 6, 5]  # frames 0 and 1 together would mix counts
    served = [b["frame_index"].tolist() for b in dm.test_dataloader()[0]]
    assert served == [[0, 4], [1, 5], [2], [3]]  # grouped by count, in order of first frame
    module = build_module(load_checkpoint("packaged"), ["anyrig"], where="packaged")
    trainer = L.Trainer(accelerator="cpu", logger=False, enable_progress_bar=False, enable_model_summary=False)
    metrics = trainer.test(module, datamodule=dm, verbose=False)[0]
    assert 0.0 <= metrics["test/anyrig/recall500"] <= 1.0


def test_room_seeds_of_different_dataset_seeds_never_collide():
    rooms = 2000  # above 1000 the old 10^7 + 1000 seed + k shared rooms between seeds (7 expected here)
    sets = {s: AnyRigDataset(num_frames=120, seed=s, rooms=rooms) for s in (0, 1, 2)}
    used = {s: {ds.frame(i).seed for i in range(120)} for s, ds in sets.items()}
    assert all(len(u) > 110 for u in used.values())  # ~ 120 distinct rooms each
    assert not used[0] & used[1] and not used[0] & used[2] and not used[1] & used[2]
    from mvgformer.data.synthetic.anyrig import room_seed

    every = [room_seed(s, k) for s in range(4) for k in range(rooms)]
    assert len(set(every)) == len(every) and min(every) > 10**9  # one-to-one, above the evaluation seeds
    assert room_seed(3, 2**32 - 1) < room_seed(4, 0) < 2**63


def test_bad_options_name_the_field():
    with pytest.raises(ValueError, match="views_range"):
        AnyRigDataset(views_range=(0, 4))
    with pytest.raises(ValueError, match="space_range"):
        AnyRigDataset(space_range=(5000, 3000))
    with pytest.raises(ValueError, match="distance_range"):
        AnyRigDataset(distance_range=(1.5, 1.0))
    with pytest.raises(ValueError, match="fov_range"):
        AnyRigDataset(fov_range=(0.0, 1.0))
    with pytest.raises(ValueError, match="scene.area"):
        AnyRigDataset(scene={"area": [0, 1, 0, 1]})
    with pytest.raises(ValueError, match="unknown option"):
        AnyRigDataset(scene={"max_poeple": 3})
    with pytest.raises(ValueError, match="rooms"):
        AnyRigDataset(rooms=2**32 + 1)
    with pytest.raises(ValueError, match="seed"):
        AnyRigDataset(seed=-1)
