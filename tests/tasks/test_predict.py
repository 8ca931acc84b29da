"""``mvgformer-predict`` on synthetic footage exported from the engine.

The engine writes frames in the Panoptic layout (``hdImgs/<camera>/<camera>_<frame>.jpg`` and
the calibration); the predictions of ``mvgformer-predict`` on that folder must equal the
checkpoint's predictions on the same frames read by the Panoptic reader (the path of
``mvgformer-eval``), and the metrics computed from them must equal ``mvgformer-eval``'s. The
same footage as MP4s (one starting two frames early, aligned with ``offsets``) and the same
cameras in another calibration format give the same poses; bad inputs give their errors.
"""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
import torch

from mvgformer.data import PanopticDataset
from mvgformer.data.arrangements import load_arrangement
from mvgformer.data.collate import collate_samples
from mvgformer.data.footage import FootageError, open_footage, parse_frames
from mvgformer.data.synthetic.export import export_dataset
from mvgformer.geometry import read_calibration, write_calibration
from mvgformer.metrics import PoseAP
from mvgformer.tasks.checkpoint import build_module, load_checkpoint
from mvgformer.tasks.eval import training_input_size, training_space

from .conftest import compose_cfg, one_thread

CMU0 = list(load_arrangement("CMU0").cameras)
SEQ = "mine"
FRAMES = 3
CROWD_FRAMES = 20


@pytest.fixture(scope="module")
def footage(tmp_path_factory):
    return export_cmu0(tmp_path_factory.mktemp("footage"), FRAMES, max_people=2)


def export_cmu0(root, frames: int, max_people: int):
    """``frames`` synthetic frames (seed 1000) through CMU0 at 256 x 144, in the Panoptic layout."""
    export_dataset(
        "panoptic",
        root,
        num_frames=frames,
        seed=1000,
        cameras=CMU0,
        image_size=(256, 144),
        sequence=SEQ,
        scene={"max_people": max_people},
        progress=False,
    )
    return root


@pytest.fixture(scope="module")
def crowd(tmp_path_factory):
    """20 frames of up to 3 people (43 in all): enough people that a mean error compares two runs
    to within a few percent (over the 5 people of ``footage`` it moved by 15 % with the world's yaw)."""
    return export_cmu0(tmp_path_factory.mktemp("crowd"), CROWD_FRAMES, max_people=3)


@pytest.fixture(scope="module")
def ckpt(trained_run):
    return trained_run / "checkpoints" / "best.ckpt"


def space_of(ckpt):
    _, space = training_space(load_checkpoint(ckpt))
    return space or {"center": [0.0, 0.0, 800.0], "size": [8000.0, 8000.0, 2000.0]}


def space_override(space) -> str:
    c, s = space["center"], space["size"]
    return f"space={{center:[{c[0]},{c[1]},{c[2]}],size:[{s[0]},{s[1]},{s[2]}]}}"


def predict(tmp_path, ckpt, *overrides, name="run"):
    from mvgformer.tasks import predict as task

    out = tmp_path / name
    cfg = compose_cfg("predict", [f"ckpt={ckpt}", "progress_bar=false", *overrides], out)
    with one_thread():
        task.run(cfg)
    return out, np.load(out / "poses.npz")


def reader_predictions(footage, ckpt, space):
    """The checkpoint on the Panoptic reader's samples of the exported frames (mvgformer-eval's path)."""
    raw = load_checkpoint(ckpt)
    ds = PanopticDataset(
        footage,
        sequences=[SEQ],
        interval=1,
        cameras="CMU0",
        input_size=tuple(training_input_size(raw)),
        space=space,
        use_cache=False,
    )
    module = build_module(raw, ["x"]).eval()
    out = []
    with torch.no_grad():
        for i in range(len(ds)):
            batch = collate_samples([ds[i]])
            pred = module.predict_poses(batch)
            keep = pred["pred_valid"][0]
            out.append((batch, pred["pred_poses"][0][keep].numpy(), pred["pred_scores"][0][keep].numpy()))
    return out


