"""The packaged pre-trained MVGFormer: one small file that loads by name with weights_only in
eval, suite, compare and predict, complete metadata, a clear error for a model it does not fit,
and float16 storage that reproduces the float32 weights to float16 precision."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from mvgformer.locations import conf_dir
from mvgformer.tasks.checkpoint import CheckpointMismatchError, build_module, load_checkpoint
from mvgformer.tasks.packaged import (
    packaged_metadata,
    packaged_metadata_path,
    packaged_model_path,
    resolve_checkpoint_path,
    restore_precision,
    slim_checkpoint,
)

from .conftest import EVAL_TINY, compose_cfg, one_thread
from .test_predict import FRAMES, SEQ, footage  # noqa: F401 (the footage fixture)

SUITE_SETS = set(OmegaConf.load(conf_dir() / "suite" / "generalization.yaml").sets)  # CMU0 ... user_rig


def test_the_packaged_file_is_small_and_loads_by_name_with_weights_only():
    path = packaged_model_path()
    assert path.is_file() and path.stat().st_size <= 5 * 1024 * 1024
    raw = torch.load(path, map_location="cpu", weights_only=True)
    assert raw["mvgformer"]["storage_dtype"] == "float16"
    assert all(v.dtype != torch.float32 for v in raw["state_dict"].values())
    assert "optimizer_states" not in raw and "loops" not in raw
    ckpt = load_checkpoint("packaged")
    assert resolve_checkpoint_path("packaged") == path
    assert all(v.dtype == torch.float32 for v in ckpt["state_dict"].values() if v.is_floating_point())
    # the decoder was trained on random rigs, none of a packaged rig
    assert ckpt["mvgformer"]["run_config"]["data"]["train"]["_target_"] == "mvgformer.data.AnyRigDataset"


def test_the_metadata_is_complete():
    meta = packaged_metadata()
    assert meta["file"] == packaged_model_path().name
    assert re.fullmatch(r"[0-9a-f]{40}", meta["commit"])
    assert meta["command"].startswith("mvgformer-train ") and "experiment=anyrig" in meta["command"]
    assert meta["frames"] == meta["config"]["data"]["train"]["num_frames"] > 0
    assert meta["fit_wall_s"] > 0 and meta["frames_seen"] > 0 and meta["cpu"]
    metrics = meta["suite"]["metrics"]
    assert set(metrics) == SUITE_SETS and meta["suite"]["frames_per_set"] >= 50
    for name, row in metrics.items():
        assert {"ap25", "ap100", "ap150", "map", "mpjpe", "recall500"} <= set(row), name
        assert 0.0 <= row["ap100"] <= 1.0
    assert "pcp" in metrics["shelf"] and "pcp" in metrics["campus"]
    assert meta["config"] == load_checkpoint("packaged")["mvgformer"]["run_config"]


def test_float16_storage_keeps_the_weights_to_float16_precision(trained_run, tmp_path):
    ckpt = load_checkpoint(trained_run / "checkpoints" / "best.ckpt")
    slim = slim_checkpoint(ckpt)
    torch.save(slim, tmp_path / "slim.ckpt")
    back = load_checkpoint(tmp_path / "slim.ckpt")
    for key, value in ckpt["state_dict"].items():
        if value.is_floating_point():
            assert back["state_dict"][key].dtype == value.dtype
            # float16 has an 11-bit significand: relative error <= 2^-11 (plus subnormals near 0)
            assert torch.allclose(back["state_dict"][key], value, rtol=2**-11, atol=1e-7), key
    assert restore_precision(dict(ckpt))["state_dict"] is ckpt["state_dict"]  # float32: untouched


def test_eval_and_suite_take_ckpt_packaged(tmp_path):
    from mvgformer.tasks import eval as eval_task

    cfg = compose_cfg("eval", ["ckpt=packaged", *EVAL_TINY, "sources.frames=2"], tmp_path / "eval")
    with one_thread():
        metrics = eval_task.run(cfg)
    assert 0.0 <= metrics["test/CMU0/recall500"] <= 1.0
    assert "packaged" in (tmp_path / "eval" / "results.md").read_text()


def test_compare_labels_the_packaged_model(tmp_path):
    from mvgformer.tasks.compare import find_checkpoints

    cfg = compose_cfg("compare", ["ckpts=[packaged]"], tmp_path / "compare")
    assert find_checkpoints(cfg) == [("packaged", packaged_model_path().resolve())]


def test_predict_takes_ckpt_packaged(footage, tmp_path):  # noqa: F811
    from mvgformer.tasks import predict as task

    seq = footage / SEQ
    cfg = compose_cfg(
        "predict",
        [
            "ckpt=packaged",
            "progress_bar=false",
            f"input={seq / 'hdImgs'}",
            f"calibration={seq / f'calibration_{SEQ}.json'}",
        ],
        tmp_path / "predict",
    )
    with one_thread():
        task.run(cfg)
    npz = np.load(tmp_path / "predict" / "poses.npz")
    assert npz["poses"].shape[0] == FRAMES and npz["poses"].shape[2:] == (15, 4)
    written = json.loads((tmp_path / "predict" / "poses.json").read_text())
    assert written["checkpoint"] == "packaged"


def test_ckpt_packaged_with_a_model_config_it_does_not_fit_is_a_clear_error():
    ckpt = load_checkpoint("packaged")
    net = dict(ckpt["hyper_parameters"]["net"], d_model=32)
    with pytest.raises(CheckpointMismatchError, match="does not fit the requested model config") as err:
        build_module(ckpt, ["x"], net=net, where="packaged")
    assert str(err.value).startswith("packaged:") and "keys with another shape" in str(err.value)


# ----------------------------------------------------------------------------- packaging
def _package_model():
    """benchmarks/package_model.py as a module (it imports benchmarks/machine.py as ``machine``)."""
    import importlib.util
    import sys

    from mvgformer.tasks.locations import repo_root

    bench = repo_root() / "benchmarks"
    if str(bench) not in sys.path:
        sys.path.insert(0, str(bench))
    spec = importlib.util.spec_from_file_location("package_model", bench / "package_model.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def run_and_suite(trained_run, tmp_path_factory):
    """A copy of the tiny run with its .hydra record (the overrides it was composed with), and
    an mvgformer-suite run (subprocess, one set of one frame) of its best.ckpt."""
    import shutil

    import yaml

    from .conftest import TINY, run_cli

    base = tmp_path_factory.mktemp("packaging")
    run = base / "run"
    shutil.copytree(trained_run, run)
    (run / ".hydra").mkdir(exist_ok=True)
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([*TINY, "trainer.max_epochs=2"]))
    suite = base / "suite"
    result = run_cli(
        "suite",
        [
            f"ckpt={run / 'checkpoints' / 'best.ckpt'}",
            "suite=in_domain",
            "sources.frames=1",
            "trainer.enable_progress_bar=false",
            f"hydra.run.dir={suite}",
        ],
        cwd=base,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return run, suite


def _old_pair(folder):
    """A packaged pair to be replaced (or kept), as bytes."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "mvgformer_anyrig.ckpt").write_bytes(b"old checkpoint")
    (folder / "mvgformer_anyrig.json").write_text('{"old": true}\n')
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_packaging_writes_the_pair_with_the_training_commit_and_the_frames_the_suite_ran(run_and_suite, tmp_path):
    import hashlib

    from mvgformer.tasks.packaged import restore_precision

    run, suite = run_and_suite
    pm = _package_model()
    _old_pair(tmp_path / "out")
    meta = pm.package(run, out_dir=tmp_path / "out", frames=50, metrics_file=suite / "metrics.json")
    trained_at = torch.load(run / "checkpoints" / "best.ckpt", weights_only=True)["mvgformer"]["commit"]
    assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", trained_at)  # recorded by training, when it started
    written = json.loads((tmp_path / "out" / "mvgformer_anyrig.json").read_text())
    assert written == json.loads(json.dumps(meta)) and written["commit"] == trained_at
    assert written["suite"]["frames_per_set"] == 1  # what the suite ran, not --frames 50
    assert written["checkpoint_step"] == torch.load(run / "checkpoints" / "best.ckpt", weights_only=True)["global_step"]
    assert written["suite"]["name"] == "in_domain" and set(written["suite"]["metrics"]) == {"CMU0"}
    assert 0.0 <= written["suite"]["metrics"]["CMU0"]["recall500"] <= 1.0
    # the CPU with its vector flags (each flag present or '-flag')
    assert re.search(r", \d+ CPUs, -?avx2 -?avx512f ", written["cpu"]), written["cpu"]
    ckpt_file = tmp_path / "out" / "mvgformer_anyrig.ckpt"
    assert written["sha256"] == hashlib.sha256(ckpt_file.read_bytes()).hexdigest()
    packed = restore_precision(torch.load(ckpt_file, weights_only=True))
    best = load_checkpoint(run / "checkpoints" / "best.ckpt")
    for key, value in packed["state_dict"].items():
        if value.is_floating_point():
            assert torch.allclose(value, best["state_dict"][key], rtol=2**-10, atol=1e-6), key
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["mvgformer_anyrig.ckpt", "mvgformer_anyrig.json"]


