"""The sweep summary tables, built from job directories."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from types import SimpleNamespace

import pytest
from omegaconf import OmegaConf

from mvgformer.tasks.summary import SweepSummary, job_dirs, summarize


def _job(sweep: Path, num: int, overrides, metrics=None, error=None) -> Path:
    job = sweep / str(num)
    (job / ".hydra").mkdir(parents=True)
    OmegaConf.save(OmegaConf.create(list(overrides)), job / ".hydra" / "overrides.yaml")
    if metrics is not None:
        (job / "metrics.json").write_text(json.dumps(metrics))
    if error is not None:
        (job / "error.json").write_text(json.dumps({"error": error}))
    return job


def test_one_row_per_job_in_job_order_with_overrides_metrics_and_failures(tmp_path):
    for n in (0, 1, 2, 10):
        ok = n != 1
        _job(
            tmp_path,
            n,
            ["debug=tiny", f"model.net.num_queries={16 * (n + 1)}"],
            metrics={"objective": 0.1 * n, "test/CMU0/ap25": 0.2 * n, "test/CMU0/mpjpe": 50.0 - n, "time/fit_s": 3.0}
            if ok
            else None,
            error=None if ok else "ValueError: bad",
        )
    _job(tmp_path, 3, ["debug=tiny", "model.net.num_queries=64"])  # died without a trace
    assert [d.name for d in job_dirs(tmp_path)] == ["0", "1", "2", "3", "10"]
    summarize(tmp_path)
    rows = list(csv.DictReader((tmp_path / "summary.csv").open()))
    assert [r["job"] for r in rows] == ["0", "1", "2", "3", "10"]
    assert [r["status"] for r in rows] == ["ok", "failed", "ok", "no metrics", "ok"]
    assert rows[1]["error"] == "ValueError: bad" and rows[1]["objective"] == ""
    assert float(rows[2]["test/CMU0/ap25"]) == 0.4 and rows[2]["model.net.num_queries"] == "48"
    assert "time/fit_s" in rows[0]  # the CSV has every metric
    md = (tmp_path / "summary.md").read_text()
    assert "5 jobs, 3 ok" in md and "Common overrides: debug=tiny" in md
    assert "| job | status | model.net.num_queries | objective | test/CMU0/ap25 | test/CMU0/mpjpe |" in md
    assert "time/fit_s" not in md and "failed: ValueError: bad" in md


def test_the_callback_records_a_job_that_raised_and_its_return_value(tmp_path):
    sweep = tmp_path / "sweep"
    failed = _job(sweep, 0, ["a=1"])
    done = _job(sweep, 1, ["a=2"], metrics={"test/CMU0/ap25": 0.5})
    callback = SweepSummary()

    def config(job):
        return OmegaConf.create(
            {"hydra": {"mode": "MULTIRUN", "runtime": {"output_dir": str(job)}, "sweep": {"dir": str(sweep)}}}
        )

    callback.on_job_end(
        config(failed), SimpleNamespace(status=SimpleNamespace(name="FAILED"), _return_value=RuntimeError("boom"))
    )
    callback.on_job_end(config(done), SimpleNamespace(status=SimpleNamespace(name="COMPLETED"), _return_value=0.25))
    callback.on_multirun_end(config(done))
    rows = list(csv.DictReader((sweep / "summary.csv").open()))
    assert rows[0]["status"] == "failed" and rows[0]["error"] == "RuntimeError: boom"
    assert rows[1]["status"] == "ok" and float(rows[1]["objective"]) == 0.25


def test_single_runs_are_left_alone(tmp_path):
    job = _job(tmp_path, 0, ["a=1"])
    SweepSummary().on_job_end(
        OmegaConf.create(
            {"hydra": {"mode": "RUN", "runtime": {"output_dir": str(job)}, "sweep": {"dir": str(tmp_path)}}}
        ),
        SimpleNamespace(status=SimpleNamespace(name="COMPLETED"), _return_value=1.0),
    )
    assert not (tmp_path / "summary.csv").exists()


def test_views_chart_plots_each_checkpoint_against_the_number_of_cameras(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from mvgformer.tasks import compare

    results = {
        "a": {"test/CMU0ex3/ap25": 0.1, "test/CMU0/ap25": 0.5, "test/CMU0ex7/ap25": 0.7},
        "b": {"test/CMU0ex3/ap25": 0.2, "test/CMU0/ap25": 0.3},
    }
    seen = {}
    real_plot = plt.Axes.plot

    def spy(ax, x, y, **kw):
        seen[kw["label"]] = (list(x), list(y))
        return real_plot(ax, x, y, **kw)

    plt.Axes.plot = spy
    try:
        path = compare.views_chart(results, [("CMU0", 5), ("CMU0ex7", 7), ("CMU0ex3", 3)], "ap25", tmp_path / "v.png")
    finally:
        plt.Axes.plot = real_plot
    assert path.stat().st_size > 1000
    assert seen["a"] == ([3, 5, 7], [0.1, 0.5, 0.7])
    assert seen["b"][0] == [3, 5, 7] and seen["b"][1][:2] == [0.2, 0.3] and seen["b"][1][2] != seen["b"][1][2]  # NaN


def test_jobs_that_differ_only_in_seed_are_aggregated(tmp_path):
    """A three-seed, two-value sweep: mean, sample std and count per group, re-computed here
    from the jobs' own metrics.json with numpy."""
    import numpy as np

    values = {}
    n = 0
    for q in (16, 32):
        for seed in (0, 1, 2):
            m = {
                "objective": 100.0 - q + 3 * seed,
                "test/CMU0/ap100": 0.01 * q + 0.05 * seed**2,
                "test/CMU0/mpjpe": 90.0 + seed,
            }
            _job(tmp_path, n, ["debug=tiny", f"model.net.num_queries={q}", f"seed={seed}"], metrics=m)
            values.setdefault(q, []).append(m)
            n += 1
    _job(tmp_path, n, ["debug=tiny", "model.net.num_queries=32", "seed=3"], error="RuntimeError: boom")
    summarize(tmp_path)
    rows = list(csv.DictReader((tmp_path / "summary.csv").open()))
    jobs = [r for r in rows if not r["job"].startswith("group")]
    assert len(jobs) == 7 and [r["group"] for r in jobs] == ["0", "0", "0", "1", "1", "1", "1"]
    for g, q in enumerate((16, 32)):
        stats = {r["status"]: r for r in rows if r["job"] == f"group {g}"}
        assert stats["mean"]["model.net.num_queries"] == str(q) and stats["mean"]["seed"] == ""
        for key in ("objective", "test/CMU0/ap100", "test/CMU0/mpjpe"):
            column = np.array([m[key] for m in values[q]])
            assert float(stats["mean"][key]) == pytest.approx(column.mean())
            assert float(stats["std"][key]) == pytest.approx(column.std(ddof=1))
            assert int(float(stats["n"][key])) == 3  # the failed fourth seed is not counted
    md = (tmp_path / "summary.md").read_text()
    assert "## Over seeds" in md and "| group | model.net.num_queries | n | objective |" in md


