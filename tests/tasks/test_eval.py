"""mvgformer-eval / -suite on a checkpoint written by training; checkpoint errors."""

from __future__ import annotations

import csv
import json

import pytest
import torch

from mvgformer.tasks.checkpoint import CheckpointError, CheckpointMismatchError, load_checkpoint

from .conftest import EVAL_TINY, TINY, compose_cfg, read_metrics, run_cli


def _eval(tmp_path, ckpt, *overrides, app="eval"):
    from mvgformer.tasks import eval as eval_task
    from mvgformer.tasks import suite as suite_task

    out = tmp_path / app
    cfg = compose_cfg(app, [f"ckpt={ckpt}", *EVAL_TINY, *overrides], out)
    metrics = (suite_task if app == "suite" else eval_task).run(cfg)
    return out, metrics


def test_eval_of_a_trained_checkpoint_equals_the_training_test(trained_run, tmp_path):
    out, metrics = _eval(tmp_path, trained_run / "checkpoints" / "best.ckpt")
    trained = read_metrics(trained_run)
    assert trained["test/CMU0/mpjpe"] is not None and trained["test/CMU0/recall500"] > 0
    for key in ("test/CMU0/ap25", "test/CMU0/ap100", "test/CMU0/mpjpe", "test/CMU0/recall500", "test/CMU0/map"):
        assert metrics[key] == pytest.approx(trained[key], rel=1e-5, abs=1e-6), key
    assert json.loads((out / "metrics.json").read_text()).keys() == metrics.keys()
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [r["set"] for r in rows] == ["CMU0"] and rows[0]["views"] == "5" and rows[0]["data"] == "synthetic"
    assert "| CMU0 | synthetic | 5 |" in (out / "results.md").read_text()


def test_eval_with_viz_writes_pictures_of_every_view_the_3d_poses_and_the_refinement(trained_run, tmp_path):
    out, _ = _eval(tmp_path, trained_run / "checkpoints" / "best.ckpt", "viz=true", "viz_frames=1")
    pictures = sorted(p.name for p in (out / "viz").glob("*.png"))
    assert pictures == ["CMU0_0000_3d.png", "CMU0_0000_refinement.png", "CMU0_0000_views.png"]
    import cv2

    views = cv2.imread(str(out / "viz" / "CMU0_0000_views.png"))
    assert views.shape[0] >= 2 * 72 * 2 and views.shape[1] >= 3 * 128 * 2  # 5 views in a 3-column grid, x2


def test_the_suite_covers_the_paper_tables(trained_run, tmp_path):
    out, metrics = _eval(tmp_path, trained_run / "checkpoints" / "best.ckpt", "sources.frames=1", app="suite")
    sets = {
        "CMU0",
        "CMU0ex3",
        "CMU0ex4",
        "CMU0ex6",
        "CMU0ex7",
        "CMU1",
        "CMU2",
        "CMU3",
        "CMU4",
        "shelf",
        "campus",
        "user_rig",
    }
    assert {k.split("/")[1] for k in metrics} == sets
    assert "test/shelf/pcp" in metrics and "test/campus/pcp" in metrics
    text = (out / "suite.md").read_text()
    for title in ("Table 1 analog", "number of views", "camera arrangements", "Shelf, Campus", "A rig of your own"):
        assert title in text
    rows = {r["set"]: r for r in csv.DictReader((out / "results.csv").open())}
    assert rows["CMU0ex3"]["views"] == "3" and rows["CMU4"]["views"] == "10" and rows["campus"]["views"] == "3"
    assert rows["user_rig"]["views"] == "5"