def test_predict_on_image_folders_equals_the_reader_path_and_mvgformer_eval(footage, ckpt, tmp_path):
    from mvgformer.tasks import eval as eval_task

    space = space_of(ckpt)
    seq = footage / SEQ
    out, npz = predict(
        tmp_path,
        ckpt,
        f"input={seq / 'hdImgs'}",
        f"calibration={seq / f'calibration_{SEQ}.json'}",
        space_override(space),
    )
    assert not (out / "INCOMPLETE").exists()
    assert npz["poses"].shape[:1] == (FRAMES,) and npz["poses"].shape[2:] == (15, 4)
    assert str(npz["convention"]) == "panoptic15" and list(npz["cameras"]) == CMU0
    assert list(npz["frame_id"]) == [0, 1, 2]
    reference = reader_predictions(footage, ckpt, space)
    assert len(reference) == FRAMES
    metric = PoseAP()
    for f, (batch, poses, scores) in enumerate(reference):
        n = int(npz["valid"][f].sum())
        assert n == len(poses) > 0
        np.testing.assert_allclose(npz["poses"][f, :n, :, :3], poses, atol=1e-3)
        np.testing.assert_allclose(npz["poses"][f, :n, :, 3], np.repeat(scores[:, None], 15, 1), atol=1e-6)
        metric.update(
            torch.from_numpy(npz["poses"][f : f + 1, :, :, :3]).float(),
            torch.from_numpy(npz["poses"][f : f + 1, :, 0, 3]).float(),
            torch.from_numpy(npz["valid"][f : f + 1]),
            batch["poses_3d"],
            batch["joints_vis"],
            batch["person_valid"],
            frame_ids=batch["frame_index"],
        )
    mine = {k: float(v) for k, v in metric.compute().items()}
    doc = json.loads((out / "poses.json").read_text())
    assert doc["units"] == "mm" and len(doc["frames"]) == FRAMES
    first = doc["frames"][0]
    assert first["files"]["00_03"].endswith("00_03_00000000.jpg")
    np.testing.assert_allclose(np.array(first["persons"][0]["joints"]), npz["poses"][0, 0], atol=1e-3)
    # mvgformer-eval on the same frames through the real-Panoptic suite path
    cfg = compose_cfg(
        "eval",
        [
            f"ckpt={ckpt}",
            f"sources.roots.panoptic={footage}",
            f"sources.real.panoptic.sequences=[{SEQ}]",
            "sources.real.panoptic.interval=1",
            "trainer.enable_progress_bar=false",
        ],
        tmp_path / "eval",
    )
    with one_thread():
        metrics = eval_task.run(cfg)
    for key in ("mpjpe", "ap100", "ap150", "recall500", "map"):
        assert metrics[f"test/CMU0/{key}"] == pytest.approx(mine[key], rel=1e-6, abs=1e-6), key


def write_video(path, frames, fps=10.0):
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for im in frames:
        writer.write(im)
    writer.release()


def test_videos_with_an_offset_and_another_calibration_format_give_the_same_poses(footage, ckpt, tmp_path):
    seq = footage / SEQ
    videos, decoded = tmp_path / "videos", tmp_path / "decoded"
    videos.mkdir()
    for v, cam in enumerate(CMU0):
        frames = [cv2.imread(str(seq / "hdImgs" / cam / f"{cam}_{i:08d}.jpg")) for i in range(FRAMES)]
        if v == 1:  # this camera started two frames early
            frames = [np.zeros_like(frames[0]), np.zeros_like(frames[0])] + frames
        write_video(videos / f"{cam}.mp4", frames)
        capture = cv2.VideoCapture(str(videos / f"{cam}.mp4"))
        (decoded / cam).mkdir(parents=True)
        i = 0
        while True:
            ok, im = capture.read()
            if not ok:
                break
            if v != 1 or i >= 2:
                cv2.imwrite(str(decoded / cam / f"{i - (2 if v == 1 else 0):04d}.png"), im)
            i += 1
    emc = write_calibration(read_calibration(seq / f"calibration_{SEQ}.json"), tmp_path / "emc", "easymocap")
    space = space_override(space_of(ckpt))
    _, from_video = predict(
        tmp_path,
        ckpt,
        f"input={videos}",
        f"calibration={emc}",
        space,
        f"offsets={{{CMU0[1]}:2}}",
        "video=true",
        "viz=true",
        "viz_3d=false",
        name="video",
    )
    _, from_pngs = predict(
        tmp_path, ckpt, f"input={decoded}", f"calibration={seq / f'calibration_{SEQ}.json'}", space, name="pngs"
    )
    np.testing.assert_array_equal(from_video["valid"], from_pngs["valid"])
    np.testing.assert_allclose(from_video["poses"], from_pngs["poses"], atol=1e-3)
    out = tmp_path / "video"
    for cam in CMU0:
        capture = cv2.VideoCapture(str(out / "video" / f"{cam}.mp4"))
        assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == FRAMES
        assert (int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)), int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))) == (256, 144)
    assert sorted(p.name for p in (out / "viz").iterdir()) == [f"{i:06d}_views.jpg" for i in range(FRAMES)]
    assert not list((out / "video").glob(".*partial*"))


