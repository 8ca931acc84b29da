"""Sweep job directories chosen by overrides (mvgformer.tasks.sweep_jobs): the real
``hydra.sweep.subdir`` of conf/hydra/default.yaml resolved on a composed config over sweep
directories made here by hand (finished / interrupted jobs), and the start-of-job check.

Every finished job's files are hashed before and after and must be byte-identical."""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Dict, Sequence

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf, open_dict

from mvgformer.tasks.config_tools import register_config_store
from mvgformer.tasks.locations import conf_dir

BASE = ["debug=tiny", "model.optim.lr=0.001"]


def tree_hashes(root: Path) -> Dict[str, str]:
    """sha256 of every file under ``root`` (relative path -> digest)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(Path(root).rglob("*"))
        if p.is_file()
    }


_COMPOSED = []


def job_config(sweep: Path, num: int, overrides: Sequence[str], output_dir: Path = None):
    """The composed train config (conf/, composed once) of multirun job ``num`` with these
    overrides, as Hydra's launcher builds it: mode MULTIRUN, job.num, sweep.dir,
    overrides.task."""
    if not _COMPOSED:
        register_config_store()
        GlobalHydra.instance().clear()
        with initialize_config_dir(str(conf_dir()), version_base="1.3"):
            _COMPOSED.append(compose("train", overrides=BASE, return_hydra_config=True))
    cfg = copy.deepcopy(_COMPOSED[0])
    with open_dict(cfg):
        cfg.hydra.mode = "MULTIRUN"
        cfg.hydra.job.num = num
        cfg.hydra.sweep.dir = str(sweep)
        cfg.hydra.overrides.task = list(overrides)
        if output_dir is not None:
            cfg.hydra.runtime.output_dir = str(output_dir)
    return cfg


def subdir(sweep: Path, num: int, overrides: Sequence[str]) -> str:
    return str(OmegaConf.select(job_config(sweep, num, overrides), "hydra.sweep.subdir"))


def make_job(sweep: Path, name: str, overrides: Sequence[str], finished: bool) -> Path:
    """A job directory as a run leaves it: start record, checkpoints, and when finished
    metrics.json and the end record."""
    job = sweep / name
    (job / ".hydra").mkdir(parents=True)
    (job / "checkpoints").mkdir()
    (job / "job.json").write_text(json.dumps({"overrides": list(overrides)}))
    OmegaConf.save(OmegaConf.create(list(overrides)), job / ".hydra" / "overrides.yaml")
    (job / "checkpoints" / "last.ckpt").write_bytes(b"last of " + name.encode())
    if finished:
        (job / "checkpoints" / "best.ckpt").write_bytes(b"best of " + name.encode())
        (job / "metrics.json").write_text(json.dumps({"objective": 70.0 + int(name)}))
        (job / "job_return.json").write_text(
            json.dumps({"status": "COMPLETED", "return_value": 70.0 + int(name), "overrides": list(overrides)})
        )
    return job


@pytest.fixture
def sweep(tmp_path):
    """``seed=0,1``: job 0 finished, job 1 interrupted (killed: no end record)."""
    root = tmp_path / "sweep"
    make_job(root, "0", ["seed=0", *BASE], finished=True)
    make_job(root, "1", ["seed=1", *BASE], finished=False)
    return root


def test_reordered_jobs_map_to_their_own_directories_and_finished_ones_are_not_entered(sweep):
    before = tree_hashes(sweep)
    # seed=1,0: job 0 is seed=1 (interrupted: its own directory), job 1 is seed=0 (finished)
    assert subdir(sweep, 0, ["seed=1", *BASE]) == "1"
    assert subdir(sweep, 1, ["seed=0", *BASE]) == ".skipped/0"
    # the order of the overrides on the command line does not make another job; resume= is how, not what
    assert subdir(sweep, 0, [*reversed(BASE), "seed=1", "resume=true"]) == "1"
    assert tree_hashes(sweep) == before
    assert sorted(p.name for p in sweep.iterdir()) == ["0", "1"]  # nothing created


def test_an_added_job_and_a_changed_value_get_new_directories_with_their_start_record(sweep):
    before = tree_hashes(sweep)
    # seed=1,0,2: the added seed is job 2, and 2 is free
    assert subdir(sweep, 2, ["seed=2", *BASE]) == "2"
    # a changed learning rate is another job: job 0's index is taken, so the next free number
    changed = ["seed=0", "debug=tiny", "model.optim.lr=0.002"]
    assert subdir(sweep, 0, changed) == "3"
    assert json.loads((sweep / "2" / "job.json").read_text())["overrides"] == ["seed=2", *BASE]
    assert json.loads((sweep / "3" / "job.json").read_text())["overrides"] == changed
    # resolving again (the same launch) finds the claimed directories, claims nothing more
    assert subdir(sweep, 0, changed) == "3" and subdir(sweep, 2, ["seed=2", *BASE]) == "2"
    after = tree_hashes(sweep)
    assert {k: v for k, v in after.items() if k.split("/")[0] in ("0", "1")} == before
    assert sorted(p.name for p in sweep.iterdir()) == ["0", "1", "2", "3"]


def test_outside_a_multirun_the_resolver_touches_nothing(tmp_path):
    cfg = job_config(tmp_path / "sweep", 0, BASE)
    with open_dict(cfg):
        cfg.hydra.mode = "RUN"
    assert OmegaConf.select(cfg, "hydra.sweep.subdir") == "0"
    assert not (tmp_path / "sweep").exists()


def test_an_unreadable_start_record_names_the_file_and_the_field(sweep):
    (sweep / "1" / "job.json").write_text(json.dumps({"overrides": "seed=1"}))
    with pytest.raises(ValueError, match=r"1/job.json: field 'overrides' must be a list of strings"):
        subdir(sweep, 0, ["seed=1", *BASE])


def _begin(sweep: Path, output_dir: Path, num: int, overrides: Sequence[str]):
    from mvgformer.tasks.sweep_jobs import begin_job

    HydraConfig.instance().set_config(job_config(sweep, num, overrides, output_dir=output_dir))
    return begin_job()


def test_a_launch_into_another_jobs_directory_is_refused_and_recorded_at_the_sweep_level(sweep):
    """hydra.sweep.subdir=${hydra.job.num} (jobs by index): a changed learning rate lands in job 1,
    interrupted with its last.ckpt. The job is refused before the task runs; the directory keeps
    its files, the refusal is written to the sweep directory."""
    from mvgformer.tasks.sweep_jobs import JobDirectoryConflict

    before = tree_hashes(sweep / "1")
    with pytest.raises(JobDirectoryConflict, match="belongs to the job seed=1 debug=tiny model.optim.lr=0.001"):
        _begin(sweep, sweep / "1", 1, ["seed=1", "debug=tiny", "model.optim.lr=0.002"])
    assert tree_hashes(sweep / "1") == before
    (line,) = (sweep / "refused_jobs.jsonl").read_text().splitlines()
    assert json.loads(line)["job_dir"] == str(sweep / "1") and "model.optim.lr=0.002" in json.loads(line)["overrides"]


def test_a_finished_job_is_skipped_with_its_objective_and_a_new_one_is_recorded_before_it_runs(sweep):
    before = tree_hashes(sweep)
    scratch = sweep / ".skipped" / "0"
    scratch.mkdir(parents=True)
    assert _begin(sweep, scratch, 1, ["seed=0", *BASE]) == 70.0  # metrics.json's objective
    assert tree_hashes(sweep) == before
    # a directory Hydra just made for a job without a record (another subdir scheme): recorded now
    fresh = sweep / "7"
    (fresh / ".hydra").mkdir(parents=True)
    assert _begin(sweep, fresh, 7, ["seed=7", *BASE]) is None
    assert json.loads((fresh / "job.json").read_text())["overrides"] == ["seed=7", *BASE]
    # an unrecorded directory that holds results is nobody's to resume
    from mvgformer.tasks.sweep_jobs import JobDirectoryConflict

    old = sweep / "8"
    (old / "checkpoints").mkdir(parents=True)
    (old / "checkpoints" / "last.ckpt").write_bytes(b"unknown")
    with pytest.raises(JobDirectoryConflict, match="holds results but no record"):
        _begin(sweep, old, 8, ["seed=8", *BASE])
    assert not (old / "job.json").exists()