def test_the_packaged_checkpoints_frames_come_from_its_own_validation_row(run_and_suite, tmp_path):
    """A best checkpoint from the middle of a run: its frames are those of the learning-curve row
    at its step, not the run's total (hand-written curve)."""
    run, suite = run_and_suite
    step = torch.load(run / "checkpoints" / "best.ckpt", weights_only=True)["global_step"]
    curve = run / "learning_curve.csv"
    before = curve.read_bytes() if curve.is_file() else None
    curve.write_text(
        "frames,step,elapsed_s,val_s\n"
        f"{2 * step},{step},10.0,1.0\n"  # two frames per step (batch 2)
        f"{4 * step + 8},{2 * step + 4},25.5,1.0\n"
    )
    try:
        meta = _package_model().package(run, out_dir=tmp_path / "out", frames=50, metrics_file=suite / "metrics.json")
    finally:
        curve.write_bytes(before) if before is not None else curve.unlink()
    assert meta["checkpoint_step"] == step and meta["checkpoint_frames"] == 2 * step
    assert meta["frames_seen"] == 4 * step + 8 and meta["fit_wall_s"] == 25.5


def test_a_fine_tuned_runs_package_names_its_source_checkpoint_and_its_frames(run_and_suite, tmp_path):
    """A run started from init_ckpt: the metadata names the source checkpoint with its commit,
    step and the frames of its own run's curve row at that step (hand-written curve); a run from
    scratch has no such entry."""
    import shutil

    run, _ = run_and_suite
    pm = _package_model()
    src = tmp_path / "source"
    (src / "checkpoints").mkdir(parents=True)
    shutil.copy(run / "checkpoints" / "best.ckpt", src / "checkpoints" / "best.ckpt")
    source = torch.load(src / "checkpoints" / "best.ckpt", weights_only=True)
    step = source["global_step"]
    (src / "learning_curve.csv").write_text(f"frames,step,elapsed_s,val_s\n{3 * step},{step},9.0,1.0\n")
    got = pm.initialized_from({"init_ckpt": str(src / "checkpoints" / "best.ckpt")})["initialized_from"]
    assert got == {
        "checkpoint": str(src / "checkpoints" / "best.ckpt"),
        "commit": source["mvgformer"]["commit"],
        "step": step,
        "frames": 3 * step,
    }
    assert pm.initialized_from({"init_ckpt": None}) == {} and pm.initialized_from({}) == {}


