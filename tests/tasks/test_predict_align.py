"""``mvgformer-predict align=true`` writes every output in the calibration's own world and records
the alignment; a rig whose cameras do not determine up is refused, asking for ``align_up``.

The reference is a run without alignment on the footage's z-up calibration. The same cameras
written in a y-down world (``X' = M X``, M a quarter turn about x) and predicted with
``align=true align_up=-y`` run the network in exactly that z-up world (the smallest rotation
taking -y to +z is M's inverse), so every output of the second run is the first run's turned by
M, computed here with numpy: the poses, the capture space's centre and its axes, the cameras and
poses of the 3D pictures; and the recorded rotation is M's inverse.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from mvgformer.data.synthetic.export import export_dataset
from mvgformer.geometry import Camera, read_calibration, write_calibration

from .conftest import compose_cfg, one_thread

SEQ = "mine"
M = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # z-up -> y-down: M z = -y


@pytest.fixture(scope="module")
def footage(tmp_path_factory):
    from mvgformer.data.arrangements import load_arrangement

    root = tmp_path_factory.mktemp("footage")
    export_dataset(
        "panoptic",
        root,
        num_frames=2,
        seed=1000,
        cameras=list(load_arrangement("CMU0").cameras),
        image_size=(256, 144),
        sequence=SEQ,
        scene={"max_people": 2},
        progress=False,
    )
    return root / SEQ


def turned(cams, Q: np.ndarray) -> list:
    """The same cameras in the world X' = Q X."""
    return [Camera(c.name, c.K, c.R @ Q.T, c.t, c.dist, c.width, c.height) for c in cams]


def run_predict(out, *overrides):
    from mvgformer.tasks import predict as task

    cfg = compose_cfg("predict", ["ckpt=packaged", "progress_bar=false", *overrides], out)
    with one_thread():
        task.run(cfg)
    return np.load(out / "poses.npz"), json.loads((out / "summary.json").read_text())


def test_align_true_writes_every_output_in_the_calibrations_world(footage, tmp_path, monkeypatch):
    import mvgformer.viz.skeleton3d as skeleton3d

    drawn = []  # what each 3D picture was drawn from (the real plot still runs)
    real = skeleton3d.plot_skeletons_3d

    def spy(**kwargs):
        drawn.append((np.array(kwargs["cameras"]), np.array(kwargs["pred"])))
        return real(**kwargs)

    monkeypatch.setattr(skeleton3d, "plot_skeletons_3d", spy)
    z_up = read_calibration(footage / f"calibration_{SEQ}.json")
    zup_file = write_calibration(z_up, tmp_path / "zup.toml", "anipose")
    ydown_file = write_calibration(turned(z_up, M), tmp_path / "ydown.toml", "anipose")
    common = [f"input={footage / 'hdImgs'}", "space=training", "viz=true"]
    a, summary_a = run_predict(tmp_path / "zup", *common, f"calibration={zup_file}")
    drawn_a, drawn[:] = list(drawn), []
    b, summary_b = run_predict(
        tmp_path / "ydown", *common, f"calibration={ydown_file}", "align=true", "align_up=-y", "align_floor=0"
    )
    assert a["valid"].any() and np.array_equal(a["valid"], b["valid"])
    # the poses, in the calibration's world: the reference's turned by M
    np.testing.assert_allclose(b["poses"][..., :3][b["valid"]], a["poses"][..., :3][a["valid"]] @ M.T, atol=0.5)
    # the capture space: its centre and its axes in the calibration's world, the size unchanged
    np.testing.assert_allclose(b["space_center"], M @ a["space_center"], atol=1e-3)
    np.testing.assert_allclose(b["space_size"], a["space_size"])
    np.testing.assert_allclose(a["space_axes"], np.eye(3))
    np.testing.assert_allclose(b["space_axes"], M.T, atol=1e-9)  # row k: the box's axis k, = M e_k
    # the alignment, recorded: X_aligned = R X + offset with R = M^-1, offset 0 (floor at z = 0)
    assert not bool(a["aligned"]) and bool(b["aligned"])
    np.testing.assert_allclose(b["alignment_rotation"], M.T, atol=1e-9)
    np.testing.assert_allclose(b["alignment_offset"], np.zeros(3), atol=1e-9)
    record = summary_b["alignment"]
    assert summary_a["alignment"] is None and record["up_from"] == "given"
    np.testing.assert_allclose(record["rotation"], M.T, atol=1e-9)
    np.testing.assert_allclose(record["up"], [0.0, -1.0, 0.0])
    np.testing.assert_allclose(summary_b["space"]["center"], M @ a["space_center"], atol=1e-3)
    document = json.loads((tmp_path / "ydown" / "poses.json").read_text())
    assert document["alignment"] == record and document["space"] == summary_b["space"]
    # the 3D pictures: the calibration's camera centres and the poses as written
    assert len(drawn) == len(drawn_a) == len(b["frame"])
    centres_b = np.stack([c.position for c in read_calibration(ydown_file)])
    for f, ((cams_a, pred_a), (cams_b, pred_b)) in enumerate(zip(drawn_a, drawn)):
        np.testing.assert_allclose(cams_b, centres_b, atol=1e-6)
        np.testing.assert_allclose(cams_b, cams_a @ M.T, atol=1e-3)
        np.testing.assert_allclose(pred_b, b["poses"][f][b["valid"][f]][..., :3], atol=0.01)
    assert (tmp_path / "ydown" / "viz" / f"{int(b['frame'][0]):06d}_3d.png").is_file()


def test_align_true_refuses_cameras_that_do_not_determine_up(footage, tmp_path):
    """Cameras of one orientation (parallel): up is only known to lie in a plane; predict asks
    for align_up (naming the calibration file) instead of tilting the world."""
    z_up = read_calibration(footage / f"calibration_{SEQ}.json")
    pair = [Camera(c.name, c.K, z_up[0].R, c.t, c.dist, c.width, c.height) for c in z_up]
    pair_file = write_calibration(pair, tmp_path / "pair.toml", "anipose")
    common = [f"input={footage / 'hdImgs'}", f"calibration={pair_file}", "align=true", "frames=0:1"]
    with pytest.raises(SystemExit) as exc:
        run_predict(tmp_path / "refused", *common)
    message = str(exc.value)
    assert str(pair_file) in message and "align_up=" in message and "do not determine" in message
    assert "uncertain by" in message and "parallel" in message
    _, summary = run_predict(tmp_path / "given", *common, "align_up=+z")  # given: it runs
    assert summary["frames"] == 1 and summary["alignment"]["up_from"] == "given"