def test_frame_selection(footage, ckpt, tmp_path):
    seq = footage / SEQ
    _, npz = predict(
        tmp_path,
        ckpt,
        f"input={seq / 'hdImgs'}",
        f"calibration={seq / f'calibration_{SEQ}.json'}",
        "frames='0:3:2'",
        "batch_size=2",
    )
    assert list(npz["frame"]) == [0, 2]
    assert parse_frames("1:", 5) == [1, 2, 3, 4] and parse_frames("::2", 5) == [0, 2, 4] and parse_frames("3", 5) == [3]
    with pytest.raises(FootageError, match="selects no frame"):
        parse_frames("7:9", 5)


# ----------------------------------------------------------------------------- bad input
@pytest.fixture
def copy(footage, tmp_path):
    dst = tmp_path / "imgs"
    shutil.copytree(footage / SEQ / "hdImgs", dst)
    return dst, read_calibration(footage / SEQ / f"calibration_{SEQ}.json")


def test_a_camera_without_footage_and_footage_without_a_camera(copy):
    root, cams = copy
    shutil.rmtree(root / "00_23")
    with pytest.raises(FootageError, match=r"no image folder or video for camera\(s\) 00_23"):
        open_footage(root, cams)
    (root / "00_23").mkdir()
    shutil.copytree(root / "00_03", root / "99_99")
    with pytest.raises(FootageError, match="99_99.* match\\(es\\) no camera of the calibration"):
        open_footage(root, cams)


def test_different_frame_counts_list_every_camera(copy):
    root, cams = copy
    (root / "00_12" / "00_12_00000002.jpg").unlink()
    with pytest.raises(
        FootageError, match=r"different frame counts \(00_03: 3, 00_06: 3, 00_12: 2, 00_13: 3, 00_23: 3"
    ):
        open_footage(root, cams)
    assert open_footage(root, cams, trim=True).num_frames == 2


def test_image_size_and_unreadable_files(copy, tmp_path):
    root, cams = copy
    small = cv2.resize(cv2.imread(str(root / "00_06" / "00_06_00000000.jpg")), (100, 50))
    cv2.imwrite(str(root / "00_06" / "00_06_00000000.jpg"), small)
    with pytest.raises(
        FootageError, match=r"camera '00_06': .*00_06_00000000.jpg is 100x50 but the calibration says 256x144"
    ):
        open_footage(root, cams)
    (tmp_path / "v").mkdir()
    (tmp_path / "v" / "00_03.mp4").write_bytes(b"not a video")
    with pytest.raises(FootageError, match="camera '00_03': cannot open the video"):
        open_footage(tmp_path / "v", cams[:1])


def test_frames_as_an_int_or_a_negative_index_follow_python_index_rules():
    assert parse_frames(3, 5) == [3]  # Hydra passes frames=3 as an int
    assert parse_frames(-1, 5) == [4] and parse_frames("-1", 5) == [4] and parse_frames("-2:", 5) == [3, 4]
    with pytest.raises(FootageError, match="no such frame; the rig has 5"):
        parse_frames(5, 5)
    with pytest.raises(FootageError, match="expected START:STOP:STEP or a frame index"):
        parse_frames("x", 5)


def _numbered_folders(root, names, numbers, extra=None):
    """Two cameras' folders of 8 x 8 PNGs f_<n>.png whose pixel value is n (and an extra file)."""
    for name in names:
        (root / name).mkdir(parents=True)
        for n in numbers:
            cv2.imwrite(str(root / name / f"f_{n}.png"), np.full((8, 8, 3), n, np.uint8))
    if extra:
        cv2.imwrite(str(root / extra[0] / extra[1]), np.full((8, 8, 3), 200, np.uint8))