def test_compare_merges_runs_that_differ_only_in_seed(tmp_path):
    import numpy as np

    from mvgformer.tasks.compare import bar_chart, group_over_seeds

    checkpoints = [
        (f"{i}: lr={lr} seed={s}", tmp_path / str(i))
        for i, (lr, s) in enumerate([(1, 0), (1, 1), (2, 0), (2, 1), (2, 2)])
    ]
    results = {
        label: {"test/CMU0/ap100": 0.1 * i, "test/CMU0/mpjpe": 80.0 + i * i} for i, (label, _) in enumerate(checkpoints)
    }
    means, stds, counts = group_over_seeds(results, checkpoints)
    assert counts == {"lr=1": 2, "lr=2": 3}
    for key, idx in (("lr=1", [0, 1]), ("lr=2", [2, 3, 4])):
        for metric in ("test/CMU0/ap100", "test/CMU0/mpjpe"):
            column = np.array([results[checkpoints[i][0]][metric] for i in idx])
            assert means[key][metric] == pytest.approx(column.mean())
            assert stds[key][metric] == pytest.approx(column.std(ddof=1))
    assert bar_chart(means, ["CMU0"], "ap100", tmp_path / "bars.png", errors=stds).is_file()


def _record(job: Path, overrides) -> None:
    """The job's start record (what a sweep writes when the job starts)."""
    (job / "job.json").write_text(json.dumps({"overrides": list(overrides)}))