def test_eval_cli_needs_nothing_but_the_checkpoint(trained_run, tmp_path):
    logs = tmp_path / "logs"
    result = run_cli(
        "eval",
        [
            f"ckpt={trained_run / 'checkpoints' / 'best.ckpt'}",
            "sources.frames=2",
            f"paths.log_dir={logs}",
            "trainer.enable_progress_bar=false",
        ],
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "| CMU0 | synthetic | 5 |" in result.stdout
    assert list((logs / "eval" / "runs").glob("*/metrics.json"))


def test_a_checkpoint_that_does_not_fit_the_requested_model_lists_the_keys(trained_run, tmp_path):
    with pytest.raises(CheckpointMismatchError) as info:
        _eval(tmp_path, trained_run / "checkpoints" / "best.ckpt", "model=mvgformer", "model.net.num_layers=3")
    text = str(info.value)
    assert "net.layers.2." in text and "does not fit" in text
    assert any(k.startswith("net.layers.2.") for k in info.value.missing)
    assert any("query_embed" in k for k, _, _ in info.value.shapes)  # 100 queries vs 16


def test_resuming_training_from_a_checkpoint_of_another_model_fails_with_the_keys(trained_run, tmp_path):
    from mvgformer.tasks.train import train

    cfg = compose_cfg(
        "train",
        TINY + ["model.net.d_model=32", f"ckpt_path={trained_run / 'checkpoints' / 'last.ckpt'}"],
        tmp_path / "run",
    )
    with pytest.raises(CheckpointMismatchError, match="keys with another shape"):
        train(cfg)


def test_corrupt_truncated_and_foreign_files_give_clear_errors(trained_run, tmp_path):
    good = (trained_run / "checkpoints" / "best.ckpt").read_bytes()
    truncated = tmp_path / "truncated.ckpt"
    truncated.write_bytes(good[: len(good) // 2])
    garbage = tmp_path / "garbage.ckpt"
    garbage.write_bytes(b"not a checkpoint at all" * 10)
    empty = tmp_path / "empty.ckpt"
    empty.write_bytes(b"")
    for path in (truncated, garbage, empty):
        with pytest.raises(CheckpointError, match=str(path.name)):
            load_checkpoint(path)
    pickled = tmp_path / "pickled.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"net": object()}}, pickled)
    with pytest.raises(CheckpointError, match="pickled Python objects"):
        load_checkpoint(pickled)
    foreign = tmp_path / "foreign.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(1)}}, foreign)
    with pytest.raises(CheckpointError, match="no model config"):
        load_checkpoint(foreign)
    with pytest.raises(FileNotFoundError, match="checkpoint not found"):
        load_checkpoint(tmp_path / "missing.ckpt")


def test_eval_cli_reports_a_corrupt_checkpoint(tmp_path):
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(b"\x00" * 100)
    result = run_cli("eval", [f"ckpt={bad}", f"paths.log_dir={tmp_path / 'logs'}"], cwd=tmp_path)
    assert result.returncode != 0
    assert "not a readable checkpoint" in result.stderr


def test_suite_sets_carry_their_own_space_by_default_or_the_training_space(trained_run, tmp_path):
    from mvgformer.data.datamodule import build_dataset
    from mvgformer.tasks.eval import build_suite_sets, training_space

    ckpt = load_checkpoint(trained_run / "checkpoints" / "best.ckpt")
    rig, space = training_space(ckpt)
    assert rig == "panoptic" and space == {"center": [0.0, 0.0, 800.0], "size": [3600.0, 3600.0, 2000.0]}
    cfg = compose_cfg("suite", ["ckpt=x"], tmp_path / "run")
    own = build_suite_sets(cfg.suite, cfg.sources, (rig, space))
    # the training rig's sets get the training space as given (the training run's test frames)
    assert all(own[k]["space"] == space for k in own if k.startswith("CMU"))
    assert all("space" not in s for k, s in own.items() if not k.startswith("CMU"))
    # Campus: its people stand on the lawn x 0..4 m, y 3..7 m: the grid spans it grown by 0.3 m
    campus = build_dataset({**own["campus"], "num_frames": 1}, {"input_size": [64, 48]}, "campus")[0]
    assert campus["space_center"].tolist() == [2000.0, 5000.0, 800.0]
    assert campus["space_size"].tolist() == [4600.0, 4600.0, 2000.0]
    cmu1 = build_dataset({**own["CMU1"], "num_frames": 1}, {"input_size": [64, 48]}, "CMU1")[0]
    assert cmu1["space_size"].tolist() == [3600.0, 3600.0, 2000.0]
    # a checkpoint trained on random rigs (no training rig): every set its own space
    anyrig = build_suite_sets(cfg.suite, cfg.sources, (None, None))
    assert all("space" not in s for s in anyrig.values())
    # sources.space=training: the checkpoint's training-space size around each rig's people
    cfg = compose_cfg("suite", ["ckpt=x", "sources.space=training"], tmp_path / "run2")
    sets = build_suite_sets(cfg.suite, cfg.sources, (rig, space))
    assert sets["CMU1"]["space"] == space
    assert sets["shelf"]["space"] == {"center": [500.0, 0.0, 800.0], "size": [3600.0, 3600.0, 2000.0]}
    assert sets["campus"]["space"]["center"] == [2000.0, 5000.0, 800.0]
    published = build_suite_sets(cfg.suite, cfg.sources, ("panoptic", None))  # trained on the rigs' own spaces
    assert all("space" not in s for s in published.values())
    cfg = compose_cfg("suite", ["ckpt=x", "sources.space=nonsense"], tmp_path / "run3")
    with pytest.raises(ValueError, match="sources.space"):
        build_suite_sets(cfg.suite, cfg.sources, (rig, space))


def test_a_user_rig_suite_set_runs_from_a_calibration_file_alone(trained_run, tmp_path):
    """Five cameras of the example rig, re-written as EasyMocap files (metres) under new names: the
    suite renders frames through them and tests the checkpoint; the query grid is centred on the
    point closest to the cameras' optical axes."""
    import numpy as np

    from mvgformer.geometry import axes_meeting_point, read_calibration, write_calibration
    from mvgformer.tasks.eval import build_suite_sets, training_space
    from mvgformer.tasks.locations import repo_root

    example = read_calibration(repo_root() / "docs" / "examples" / "user_rig.toml")
    mine = [
        c.__class__(name=f"cam{i}", K=c.K, R=c.R, t=c.t, dist=c.dist, width=c.width, height=c.height)
        for i, c in enumerate(example)
    ]
    folder = write_calibration(mine, tmp_path / "my_calibration", "easymocap")
    ckpt = trained_run / "checkpoints" / "best.ckpt"
    # the tiny run's backbone (100 steps from scratch) gives noise heatmaps, which the default decoder's
    # heatmap-weighted triangulation would follow: its published weights find someone on 2 frames
    learned = "+net_overrides.view_weights=learned"
    out, metrics = _eval(
        tmp_path, ckpt, "suite=user_rig", f"suite.sets.user_rig.rig={folder}", "sources.frames=2", learned
    )
    assert {k.split("/")[1] for k in metrics} == {"user_rig"}
    assert metrics["test/user_rig/recall500"] >= 0 and np.isfinite(metrics["test/user_rig/mpjpe"])
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert rows[0]["set"] == "user_rig" and rows[0]["views"] == "5"
    cfg = compose_cfg("eval", [f"ckpt={ckpt}", "suite=user_rig", f"suite.sets.user_rig.rig={folder}"], tmp_path / "x")
    spec = build_suite_sets(cfg.suite, cfg.sources, training_space(load_checkpoint(ckpt)))["user_rig"]
    assert spec["rig"] == str(folder) and "space" not in spec
    # its own space, from the calibration alone: the floor its cameras see, around their meeting point
    from mvgformer.data.datamodule import build_dataset

    sample = build_dataset({**spec, "num_frames": 1}, {"input_size": [64, 48]}, "user_rig")[0]
    point = axes_meeting_point(mine)
    centre, size = sample["space_center"].numpy(), sample["space_size"].numpy()
    assert np.all(np.abs(point[:2] - centre[:2]) < size[:2] / 2) and centre[2] == 800.0
    spread = np.ptp(np.array([c.position[:2] for c in mine]), axis=0)
    assert np.all(size[:2] >= 2000.0) and np.all(size[:2] <= spread + 600.0)  # inside the cameras, grown 0.3 m
    cfg = compose_cfg(
        "eval",
        [f"ckpt={ckpt}", "suite=user_rig", f"suite.sets.user_rig.rig={folder}", "sources.space=training"],
        tmp_path / "y",
    )
    spec = build_suite_sets(cfg.suite, cfg.sources, training_space(load_checkpoint(ckpt)))["user_rig"]
    assert spec["space"]["center"][:2] == pytest.approx(point[:2].tolist())


def test_eval_time_network_settings_change_the_results_and_bad_ones_are_named(trained_run, tmp_path):
    ckpt = trained_run / "checkpoints" / "best.ckpt"
    _, plain_metrics = _eval(tmp_path / "a", ckpt)
    _, stepped = _eval(tmp_path / "b", ckpt, "final_step=peaks", "+net_overrides.final_step_iterations=3")
    assert stepped["test/CMU0/mpjpe"] != plain_metrics["test/CMU0/mpjpe"]  # the step moved the joints
    assert stepped["test/CMU0/recall500"] > 0
    with pytest.raises(Exception, match="final_step_weights must be one of"):
        _eval(tmp_path / "c", ckpt, "final_step=peaks", "+net_overrides.final_step_weights=mean")


def test_the_tables_label_rendered_and_random_rig_sets_synthetic_and_readers_real():
    # the "data" column of every results table: the any-rig sets were labelled "real" before
    from mvgformer.tasks.eval import results_rows

    specs = {
        "CMU0": {"_target_": "mvgformer.data.SyntheticMultiViewDataset"},
        "anyrig_val": {"_target_": "mvgformer.data.AnyRigDataset", "seed": 2},
        "panoptic": {"_target_": "mvgformer.data.PanopticDataset", "root": "/data/panoptic"},
        "shelf": {"_target_": "mvgformer.data.ShelfCampusDataset"},
    }
    _, rows = results_rows({}, list(specs), ["ap100"], specs)
    assert {r[0]: r[1] for r in rows} == {
        "CMU0": "synthetic",
        "anyrig_val": "synthetic",
        "panoptic": "real",
        "shelf": "real",
    }