def _tiny_cams(names):
    from mvgformer.geometry import Camera

    K = np.array([[10.0, 0, 4], [0, 10.0, 4], [0, 0, 1]])
    return [Camera(n, K, np.eye(3), np.array([0, 0, 1000.0]), np.zeros(5), 8, 8) for n in names]


def test_one_unnumbered_file_is_an_error_not_a_silent_reordering(tmp_path):
    cams = _tiny_cams(["A", "B"])
    _numbered_folders(tmp_path / "in", ["A", "B"], range(1, 13), extra=("B", "f_final.png"))
    with pytest.raises(
        FootageError, match=r"camera 'B': .*f_final.png has no frame number of its own, while the files of A"
    ):
        open_footage(tmp_path / "in", cams, trim=True)
    # match=number refuses it too; match=sorted pairs every folder in text order, the same in each
    with pytest.raises(FootageError, match="match=number but .*f_final.png"):
        open_footage(tmp_path / "in", cams, match="number")
    (tmp_path / "in" / "B" / "f_final.png").unlink()
    footage = open_footage(tmp_path / "in", cams)
    for frame in range(footage.num_frames):
        a, b = footage.read(frame)
        assert a[0, 0, 0] == b[0, 0, 0] == footage.frame_ids[frame]  # A/f_n.png with B/f_n.png


def test_frame_id_is_the_first_cameras_own_number_with_offsets_of_either_sign(tmp_path):
    cams = _tiny_cams(["A", "B"])
    _numbered_folders(tmp_path / "in", ["A"], range(10, 16))
    _numbered_folders(tmp_path / "in", ["B"], range(12, 18))
    # B's file n shows A's moment n - 2: rig frame i is A's frame i and B's frame i + 2
    footage = open_footage(tmp_path / "in", cams, offsets={"B": 2})
    assert footage.frame_ids == list(range(10, 16))
    footage = open_footage(tmp_path / "in", cams, offsets={"A": -2})  # the same alignment, from A's side
    assert footage.frame_ids == list(range(10, 16)) and footage.read(0)[1][0, 0, 0] == 12
    # the same with videos (indices): negative offsets are accepted there too
    videos = tmp_path / "videos"
    videos.mkdir()
    write_video(videos / "A.mp4", [np.full((8, 8, 3), 10 * i, np.uint8) for i in range(6)])
    write_video(videos / "B.mp4", [np.full((8, 8, 3), 10 * i, np.uint8) for i in range(8)])
    footage = open_footage(videos, cams, offsets={"A": -2}, trim=True)
    assert footage.frame_ids == [0, 1, 2, 3, 4, 5] and footage.positions[1][:2] == [2, 3]


def test_videos_of_different_frame_rates_are_an_error_unless_allowed(tmp_path):
    cams = _tiny_cams(["A", "B"])
    write_video(tmp_path / "A.mp4", [np.zeros((8, 8, 3), np.uint8)] * 4, fps=25.0)
    write_video(tmp_path / "B.mp4", [np.zeros((8, 8, 3), np.uint8)] * 4, fps=30.0)
    with pytest.raises(FootageError, match=r"different frame rates \(A: 25 fps, B: 30 fps\)"):
        open_footage(tmp_path, cams)
    assert open_footage(tmp_path, cams, mixed_fps=True).num_frames == 4


def test_on_bad_frame_error_stops_there_and_keeps_the_frames_done(copy, ckpt, tmp_path, footage):
    """on_bad_frame=error: the run stops at the unreadable image naming the camera and file, the
    frames before it stay in the journal, and the same command with on_bad_frame=skip continues
    after them (frame 2 skipped and recorded)."""
    from mvgformer.tasks import predict as task

    root, _ = copy
    (root / "00_13" / "00_13_00000002.jpg").write_bytes(b"\xff\xd8 corrupt")
    out = tmp_path / "broken"
    common = [
        f"ckpt={ckpt}",
        f"input={root}",
        "progress_bar=false",
        f"calibration={footage / SEQ / f'calibration_{SEQ}.json'}",
    ]
    cfg = compose_cfg("predict", [*common, "on_bad_frame=error"], out)
    with pytest.raises(SystemExit, match=r"camera '00_13': cannot read the image .*00_13_00000002.jpg"):
        with one_thread():
            task.run(cfg)
    marker = (out / "INCOMPLETE").read_text()
    assert "failed" in marker and "frames.jsonl" in marker
    assert not (out / "poses.npz").exists() and not (out / "poses.json").exists()
    assert [json.loads(line)["frame"] for line in (out / "frames.jsonl").read_text().splitlines()] == [0, 1]
    with one_thread():
        summary = task.run(compose_cfg("predict", [*common, "on_bad_frame=skip"], out))
    assert summary["continued_after"] == 2 and summary["frames_skipped"] == 1
    npz = np.load(out / "poses.npz")
    assert list(npz["frame"]) == [0, 1] and list(npz["skipped_frame"]) == [2]
    assert not (out / "INCOMPLETE").exists()