def test_rows_are_each_jobs_own_overrides_from_its_start_record(tmp_path):
    """A later launch rewrote job 0's .hydra/overrides.yaml (what Hydra does before any task
    runs); the row still shows the overrides job 0 ran with, from job.json. resume= is how a
    job was run, not what it is: no column, and it does not split the seed groups."""
    job0 = _job(tmp_path, 0, ["seed=5", "lr=2", "resume=true"], metrics={"objective": 1.0})
    _record(job0, ["seed=0", "lr=1"])
    job1 = _job(tmp_path, 1, ["seed=1", "lr=1", "resume=true"], metrics={"objective": 3.0})
    _record(job1, ["seed=1", "lr=1"])
    _record(_job(tmp_path, 2, ["seed=2", "lr=1"], metrics={"objective": 8.0}), ["seed=2", "lr=1"])
    scratch = tmp_path / ".skipped" / "0"  # a skipped launch's Hydra files: not a job
    (scratch / ".hydra").mkdir(parents=True)
    OmegaConf.save(OmegaConf.create(["seed=0", "lr=1"]), scratch / ".hydra" / "overrides.yaml")
    summarize(tmp_path)
    rows = list(csv.DictReader((tmp_path / "summary.csv").open()))
    jobs = [r for r in rows if not r["job"].startswith("group")]
    assert [(r["job"], r["seed"], r["lr"]) for r in jobs] == [("0", "0", "1"), ("1", "1", "1"), ("2", "2", "1")]
    assert "resume" not in rows[0]
    (mean,) = [r for r in rows if r["job"] == "group 0" and r["status"] == "mean"]
    assert float(mean["objective"]) == pytest.approx((1.0 + 3.0 + 8.0) / 3) and len(rows) == 3 + 3


def test_the_callback_writes_nothing_into_another_jobs_directory(tmp_path):
    """on_job_end of a launch whose directory is recorded with other overrides (refused) or is a
    skipped launch's scratch directory leaves every job file as it was; its own job gets its record."""
    import hashlib

    sweep = tmp_path / "sweep"
    other = _job(sweep, 0, ["seed=0"], metrics={"objective": 2.0})
    _record(other, ["seed=0"])
    (other / "job_return.json").write_text(json.dumps({"status": "COMPLETED", "return_value": 2.0}))
    scratch = sweep / ".skipped" / "0"
    scratch.mkdir(parents=True)
    own = _job(sweep, 1, ["seed=1"])
    _record(own, ["seed=1"])

    def digest():
        return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(other.rglob("*")) if p.is_file()}

    def config(job, overrides):
        return OmegaConf.create(
            {
                "hydra": {
                    "mode": "MULTIRUN",
                    "runtime": {"output_dir": str(job)},
                    "sweep": {"dir": str(sweep)},
                    "overrides": {"task": list(overrides)},
                }
            }
        )

    before = digest()
    callback = SweepSummary()
    failed = SimpleNamespace(status=SimpleNamespace(name="FAILED"), _return_value=RuntimeError("refused"))
    callback.on_job_end(config(other, ["seed=0", "lr=9"]), failed)
    callback.on_job_end(
        config(scratch, ["seed=0"]), SimpleNamespace(status=SimpleNamespace(name="COMPLETED"), _return_value=2.0)
    )
    assert digest() == before and sorted(p.name for p in scratch.iterdir()) == []
    callback.on_job_end(
        config(own, ["seed=1", "resume=true"]),
        SimpleNamespace(status=SimpleNamespace(name="COMPLETED"), _return_value=0.5),
    )
    assert json.loads((own / "job_return.json").read_text())["return_value"] == 0.5
    rows = list(csv.DictReader((sweep / "summary.csv").open()))
    assert [(r["job"], r["status"], r["objective"]) for r in rows if not r["job"].startswith("group")] == [
        ("0", "ok", "2.0"),
        ("1", "ok", "0.5"),
    ]


def test_compare_labels_come_from_what_defines_each_job_not_from_resume(tmp_path):
    import json

    from mvgformer.tasks.compare import make_labels

    runs = []
    for job, overrides in enumerate((["seed=0", "resume=true"], ["seed=1"])):
        run = tmp_path / str(job)
        (run / ".hydra").mkdir(parents=True)
        (run / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
        runs.append(run / "checkpoints" / "best.ckpt")
    # a sweep job's start record defines it, whatever Hydra wrote into .hydra afterwards
    (tmp_path / "1" / "job.json").write_text(json.dumps({"overrides": ["seed=2"]}))
    assert make_labels(runs) == ["0: seed=0", "1: seed=2"]  # not "resume=true seed=0", nor seed=1