def test_a_fine_tune_of_a_fine_tune_records_the_whole_lineage(run_and_suite, tmp_path):
    """The packaged model of 2026-12-20 (fourth session) is a fine-tune of a fine-tune: the
    metadata follows init_ckpt back through each source checkpoint's stored config to the run
    from scratch, with each source's command from its run's Hydra record (hand-built chain)."""
    import shutil

    import yaml

    run, _ = run_and_suite
    pm = _package_model()
    first, second = tmp_path / "scratch_run", tmp_path / "finetune_run"
    (first / "checkpoints").mkdir(parents=True)
    shutil.copy(run / "checkpoints" / "best.ckpt", first / "checkpoints" / "best.ckpt")
    ckpt = torch.load(first / "checkpoints" / "best.ckpt", weights_only=True)
    step = ckpt["global_step"]
    (first / "learning_curve.csv").write_text(f"frames,step,elapsed_s,val_s\n{5 * step},{step},9.0,1.0\n")
    assert not ckpt["mvgformer"]["run_config"].get("init_ckpt")  # the fixture trained from scratch
    ckpt["mvgformer"]["run_config"]["init_ckpt"] = str(first / "checkpoints" / "best.ckpt")
    ckpt["mvgformer"]["commit"] = "c0ffee"
    (second / "checkpoints").mkdir(parents=True)
    torch.save(ckpt, second / "checkpoints" / "best.ckpt")
    (second / "learning_curve.csv").write_text(f"frames,step,elapsed_s,val_s\n{7 * step},{step},9.0,1.0\n")
    (second / ".hydra").mkdir()
    (second / ".hydra" / "overrides.yaml").write_text(
        yaml.safe_dump([f"init_ckpt={first}/checkpoints/best.ckpt", "seed=6", "hydra.run.dir=x"])
    )
    got = pm.initialized_from({"init_ckpt": str(second / "checkpoints" / "best.ckpt")})["initialized_from"]
    assert got == {
        "checkpoint": str(second / "checkpoints" / "best.ckpt"),
        "commit": "c0ffee",
        "step": step,
        "frames": 7 * step,
        "command": f"mvgformer-train init_ckpt={first}/checkpoints/best.ckpt seed=6",
        "initialized_from": {
            "checkpoint": str(first / "checkpoints" / "best.ckpt"),
            "commit": torch.load(run / "checkpoints" / "best.ckpt", weights_only=True)["mvgformer"]["commit"],
            "step": step,
            "frames": 5 * step,
        },
    }