# ----------------------------------------------------------------------------- long runs
LONG = 10


@pytest.fixture(scope="module")
def long_footage(tmp_path_factory):
    """Ten synthetic frames of CMU0 (Panoptic layout) and their calibration."""
    root = tmp_path_factory.mktemp("long")
    export_dataset(
        "panoptic",
        root,
        num_frames=LONG,
        seed=1001,
        cameras=CMU0,
        image_size=(256, 144),
        sequence=SEQ,
        scene={"max_people": 2},
        progress=False,
    )
    return root / SEQ / "hdImgs", root / SEQ / f"calibration_{SEQ}.json"


@pytest.fixture(scope="module")
def long_reference(long_footage, ckpt, tmp_path_factory):
    """An uninterrupted prediction of the ten intact frames."""
    images, calibration = long_footage
    out, npz = predict(tmp_path_factory.mktemp("long_ref"), ckpt, f"input={images}", f"calibration={calibration}")
    return out, npz


def truncate(path, keep=0.5):
    """Cut the file to ``keep`` of its bytes, as an interrupted copy leaves it."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def test_a_truncated_image_midway_is_skipped_and_recorded_and_the_other_frames_written(
    long_footage, long_reference, ckpt, tmp_path
):
    images, calibration = long_footage
    broken = tmp_path / "imgs"
    shutil.copytree(images, broken)
    bad = broken / "00_13" / "00_13_00000003.jpg"
    truncate(bad)
    # the file is truncated by another library's judgement, and OpenCV alone would decode it silently
    from PIL import Image

    with pytest.raises(OSError, match="truncated"):
        Image.open(bad).load()
    assert cv2.imread(str(bad)) is not None
    out, npz = predict(tmp_path, ckpt, f"input={broken}", f"calibration={calibration}")
    _, ref = long_reference
    good = [f for f in range(LONG) if f != 3]
    assert list(npz["frame"]) == good and list(npz["frame_id"]) == good
    rows = [list(ref["frame"]).index(f) for f in good]
    np.testing.assert_array_equal(npz["valid"], ref["valid"][rows][:, : npz["valid"].shape[1]])
    np.testing.assert_allclose(npz["poses"], ref["poses"][rows][:, : npz["poses"].shape[1]], atol=1e-3)
    # the bad frame: its camera, file and reason in poses.npz, poses.json and summary.json
    assert list(npz["skipped_frame"]) == [3] and list(npz["skipped_camera"]) == ["00_13"]
    assert str(npz["skipped_file"][0]) == str(bad) and "truncated" in str(npz["skipped_reason"][0])
    doc = json.loads((out / "poses.json").read_text())
    assert [f["frame"] for f in doc["frames"]] == good
    assert doc["skipped"] == [
        {
            "frame": 3,
            "frame_id": 3,
            "views": [{"camera": "00_13", "file": str(bad), "reason": str(npz["skipped_reason"][0])}],
        }
    ]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == LONG - 1 and summary["frames_skipped"] == 1
    assert [(r["frame"], r["camera"], r["file"]) for r in summary["skipped"]] == [(3, "00_13", str(bad))]
    assert not (out / "INCOMPLETE").exists()


def _lines(journal):
    """The journal's complete lines (a last line cut off by a kill has no end)."""
    data = journal.read_bytes()
    return [json.loads(line) for line in data[: data.rfind(b"\n") + 1].splitlines()]


