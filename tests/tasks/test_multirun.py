"""A real multirun (a conf/sweep/ definition plus a command-line sweep): summary.csv / summary.md
with one row per job, a failing job marked while the others run; mvgformer-compare on it."""

from __future__ import annotations

import csv
import json
import math

import pytest

from .conftest import EVAL_TINY, TINY, compose_cfg, run_cli


def test_a_sweep_writes_a_summary_and_survives_a_failing_job(tmp_path):
    logs = tmp_path / "logs"
    result = run_cli(
        "train",
        ["sweep=weight_sharing", "model.net.fusion=mlp,bogus", *TINY, f"paths.log_dir={logs}"],
        cwd=tmp_path,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    sweeps = list((logs / "train" / "multiruns" / "weight_sharing").iterdir())
    assert len(sweeps) == 1
    sweep = sweeps[0]
    rows = list(csv.DictReader((sweep / "summary.csv").open()))
    assert [r["job"] for r in rows] == ["0", "1", "2", "3"]
    by = {(r["model.net.share_layers"].lower(), r["model.net.fusion"]): r for r in rows}
    assert set(by) == {("false", "mlp"), ("false", "bogus"), ("true", "mlp"), ("true", "bogus")}
    for share in ("false", "true"):
        ok, bad = by[(share, "mlp")], by[(share, "bogus")]
        assert ok["status"] == "ok" and not math.isnan(float(ok["objective"]))
        assert float(ok["test/CMU0/mpjpe"]) > 0 and ok["best/val/CMU0/mpjpe"] != ""
        assert bad["status"] == "failed" and "fusion must be one of" in bad["error"] and bad["objective"] == ""
        assert (sweep / bad["job"] / "error.json").is_file()
        assert (sweep / ok["job"] / "checkpoints" / "best.ckpt").is_file()
    md = (sweep / "summary.md").read_text()
    assert "4 jobs, 2 ok" in md and "| model.net.share_layers | model.net.fusion |" in md and "failed:" in md
    assert "debug=tiny" in md.split("Common overrides:")[1].splitlines()[0]  # constant overrides listed once

    # compare every best checkpoint of the multirun side by side
    from mvgformer.tasks.compare import run

    out = tmp_path / "compare"
    flat = run(compose_cfg("compare", [f"multirun={sweep}", *EVAL_TINY], out))
    header = next(csv.reader((out / "comparison.csv").open()))
    assert header[:2] == ["set", "metric"] and len(header) == 4
    assert header[2:] == ["0: share_layers=False", "2: share_layers=True"]
    assert (out / "comparison.png").stat().st_size > 1000 and "| CMU0 | ap25 |" in (out / "comparison.md").read_text()
    assert len([k for k in flat if k.endswith("/test/CMU0/ap25")]) == 2
    # the in_domain suite has one of views_chart_sets (CMU0, 5 cameras): one point per line
    assert sorted(p.name for p in out.glob("comparison_views_*.png")) == [
        "comparison_views_ap100.png",
        "comparison_views_ap25.png",
        "comparison_views_mpjpe.png",
    ]


def test_the_monitored_metric_ranks_two_jobs_whose_results_differ(tmp_path):
    """The best checkpoint is chosen on val MPJPE (lower is better) and the sweeper gets it back:
    two jobs with different learning rates return different objectives, each its best epoch's."""
    logs = tmp_path / "logs"
    result = run_cli(
        "train",
        ["-m", "model.optim.lr=1e-3,4e-3", *TINY, "trainer.max_epochs=2", f"paths.log_dir={logs}"],
        cwd=tmp_path,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (sweep,) = list((logs / "train" / "multiruns" / "adhoc").iterdir())
    rows = list(csv.DictReader((sweep / "summary.csv").open()))
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows)
    objectives = [float(r["objective"]) for r in rows]
    assert objectives[0] != objectives[1]
    for row, objective in zip(rows, objectives):
        assert objective == float(row["best/val/CMU0/mpjpe"])
        epochs = [
            float(r["val/CMU0/mpjpe"])
            for r in csv.DictReader(next((sweep / row["job"] / "csv").rglob("metrics.csv")).open())
            if r.get("val/CMU0/mpjpe")
        ]
        assert len(epochs) == 2 and objective == pytest.approx(min(epochs))  # mode min: the lower epoch


def _hashes(root):
    """sha256 of every file under ``root`` (relative path -> digest)."""
    import hashlib

    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_a_killed_multirun_resumes_skipping_finished_jobs_and_rerunning_failed_ones(tmp_path):
    """Three jobs: job 0 finishes, job 1 fails, job 2 is SIGKILLed mid-run (the sweep dies).
    The same command with resume=true: job 0 is skipped (its directory and checkpoint untouched),
    job 1 runs again and passes, job 2 resumes from its last checkpoint and ends at the full step
    count; the summary has every row."""
    import torch

    logs = tmp_path / "logs"
    killed, may_pass = tmp_path / "killed", tmp_path / "may_pass"
    command = [
        "-m",
        "model.net.n_points=2,3,4",
        *TINY,
        "trainer.max_epochs=2",  # 6 frames: 12 steps, last.ckpt every 2
        f"paths.log_dir={logs}",
        "+callbacks.kill._target_=tests.tasks.helpers.KillOnceAtStep",
        "+callbacks.kill.step=9",
        f"+callbacks.kill.marker={killed}",
        "+callbacks.kill.value=${model.net.n_points}",
        "+callbacks.kill.only=4",
        "+callbacks.fail._target_=tests.tasks.helpers.FailUnlessMarked",
        f"+callbacks.fail.marker={may_pass}",
        "+callbacks.fail.value=${model.net.n_points}",
        "+callbacks.fail.only=3",
    ]
    first = run_cli("train", command, cwd=tmp_path, timeout=900)
    assert first.returncode == -9, first.stderr[-3000:]
    (sweep,) = list((logs / "train" / "multiruns" / "adhoc").iterdir())
    done, failed, interrupted = sweep / "0", sweep / "1", sweep / "2"
    assert (done / "metrics.json").is_file() and (failed / "error.json").is_file()
    assert not (interrupted / "metrics.json").exists()
    step_before = torch.load(interrupted / "checkpoints" / "last.ckpt", weights_only=True)["global_step"]
    assert 0 < step_before < 12
    stamp = _hashes(done)
    may_pass.touch()

    second = run_cli("train", [*command, "resume=true"], cwd=tmp_path, timeout=900)
    assert second.returncode == 0, second.stderr[-3000:]
    assert list((logs / "train" / "multiruns" / "adhoc").iterdir()) == [sweep]  # the same sweep directory
    assert _hashes(done) == stamp  # job 0 skipped: not one of its files written, .hydra/ included
    assert (failed / "metrics.json").is_file() and (failed / "error.previous.json").is_file()
    assert not (failed / "error.json").exists()
    assert "resuming from" in (interrupted / "train.log").read_text()
    assert json.loads((interrupted / "metrics.json").read_text())["train/global_step"] == 12
    rows = list(csv.DictReader((sweep / "summary.csv").open()))
    assert [r["job"] for r in rows] == ["0", "1", "2"] and all(r["status"] == "ok" for r in rows)