def test_a_fine_tune_of_the_packaged_model_records_its_lineage_from_the_metadata():
    """init_ckpt=packaged: the source is the packaged file of the time, named by its sha256, with
    the lineage its metadata records (read here from the metadata file itself)."""
    import hashlib

    pm = _package_model()
    meta = json.loads(packaged_metadata_path().read_text())
    got = pm.initialized_from({"init_ckpt": "packaged"})["initialized_from"]
    assert got["checkpoint"] == "packaged"
    assert got["sha256"] == hashlib.sha256(packaged_model_path().read_bytes()).hexdigest() == meta["sha256"]
    assert got["commit"] == meta["commit"] and got["command"] == meta["command"]
    assert got["checkpoint_frames"] == meta["checkpoint_frames"]
    assert got["initialized_from"] == meta["initialized_from"]  # the packaged model's own sources


def test_a_failure_after_the_suite_replaces_nothing(run_and_suite, tmp_path):
    import shutil

    run, suite = run_and_suite
    pm = _package_model()
    before = _old_pair(tmp_path / "out")
    broken = tmp_path / "suite"  # the suite ran, but a set's metrics are missing
    shutil.copytree(suite, broken)
    metrics = {k: v for k, v in json.loads((suite / "metrics.json").read_text()).items() if "/recall500" not in k}
    (broken / "metrics.json").write_text(json.dumps(metrics))
    with pytest.raises(pm.PackagingError, match=r"recall500 for suite sets \['CMU0'\]"):
        pm.package(run, out_dir=tmp_path / "out", metrics_file=broken / "metrics.json")
    with pytest.raises(pm.PackagingError, match=r"not the run's best.ckpt; say how it was chosen \(--selected-by"):
        pm.package(run, checkpoint="last.ckpt", out_dir=tmp_path / "out", metrics_file=suite / "metrics.json")
    with pytest.raises(pm.PackagingError, match="the suite evaluated ckpt=.*best.ckpt, not this run's .*last.ckpt"):
        pm.package(
            run, checkpoint="last.ckpt", out_dir=tmp_path / "out", metrics_file=suite / "metrics.json", selected_by="x"
        )
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == before  # no stage left either


def test_a_failing_suite_replaces_nothing(run_and_suite, tmp_path):
    run, _ = run_and_suite
    pm = _package_model()
    before = _old_pair(tmp_path / "out")
    with pytest.raises(pm.PackagingError, match="the suite failed"):  # mvgformer-suite exits 1 (no such suite)
        pm.package(run, out_dir=tmp_path / "out", frames=1, suite="no_such_suite", suite_dir=tmp_path / "suite")
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == before


def test_a_run_that_records_no_training_commit_needs_one(run_and_suite, tmp_path):
    import shutil

    run, suite = run_and_suite
    pm = _package_model()
    old = tmp_path / "run"
    shutil.copytree(run, old, ignore=shutil.ignore_patterns("last.ckpt"))
    ckpt = torch.load(old / "checkpoints" / "best.ckpt", weights_only=True)
    del ckpt["mvgformer"]["commit"]  # a checkpoint from before training recorded its commit
    torch.save(ckpt, old / "checkpoints" / "best.ckpt")
    before = _old_pair(tmp_path / "out")
    with pytest.raises(pm.PackagingError, match=r"best.ckpt: the checkpoint records no training commit.*--commit"):
        pm.package(old, out_dir=tmp_path / "out", metrics_file=suite / "metrics.json")
    recorded = torch.load(run / "checkpoints" / "best.ckpt", weights_only=True)["mvgformer"]["commit"]
    with pytest.raises(pm.PackagingError, match=f"trained at commit {re.escape(recorded)}"):
        pm.package(run, out_dir=tmp_path / "out", metrics_file=suite / "metrics.json", commit="0" * 40)
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == before


def test_packaging_ships_evaluation_settings_in_the_checkpoint_and_refuses_unknown_ones(run_and_suite, tmp_path):
    run, suite = run_and_suite
    pm = _package_model()
    meta = pm.package(
        run, out_dir=tmp_path / "out", metrics_file=suite / "metrics.json", net_settings=["final_step=peaks"]
    )
    assert meta["evaluation_settings"] == {"final_step": "peaks"}
    packed = torch.load(tmp_path / "out" / "mvgformer_anyrig.ckpt", weights_only=True)
    assert packed["hyper_parameters"]["net"]["final_step"] == "peaks"  # every ckpt=... run uses it
    assert build_module(load_checkpoint(tmp_path / "out" / "mvgformer_anyrig.ckpt"), ["x"]).net.final_step == "peaks"
    before = {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()}
    with pytest.raises(pm.PackagingError, match="no_such_setting"):
        pm.package(
            run, out_dir=tmp_path / "out", metrics_file=suite / "metrics.json", net_settings=["no_such_setting=1"]
        )
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == before