def test_a_killed_prediction_started_again_continues_and_writes_each_frame_once(
    long_footage, long_reference, ckpt, tmp_path, monkeypatch
):
    """A real SIGKILL once three frames are written; the same command (Hydra's run directory:
    the unfinished run of this command) continues there, each frame written once, the outputs
    those of an uninterrupted run; other checkpoints, calibrations or inputs are refused and the
    killed run's files are left as they were."""
    import signal
    import subprocess
    import sys
    import time

    from omegaconf import OmegaConf

    from mvgformer.tasks import predict as task

    from .conftest import cli_env

    images, calibration = long_footage
    logs = tmp_path / "logs"
    command = [f"ckpt={ckpt}", f"input={images}", f"calibration={calibration}", f"paths.log_dir={logs}"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "mvgformer.tasks.predict", *command, "progress_bar=false"],
        cwd=tmp_path,
        env=cli_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            journals = list((logs / "predict" / "runs").glob("*/frames.jsonl"))
            if journals and journals[0].read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.002)
        assert proc.poll() is None, "the run ended before three frames were written to frames.jsonl"
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    (run,) = list((logs / "predict" / "runs").iterdir())
    journal = run / "frames.jsonl"
    assert (run / "INCOMPLETE").exists() and not (run / "poses.npz").exists()
    k = journal.read_bytes().count(b"\n")  # complete lines; a line cut off by the kill is not one
    assert 3 <= k < LONG and [line["frame"] for line in _lines(journal)] == list(range(k))
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.suffix != ".log"}

    # another checkpoint, calibration or input in that directory: refused, nothing of it written
    other_calibration = write_calibration(read_calibration(calibration), tmp_path / "other.toml", "anipose")
    other_input = tmp_path / "other_imgs"
    shutil.copytree(images, other_input)
    again = other_input / "00_03" / "00_03_00000009.jpg"  # another take of one image
    cv2.imwrite(str(again), cv2.imread(str(again)), [cv2.IMWRITE_JPEG_QUALITY, 50])
    for change, what in (
        (["ckpt=packaged"], "ckpt: "),
        ([f"calibration={other_calibration}"], "calibration: "),
        ([f"input={other_input}"], "input: "),
        (["frames=0:5"], "frames: "),
    ):
        changed = [c for c in command[:3] if c.split("=")[0] != change[0].split("=")[0]] + change
        cfg = compose_cfg("predict", [*changed, "progress_bar=false"], run)
        with pytest.raises(SystemExit, match=f"holds a prediction of another command .*{what}"):
            task.run(cfg)
        assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.suffix != ".log"} == before

    # the same command: Hydra's run directory is the killed run's; a changed one gets a new one
    monkeypatch.chdir(tmp_path)
    same = compose_cfg("predict", [*command, "progress_bar=false"], tmp_path / "x")  # paths.log_dir: logs
    assert str(same.paths.log_dir) == str(logs) and OmegaConf.select(same, "hydra.run.dir") == str(run)
    while time.strftime("%Y-%m-%d_%H-%M-%S") == run.name:  # a new run's name is the second it starts in:
        time.sleep(0.05)  # on a fast machine the killed run may have started within this second
    other = compose_cfg("predict", [*command, "progress_bar=false", "frames=0:5"], tmp_path / "x")
    assert OmegaConf.select(other, "hydra.run.dir").startswith(str(logs / "predict" / "runs"))
    assert OmegaConf.select(other, "hydra.run.dir") != str(run)
    summary = task.run(compose_cfg("predict", [*command, "progress_bar=false"], run))
    assert summary["continued_after"] == k and summary["frames"] == LONG
    lines = _lines(journal)
    assert [line["frame"] for line in lines] == list(range(LONG))  # each frame once, in order
    npz = np.load(run / "poses.npz")
    _, ref = long_reference
    for key in ("frame", "frame_id", "valid"):
        np.testing.assert_array_equal(npz[key], ref[key])
    np.testing.assert_allclose(npz["poses"], ref["poses"], atol=1e-4)
    ref_doc = json.loads((long_reference[0] / "poses.json").read_text())
    assert json.loads((run / "poses.json").read_text())["frames"] == ref_doc["frames"]
    assert not (run / "INCOMPLETE").exists()


