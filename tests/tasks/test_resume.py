"""A run killed with SIGKILL mid-epoch resumes from last.ckpt in its own run directory and ends
at the same step count with the same metrics (up to the data order of the interrupted epoch)."""

from __future__ import annotations

import pytest
import torch

from .conftest import TINY, compose_cfg, read_metrics, run_cli, single_run_dir

RUN = TINY + ["trainer.max_epochs=2"]  # 6 frames, batch 1: 12 steps; last.ckpt every 2 steps


def test_a_run_killed_mid_epoch_resumes_to_the_same_end(tmp_path):
    from mvgformer.tasks.train import train

    reference, _ = train(compose_cfg("train", RUN, tmp_path / "reference"))
    assert reference["train/global_step"] == 12

    logs = tmp_path / "logs"
    killed = run_cli(
        "train",
        RUN
        + [
            f"paths.log_dir={logs}",
            "+callbacks.kill._target_=tests.tasks.helpers.KillAtStep",
            "+callbacks.kill.step=9",
        ],
        cwd=tmp_path,
    )
    assert killed.returncode == -9, killed.stderr[-2000:]
    run = single_run_dir(logs)
    last = torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    assert last["global_step"] == 8 and last["epoch"] == 1  # mid-epoch: step 2 of the second epoch
    assert not (run / "metrics.json").exists()

    resumed = run_cli(
        "train", RUN + [f"paths.log_dir={logs}", f"ckpt_path={run / 'checkpoints' / 'last.ckpt'}"], cwd=tmp_path
    )
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert single_run_dir(logs) == run  # resumed in place
    metrics = read_metrics(run)
    assert metrics["train/global_step"] == 12 and metrics["train/epochs"] == 2
    assert metrics["objective"] == metrics["best/val/CMU0/mpjpe"]
    for key in ("test/CMU0/ap25", "test/CMU0/ap100", "test/CMU0/recall500"):
        assert metrics[key] == pytest.approx(reference[key], abs=0.15), key
    assert metrics["test/CMU0/mpjpe"] == pytest.approx(reference["test/CMU0/mpjpe"], rel=0.1)
    assert metrics["train/loss"] == pytest.approx(reference["train/loss"], rel=0.15)  # one step's loss (dropout)
    final = torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    ref = torch.load(tmp_path / "reference" / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    assert final["global_step"] == ref["global_step"] == 12
    keys = [k for k, v in ref["state_dict"].items() if v.is_floating_point() and not k.startswith("net.backbone.")]
    flat = lambda ckpt: torch.cat([ckpt["state_dict"][k].flatten() for k in keys])  # noqa: E731
    assert (flat(final) - flat(ref)).norm() / flat(ref).norm() < 0.02  # the decoder weights end where they would


# ----------------------------------------------------------------------------- resumed sweeps
# A tiny sweep: 6 frames, batch 1, one epoch = 6 steps, last.ckpt every 2 steps.
def _sweep_command(logs, killed, seeds: str, *extra: str, lr: str = "0.001", kill_only: str = "1"):
    """``-m seed=<seeds> model.optim.lr=<lr>`` of the tiny run; the job with ``seed ==
    kill_only`` is SIGKILLed at step 3 (its last.ckpt is step 2) the first time only (the
    marker file ``killed``)."""
    return [
        "-m",
        f"seed={seeds}",
        *TINY,
        f"model.optim.lr={lr}",
        *extra,
        f"paths.log_dir={logs}",
        "+callbacks.kill._target_=tests.tasks.helpers.KillOnceAtStep",
        "+callbacks.kill.step=3",
        f"+callbacks.kill.marker={killed}",
        "+callbacks.kill.value=${seed}",
        f"+callbacks.kill.only={kill_only}",
    ]


def _hashes(root):
    """sha256 of every file under ``root`` (relative path -> digest)."""
    import hashlib

    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _record(job_dir):
    """The job's overrides as key -> value, read from its start record (job.json) with json."""
    import json

    return dict(o.lstrip("+").split("=", 1) for o in json.loads((job_dir / "job.json").read_text())["overrides"])


@pytest.mark.slow
def test_a_killed_sweep_resumed_reordered_extended_and_with_another_lr_never_touches_finished_jobs(tmp_path):
    """``seed=0,1`` killed during its second job, then resumed as ``seed=1,0`` (the interrupted job
    resumes in its own directory, the finished one is not entered), as ``seed=1,0,2`` (only the
    added job runs) and with another learning rate (a new job in a new directory). Every file of
    every finished job stays byte-identical; the summary's rows are each job's own overrides and
    metrics."""
    import csv

    logs, killed = tmp_path / "logs", tmp_path / "killed"
    first = run_cli("train", _sweep_command(logs, killed, "0,1"), cwd=tmp_path, timeout=900)
    assert first.returncode == -9, first.stderr[-3000:]
    (sweep,) = list((logs / "train" / "multiruns" / "adhoc").iterdir())
    done, interrupted = sweep / "0", sweep / "1"
    assert (done / "metrics.json").is_file() and not (interrupted / "metrics.json").exists()
    assert _record(interrupted)["seed"] == "1"  # recorded when it started, though it never ended
    last = torch.load(interrupted / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    assert last["global_step"] == 2
    finished = {"0": _hashes(done)}

    reordered = run_cli("train", _sweep_command(logs, killed, "1,0", "resume=true"), cwd=tmp_path, timeout=900)
    assert reordered.returncode == 0, reordered.stderr[-3000:]
    assert _hashes(done) == finished["0"]
    assert "resuming from" in (interrupted / "train.log").read_text()
    assert read_metrics(interrupted)["train/global_step"] == 6
    assert sorted(p.name for p in sweep.iterdir() if p.name.isdigit()) == ["0", "1"]
    finished["1"] = _hashes(interrupted)

    extended = run_cli("train", _sweep_command(logs, killed, "1,0,2", "resume=true"), cwd=tmp_path, timeout=900)
    assert extended.returncode == 0, extended.stderr[-3000:]
    for name, hashes in finished.items():
        assert _hashes(sweep / name) == hashes, name
    added = sweep / "2"
    assert _record(added)["seed"] == "2" and read_metrics(added)["train/global_step"] == 6
    assert not list((sweep / ".skipped").rglob("metrics.json"))  # the finished jobs were not run again
    finished["2"] = _hashes(added)

    # seed=0 with another lr is a job this sweep does not have: a new directory, the next number
    changed = run_cli("train", _sweep_command(logs, killed, "0", "resume=true", lr="0.002"), cwd=tmp_path, timeout=900)
    assert changed.returncode == 0, changed.stderr[-3000:]
    for name, hashes in finished.items():
        assert _hashes(sweep / name) == hashes, name
    fresh = sweep / "3"
    assert _record(fresh)["seed"] == "0" and _record(fresh)["model.optim.lr"] == "0.002"
    assert "resuming from" not in (fresh / "train.log").read_text() and read_metrics(fresh)["train/global_step"] == 6

    rows = [r for r in csv.DictReader((sweep / "summary.csv").open()) if not r["job"].startswith("group")]
    assert [r["job"] for r in rows] == ["0", "1", "2", "3"] and all(r["status"] == "ok" for r in rows)
    assert "resume" not in rows[0]
    for row in rows:
        own, metrics = _record(sweep / row["job"]), read_metrics(sweep / row["job"])
        assert row["seed"] == own["seed"]
        assert row["model.optim.lr"] == own["model.optim.lr"]
        assert float(row["objective"]) == pytest.approx(metrics["objective"])
        assert float(row["test/CMU0/mpjpe"]) == pytest.approx(metrics["test/CMU0/mpjpe"])
    assert [(r["seed"], r["model.optim.lr"]) for r in rows] == [
        ("0", "0.001"),
        ("1", "0.001"),
        ("2", "0.001"),
        ("0", "0.002"),
    ]


def test_an_interrupted_job_is_never_resumed_by_a_command_with_another_value(tmp_path):
    """``-m model.optim.lr=0.001`` is SIGKILLed mid-run (nothing written at its end). Resumed with
    another lr it is another job: a new directory trained from scratch, the killed job's files
    byte-identical. Forced into the killed job's directory (``hydra.sweep.subdir=${hydra.job.num}``,
    jobs by index as before) it is refused: the command fails, the refusal is recorded in the
    sweep directory, and the killed job keeps its last.ckpt, its start record and no result."""
    import json

    logs, killed = tmp_path / "logs", tmp_path / "killed"
    first = run_cli("train", _sweep_command(logs, killed, "1"), cwd=tmp_path, timeout=900)
    assert first.returncode == -9, first.stderr[-3000:]
    (sweep,) = list((logs / "train" / "multiruns" / "adhoc").iterdir())
    interrupted = sweep / "0"
    assert not (interrupted / "job_return.json").exists() and (interrupted / "checkpoints" / "last.ckpt").is_file()
    before = _hashes(interrupted)

    other = run_cli("train", _sweep_command(logs, killed, "1", "resume=true", lr="0.002"), cwd=tmp_path, timeout=900)
    assert other.returncode == 0, other.stderr[-3000:]
    assert _hashes(interrupted) == before
    fresh = sweep / "1"
    assert _record(fresh)["model.optim.lr"] == "0.002" and read_metrics(fresh)["train/global_step"] == 6
    assert "resuming from" not in (fresh / "train.log").read_text()

    forced = run_cli(
        "train",
        _sweep_command(logs, killed, "1", "resume=true", "hydra.sweep.subdir=${hydra.job.num}", lr="0.003"),
        cwd=tmp_path,
        timeout=900,
    )
    assert forced.returncode != 0 and "belongs to the job" in forced.stderr, forced.stderr[-3000:]
    # Hydra itself rewrote .hydra/ and appended to the log before the task started (why the default
    # subdir maps jobs by their overrides); nothing else changed, and nothing was added
    kept = {k: v for k, v in _hashes(interrupted).items() if not k.startswith(".hydra/") and k != "train.log"}
    assert kept == {k: v for k, v in before.items() if not k.startswith(".hydra/") and k != "train.log"}
    assert "resuming from" not in (interrupted / "train.log").read_text()
    (line,) = (sweep / "refused_jobs.jsonl").read_text().splitlines()
    assert json.loads(line)["job_dir"] == str(interrupted) and "model.optim.lr=0.003" in json.loads(line)["overrides"]
    assert "Refused launches (into a directory of another job): 1" in (sweep / "summary.md").read_text()
