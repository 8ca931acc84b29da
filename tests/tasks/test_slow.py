"""Longer end-to-end checks (``pytest -m slow``): debug=tiny as the checks run it, DDP jobs in a
multirun, and the submitit launcher locally."""

from __future__ import annotations

import csv
import importlib.util

import pytest

from .conftest import TINY, read_metrics, run_cli, single_run_dir

pytestmark = pytest.mark.slow


def test_debug_tiny_runs_end_to_end_with_real_metrics(tmp_path):
    logs = tmp_path / "logs"
    result = run_cli(
        "train",
        ["debug=tiny", f"paths.log_dir={logs}", "trainer.enable_progress_bar=false"],
        cwd=tmp_path,
        timeout=1200,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = read_metrics(single_run_dir(logs))
    assert metrics["train/epochs"] == 3 and metrics["train/global_step"] == 3 * 192
    assert metrics["test/CMU0/recall500"] is not None and metrics["time/total_s"] < 600


def test_ddp_jobs_of_a_multirun_each_keep_one_directory(tmp_path):
    logs = tmp_path / "logs"
    result = run_cli(
        "train",
        ["-m", *TINY, "trainer=ddp_cpu", "model.net.num_layers=1,2", f"paths.log_dir={logs}"],
        cwd=tmp_path,
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert not (logs / "train" / "runs").exists()
    (sweep,) = (logs / "train" / "multiruns" / "adhoc").iterdir()
    rows = list(csv.DictReader((sweep / "summary.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert sorted(p.name for p in sweep.iterdir() if p.is_dir() and not p.name.startswith(".")) == ["0", "1"]


def _has(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # a parent package (e.g. hydra_plugins) is missing
        return False


@pytest.mark.skipif(not _has("hydra_plugins.hydra_submitit_launcher"), reason="hydra-submitit-launcher not installed")
def test_the_submitit_launcher_runs_a_sweep_locally(tmp_path):
    logs = tmp_path / "logs"
    result = run_cli(
        "train",
        [
            "-m",
            "hydra/launcher=submitit_local",
            "hydra.launcher.timeout_min=20",
            *TINY,
            "model.net.num_layers=1,2",
            f"paths.log_dir={logs}",
        ],
        cwd=tmp_path,
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (sweep,) = (logs / "train" / "multiruns" / "adhoc").iterdir()
    rows = list(csv.DictReader((sweep / "summary.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok"] and all(float(r["objective"]) >= 0 for r in rows)
    assert (sweep / ".submitit").is_dir()


@pytest.mark.slow
@pytest.mark.skipif(not _has("hydra_plugins.hydra_submitit_launcher"), reason="hydra-submitit-launcher not installed")
def test_a_submitit_sweep_resumes_like_a_basic_one(tmp_path):
    """submitit_local: job 1 fails on the first attempt; the same command with resume=true skips
    job 0 (its checkpoint untouched) and runs job 1 again."""
    logs, marker = tmp_path / "logs", tmp_path / "may_pass"
    command = [
        "-m",
        "hydra/launcher=submitit_local",
        "hydra.launcher.timeout_min=20",
        *TINY,
        "model.net.num_layers=1,2",
        f"paths.log_dir={logs}",
        "+callbacks.fail._target_=tests.tasks.helpers.FailUnlessMarked",
        f"+callbacks.fail.marker={marker}",
        "+callbacks.fail.value=${model.net.num_layers}",
        "+callbacks.fail.only=2",
    ]
    first = run_cli("train", command, cwd=tmp_path, timeout=900)
    assert first.returncode == 0, first.stderr[-3000:]
    (sweep,) = (logs / "train" / "multiruns" / "adhoc").iterdir()
    assert (sweep / "1" / "error.json").is_file()
    best = sweep / "0" / "checkpoints" / "best.ckpt"
    stamp = best.stat().st_mtime_ns
    marker.touch()
    second = run_cli("train", [*command, "resume=true"], cwd=tmp_path, timeout=900)
    assert second.returncode == 0, second.stderr[-3000:]
    assert best.stat().st_mtime_ns == stamp and (sweep / "1" / "metrics.json").is_file()
    rows = list(csv.DictReader((sweep / "summary.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok"]