def test_a_cut_off_journal_line_is_dropped_and_a_finished_run_is_not_redone(long_footage, ckpt, tmp_path):
    """The journal after a kill mid-write (a last line without its end): the continued run
    drops it and predicts that frame again; started again once finished, the run does nothing."""
    from mvgformer.tasks import predict as task

    images, calibration = long_footage
    common = [f"ckpt={ckpt}", f"input={images}", f"calibration={calibration}", "progress_bar=false", "frames=0:4"]
    out = tmp_path / "run"
    with one_thread():
        task.run(compose_cfg("predict", common, out))
    journal = out / "frames.jsonl"
    full = journal.read_bytes()
    reference = np.load(out / "poses.npz")
    lines = full.split(b"\n")
    # as a kill leaves it: two complete lines and half of the third, still INCOMPLETE
    journal.write_bytes(lines[0] + b"\n" + lines[1] + b"\n" + lines[2][: len(lines[2]) // 2])
    for name in ("poses.npz", "poses.json", "summary.json"):
        (out / name).unlink()
    (out / "INCOMPLETE").write_text("killed\n")
    with one_thread():
        summary = task.run(compose_cfg("predict", common, out))
    assert summary["continued_after"] == 2
    assert [json.loads(line)["frame"] for line in journal.read_text().splitlines()] == [0, 1, 2, 3]
    npz = np.load(out / "poses.npz")
    np.testing.assert_allclose(npz["poses"], reference["poses"], atol=1e-4)
    stamp = (out / "poses.npz").stat().st_mtime_ns
    with one_thread():
        again = task.run(compose_cfg("predict", common, out))
    assert again == summary and (out / "poses.npz").stat().st_mtime_ns == stamp


def test_video_of_a_continued_run_has_every_frame(long_footage, ckpt, tmp_path):
    """video=true: a run stopped by on_bad_frame=error and continued with skip draws the frames
    done before again; its MP4s equal those of an uninterrupted run with skip (the skipped frame
    shows the views that could be read)."""
    from mvgformer.tasks import predict as task

    images, calibration = long_footage
    broken = tmp_path / "imgs"
    shutil.copytree(images, broken)
    truncate(broken / "00_06" / "00_06_00000004.jpg")
    common = [f"ckpt={ckpt}", f"input={broken}", f"calibration={calibration}", "progress_bar=false", "video=true"]
    with one_thread():
        with pytest.raises(SystemExit, match="00_06_00000004.jpg"):
            task.run(compose_cfg("predict", [*common, "on_bad_frame=error"], tmp_path / "stopped"))
        task.run(compose_cfg("predict", [*common, "on_bad_frame=skip"], tmp_path / "stopped"))
        task.run(compose_cfg("predict", common, tmp_path / "straight"))

    def frames(path):
        capture, out = cv2.VideoCapture(str(path)), []
        while True:
            ok, im = capture.read()
            if not ok:
                return np.stack(out).astype(np.float64)
            out.append(im)

    for cam in CMU0:
        a, b = (
            frames(tmp_path / "stopped" / "video" / f"{cam}.mp4"),
            frames(tmp_path / "straight" / "video" / f"{cam}.mp4"),
        )
        assert len(a) == len(b) == LONG
        assert np.abs(a - b).mean() < 0.5, cam
    # the skipped frame of camera 00_06 is black, the others show their images
    assert frames(tmp_path / "straight" / "video" / "00_06.mp4")[4].mean() < 5.0
    assert frames(tmp_path / "straight" / "video" / "00_03.mp4")[4].mean() > 20.0


def test_the_console_script_reports_a_bad_input_and_exits_1(copy, ckpt, tmp_path, footage):
    from .conftest import run_cli

    root, _ = copy
    shutil.rmtree(root / "00_06")
    proc = run_cli(
        "predict",
        [
            f"ckpt={ckpt}",
            f"input={root}",
            f"calibration={footage / SEQ / f'calibration_{SEQ}.json'}",
            f"hydra.run.dir={tmp_path / 'cli'}",
        ],
        cwd=tmp_path,
    )
    assert proc.returncode == 1
    assert "mvgformer-predict: input" in proc.stderr and "no image folder or video for camera(s) 00_06" in proc.stderr
    assert (tmp_path / "cli" / "INCOMPLETE").is_file() and not (tmp_path / "cli" / "poses.npz").exists()


def test_the_camera_subset_option_composes_and_selects_in_order(footage, tmp_path):
    from mvgformer.tasks.predict import load_inputs

    seq = footage / SEQ
    cfg = compose_cfg(
        "predict",
        [
            "ckpt=x",
            f"input={seq / 'hdImgs'}",
            f"calibration={seq / f'calibration_{SEQ}.json'}",
            f"use_cameras=[{CMU0[2]},{CMU0[0]}]",
        ],
        tmp_path / "subset",
    )
    cameras, footage_ = load_inputs(cfg)
    assert [c.name for c in cameras] == [CMU0[2], CMU0[0]] and len(footage_.read(0)) == 2


def _errors_to_gt(poses, valid, gt_frames):
    """Mean over GT persons of the smallest MPJPE to any predicted person, mm."""
    errors = []
    for f, gt in enumerate(gt_frames):
        pred = poses[f][valid[f]][:, :, :3]
        for person in gt:
            errors.append(min(np.linalg.norm(p - person, axis=-1).mean() for p in pred) if len(pred) else 1e4)
    return float(np.mean(errors))


def test_align_true_predicts_in_the_calibrations_own_tilted_frame(crowd, tmp_path):
    """The footage's z-up calibration rewritten in camera 0's frame (as aniposelib leaves it):
    with align=true the poses come back in camera 0's frame, as accurate as the z-up run."""
    from mvgformer.geometry.alignment import tilt_degrees

    seq = crowd / SEQ
    z_up = read_calibration(seq / f"calibration_{SEQ}.json")
    R0, t0 = z_up[0].R, z_up[0].t
    cam0 = [c.__class__(c.name, c.K, c.R @ R0.T, c.t - c.R @ R0.T @ t0, c.dist, c.width, c.height) for c in z_up]
    assert tilt_degrees(cam0) > 30.0
    tilted = write_calibration(cam0, tmp_path / "cam0.toml", "anipose")
    floor = float((R0 @ np.array([0.0, 0.0, 1.0])) @ t0)  # the floor's height along up in camera 0's frame
    common = ["ckpt=packaged", "progress_bar=false", f"input={seq / 'hdImgs'}"]
    cfg = compose_cfg("predict", [*common, f"calibration={seq / f'calibration_{SEQ}.json'}"], tmp_path / "zup")
    with one_thread():
        from mvgformer.tasks import predict as task

        task.run(cfg)
        cfg = compose_cfg(
            "predict", [*common, f"calibration={tilted}", "align=true", f"align_floor={floor}"], tmp_path / "aligned"
        )
        task.run(cfg)
    a, b = np.load(tmp_path / "zup" / "poses.npz"), np.load(tmp_path / "aligned" / "poses.npz")
    ds = PanopticDataset(crowd, sequences=[SEQ], interval=1, cameras="CMU0", input_size=(256, 144), use_cache=False)
    gt = [ds[i]["poses_3d"][ds[i]["person_valid"]].double().numpy() for i in range(CROWD_FRAMES)]
    gt_cam0 = [g @ R0.T + t0 for g in gt]
    err_zup = _errors_to_gt(a["poses"], a["valid"], gt)
    err_aligned = _errors_to_gt(b["poses"], b["valid"], gt_cam0)
    # measured over these 43 people with the packaged model of the sixth session of 2026-12-24:
    # 73.3 mm aligned against 71.8 mm z-up (1.02x); the model before it 81.2 against 74.7 mm
    # (1.087x), and with the true up instead of the estimate (2.5 deg off) 75.6 mm (1.012x). Over
    # the 5 people of `footage` that model gave 79.0 / 75.3 and the true up 86.3 mm: yaw alone
    # moved one person by 70 mm there. The model before 2026-12-20, seeded only by the
    # axis-aligned query grid, felt camera 0's unrecoverable yaw: 229 against 186 mm
    assert err_zup < 150.0
    print(f"tilted frame: aligned {err_aligned:.1f} mm, z-up {err_zup:.1f} mm")
    assert err_aligned <= 1.1 * err_zup, (err_aligned, err_zup)
    # align_up=people: up refined and the floor found by the people of every other frame (the
    # floor not given); measured 72.5 mm (1.01x the z-up run's) with the packaged model
    people = [*common, f"calibration={tilted}", "align=true", "align_up=people", "align_frames=0:20:2"]
    with one_thread():
        task.run(compose_cfg("predict", people, tmp_path / "people"))
        with pytest.raises(SystemExit, match="align_up=people finds the floor"):
            task.run(compose_cfg("predict", [*people, "align_floor=0"], tmp_path / "both"))
    c = np.load(tmp_path / "people" / "poses.npz")
    err_people = _errors_to_gt(c["poses"], c["valid"], gt_cam0)
    print(f"tilted frame, up from the people: {err_people:.1f} mm")
    assert err_people <= 1.1 * err_zup, (err_people, err_zup)
