"""The Optuna sweeper (``src/hydra_plugins/mvgformer_optuna``, ``hydra/sweeper=optuna``): real
Hydra multiruns over real Optuna studies in SQLite, read back with Optuna's own API.

- the search-space parsing and the resume bookkeeping, on hand-made in-memory studies;
- a toy Hydra app (seconds per run): a search of 3 trials killed during its 3rd, resumed to 5;
  a trial whose job finished but was never told; failed trials told as FAIL;
- ``mvgformer-train -m hydra/sweeper=optuna_ap`` killed during its 3rd trial and resumed to 5
  (slow: tiny trainings).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Dict, List

import pytest
from omegaconf import OmegaConf

from .conftest import TINY, cli_env, compose_cfg, run_cli

optuna = pytest.importorskip("optuna")


# --- the search space and the resume bookkeeping ----------------------------------------------


def test_the_search_space_follows_hydras_sweep_syntax():
    """choice -> categorical, range -> integers with Hydra's (Python's) exclusive stop,
    interval -> uniform, tag(log, ...) -> log-uniform; a plain value is fixed."""
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    from hydra_plugins.mvgformer_optuna._search_space import parse_search_space

    space = parse_search_space(
        [
            "model.optim.lr=tag(log, interval(1e-4, 2e-3))",
            "model.assignment.k=range(1, 6)",
            "model.net.n_points=choice(2, 4, 8)",
            "w=interval(0.5, 1.5)",
            "steps=range(2, 11, 4)",
            "debug=tiny",
        ]
    )
    assert space.fixed == {"debug": "tiny"}
    assert list(space.distributions) == ["model.optim.lr", "model.assignment.k", "model.net.n_points", "w", "steps"]
    lr = space.distributions["model.optim.lr"]
    assert isinstance(lr, FloatDistribution) and lr.log and (lr.low, lr.high) == (1e-4, 2e-3)
    k = space.distributions["model.assignment.k"]
    assert isinstance(k, IntDistribution) and list(range(k.low, k.high + 1, k.step)) == list(range(1, 6))
    steps = space.distributions["steps"]
    assert list(range(steps.low, steps.high + 1, steps.step)) == list(range(2, 11, 4))  # 2, 6, 10
    points = space.distributions["model.net.n_points"]
    assert isinstance(points, CategoricalDistribution) and list(points.choices) == [2, 4, 8]
    w = space.distributions["w"]
    assert isinstance(w, FloatDistribution) and not w.log and (w.low, w.high) == (0.5, 1.5)
    # the job's overrides: in the order the command gave them, the sampled values written back
    assert space.overrides(
        {"model.optim.lr": 3e-4, "model.assignment.k": 2, "model.net.n_points": 4, "w": 1.0, "steps": 6}
    ) == [
        "model.optim.lr=0.0003",
        "model.assignment.k=2",
        "model.net.n_points=4",
        "w=1.0",
        "steps=6",
        "debug=tiny",
    ]


def test_a_search_space_it_cannot_sample_is_an_error_naming_the_parameter():
    from hydra_plugins.mvgformer_optuna._search_space import parse_search_space

    with pytest.raises(ValueError, match="'x'.*shuffle"):
        parse_search_space(["x=shuffle(range(1, 4))"])


def _study_with(states: List[str]):
    """An in-memory study whose trials have these states (in order)."""
    from optuna.distributions import FloatDistribution

    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.RandomSampler(seed=0))
    for i, state in enumerate(states):
        if state == "WAITING":
            study.enqueue_trial({"x": 0.5})
            continue
        trial = study.ask({"x": FloatDistribution(0.0, 1.0)})
        if state == "COMPLETE":
            study.tell(trial, float(i))
        elif state == "FAIL":
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        # RUNNING: asked and never told (a killed sweep)
    return study


def test_the_resume_bookkeeping_counts_every_trial_of_the_study():
    """``n_trials`` is the study's total: a resume runs the interrupted trials again (under their
    own numbers) and asks only for the missing ones; waiting (enqueued) trials are asked first."""
    from hydra_plugins.mvgformer_optuna._bookkeeping import interrupted_trials, trials_to_ask

    study = _study_with(["COMPLETE", "FAIL", "COMPLETE", "RUNNING"])
    assert [t.number for t in interrupted_trials(study)] == [3]
    # 4 trials exist (the running one will be finished, not replaced): a total of 5 asks 1 more
    assert trials_to_ask(study, n_trials=5) == 1
    assert trials_to_ask(study, n_trials=4) == 0
    assert trials_to_ask(study, n_trials=2) == 0  # never negative: a smaller total runs nothing new
    waiting = _study_with(["COMPLETE", "WAITING", "WAITING"])
    assert interrupted_trials(waiting) == [] and trials_to_ask(waiting, n_trials=5) == 4


def test_a_resumed_sampler_does_not_start_its_sequence_again():
    """The sampler's seed is offset by the trials already in the study: a study resumed after 2
    trials does not propose trial 0's parameters again (the bug of hydra-optuna-sweeper 1.2)."""
    from optuna.distributions import FloatDistribution

    from hydra_plugins.mvgformer_optuna._bookkeeping import sampler_seed

    space = {"x": FloatDistribution(0.0, 1.0)}
    assert sampler_seed(42, []) == 42  # a new study: the seed as given (a fresh search is reproducible)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=42))
    for _ in range(2):
        trial = study.ask(space)
        study.tell(trial, trial.params["x"])
    assert sampler_seed(42, study.trials) == 44 and sampler_seed(None, study.trials) is None
    study.sampler = optuna.samplers.TPESampler(seed=sampler_seed(42, study.trials))
    resumed = study.ask(space).params["x"]
    assert resumed not in [t.params["x"] for t in study.trials if t.state.is_finished()]


# --- a toy Hydra app: seconds per multirun ----------------------------------------------------

TOY_APP = '''
import json, math, os, signal
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig


@hydra.main(version_base="1.3", config_path=".", config_name="toy")
def main(cfg):
    """(x - 0.3)^2; trial ``kill_at`` SIGKILLs the sweep (before or after its result), once."""
    num, out = HydraConfig.get().job.num, Path(HydraConfig.get().runtime.output_dir)
    with open(out / "runs.txt", "a") as f:
        f.write(f"{cfg.x}\\n")
    if (out / "result.json").is_file():  # finished before: skipped, its recorded result returned
        return json.loads((out / "result.json").read_text())["value"]
    marker = Path(cfg.marker)
    if num == cfg.kill_at and cfg.kill_when == "before" and not marker.exists():
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    if num in cfg.raise_at:
        raise RuntimeError("deliberate failure")
    value = float("nan") if num in cfg.nan_at else (cfg.x - 0.3) ** 2
    (out / "result.json").write_text(json.dumps({"value": value}))
    if num == cfg.kill_at and cfg.kill_when == "after" and not marker.exists():
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return value


if __name__ == "__main__":
    main()
'''

TOY_CONF = """
defaults:
  - override hydra/sweeper: optuna
  - _self_
x: 0.0
marker: killed
kill_at: -1
kill_when: before
raise_at: []
nan_at: []
hydra:
  sweep:
    dir: sweep
  sweeper:
    study_name: toy
    sampler:
      seed: 7
    params:
      x: interval(-1.0, 1.0)
"""


def _toy(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    if not (tmp_path / "toy.py").is_file():
        (tmp_path / "toy.py").write_text(TOY_APP)
        (tmp_path / "toy.yaml").write_text(textwrap.dedent(TOY_CONF))
    return subprocess.run(
        [sys.executable, "toy.py", "-m", *args],
        cwd=tmp_path,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )


def _toy_study(tmp_path: Path):
    """The study where the sweeper keeps it by default: ``<hydra.sweep.dir>/optuna.db``."""
    return optuna.load_study(study_name="toy", storage=f"sqlite:///{tmp_path / 'sweep' / 'optuna.db'}")


def _runs(tmp_path: Path) -> Dict[str, List[str]]:
    """job directory -> the x of every launch into it"""
    return {p.parent.name: p.read_text().split() for p in (tmp_path / "sweep").glob("*/runs.txt")}


def test_a_toy_search_killed_during_its_third_trial_resumes_to_five(tmp_path):
    """n_trials=3, SIGKILLed during trial 2; the same command with n_trials=5: trial 2 runs again
    in its own directory and is told under its own number, trials 3 and 4 are new. The study
    holds exactly 5 COMPLETE trials with pairwise different x; each trial ran in its own job
    directory (named by its number) with its own x; a third run with n_trials=5 adds nothing."""
    first = _toy(tmp_path, "hydra.sweeper.n_trials=3", "kill_at=2")
    assert first.returncode == -9, first.stderr[-3000:]
    assert [t.state.name for t in _toy_study(tmp_path).trials] == ["COMPLETE", "COMPLETE", "RUNNING"]

    second = _toy(tmp_path, "hydra.sweeper.n_trials=5", "kill_at=2")
    assert second.returncode == 0, second.stderr[-3000:]
    trials = _toy_study(tmp_path).trials
    assert [(t.number, t.state.name) for t in trials] == [(n, "COMPLETE") for n in range(5)]
    xs = [t.params["x"] for t in trials]
    assert len(set(xs)) == 5
    runs = _runs(tmp_path)
    assert sorted(runs) == ["0", "1", "2", "3", "4"]
    for t in trials:
        assert [float(x) for x in runs[str(t.number)]] == [t.params["x"]] * (2 if t.number == 2 else 1)
        assert t.value == pytest.approx((t.params["x"] - 0.3) ** 2, rel=1e-12)

    third = _toy(tmp_path, "hydra.sweeper.n_trials=5")
    assert third.returncode == 0, third.stderr[-3000:]
    assert len(_toy_study(tmp_path).trials) == 5 and _runs(tmp_path) == runs


def test_a_trial_whose_job_finished_before_the_kill_is_told_once(tmp_path):
    """Killed after trial 1's job wrote its result but before the sweeper told Optuna: the resume
    launches trial 1 again (the job returns its recorded result), tells it under its own number
    and adds no trial for it."""
    first = _toy(tmp_path, "hydra.sweeper.n_trials=2", "kill_at=1", "kill_when=after")
    assert first.returncode == -9, first.stderr[-3000:]
    second = _toy(tmp_path, "hydra.sweeper.n_trials=2")
    assert second.returncode == 0, second.stderr[-3000:]
    trials = _toy_study(tmp_path).trials
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE"]
    recorded = json.loads((tmp_path / "sweep" / "1" / "result.json").read_text())["value"]
    assert trials[1].value == pytest.approx(recorded, rel=1e-12)


def test_failed_trials_are_told_as_failures_and_count_towards_the_total(tmp_path):
    """A job that raises and a job that returns NaN are FAIL trials; the search goes on to its
    total; the optimisation result names the best COMPLETE trial. Resuming the study with the
    other direction is refused, naming both, and adds no trial."""
    run = _toy(tmp_path, "hydra.sweeper.n_trials=4", "raise_at=[1]", "nan_at=[2]")
    assert run.returncode == 0, run.stderr[-3000:]
    trials = _toy_study(tmp_path).trials
    assert [t.state.name for t in trials] == ["COMPLETE", "FAIL", "FAIL", "COMPLETE"]
    best = min((t for t in trials if t.state.name == "COMPLETE"), key=lambda t: t.value)
    result = OmegaConf.load(tmp_path / "sweep" / "optimization_results.yaml")
    assert result.best_trial == best.number and result.best_value == pytest.approx(best.value, rel=1e-12)
    assert result.best_params.x == pytest.approx(best.params["x"], rel=1e-12)

    other = _toy(tmp_path, "hydra.sweeper.n_trials=5", "hydra.sweeper.direction=maximize")
    assert other.returncode != 0 and "created to minimize" in other.stderr and "would maximize" in other.stderr
    assert len(_toy_study(tmp_path).trials) == 4


# --- mvgformer-train -m hydra/sweeper=optuna_ap -----------------------------------------------


def test_hydra_sweeper_optuna_composes_to_our_sweeper(tmp_path):
    for sweeper in ("optuna", "optuna_ap"):
        cfg = compose_cfg("train", [f"hydra/sweeper={sweeper}"], tmp_path / "run")
        assert cfg.hydra.sweeper._target_ == "hydra_plugins.mvgformer_optuna.optuna_sweeper.OptunaSweeper"
        assert cfg.hydra.sweeper.storage == f"sqlite:///{cfg.hydra.sweep.dir}/optuna.db"  # the study in the sweep dir
    assert cfg.hydra.sweeper.direction == "minimize"  # the default objective, val MPJPE
    assert cfg.hydra.sweeper.study_name == "adhoc" and cfg.hydra.sweeper.n_trials == 20


def _overrides(job_dir: Path) -> Dict[str, str]:
    items = OmegaConf.to_container(OmegaConf.load(job_dir / ".hydra" / "overrides.yaml"))
    return dict(str(o).split("=", 1) for o in items)


@pytest.mark.slow  # two tiny training sweeps of 3 jobs each: about 2 minutes on a busy 2-core machine
def test_an_optuna_search_killed_after_two_trials_resumes_to_five(tmp_path):
    """mvgformer-train's Optuna search of 3 trials, SIGKILLed during its 3rd training, then
    resumed with n_trials=5: the study holds exactly 5 COMPLETE trials with pairwise different
    learning rates; each ran in its own job directory, which holds that learning rate and that
    trial's objective; the interrupted trial resumed from its last checkpoint."""
    logs, killed = tmp_path / "logs", tmp_path / "killed"
    command = [
        "-m",
        "hydra/sweeper=optuna_ap",
        "hydra.sweeper.params={model.optim.lr: 'tag(log, interval(1e-4, 2e-3))'}",
        *TINY,
        f"paths.log_dir={logs}",
        "+callbacks.kill._target_=tests.tasks.helpers.KillOnceAtStep",
        "+callbacks.kill.step=3",  # 6 steps, last.ckpt every 2
        f"+callbacks.kill.marker={killed}",
        "+callbacks.kill.value=${hydra:job.num}",
        "+callbacks.kill.only=2",
    ]
    first = run_cli("train", [*command, "hydra.sweeper.n_trials=3"], cwd=tmp_path, timeout=900)
    assert first.returncode == -9, first.stderr[-3000:]
    (sweep,) = list((logs / "train" / "multiruns" / "adhoc").iterdir())
    second = run_cli("train", [*command, "hydra.sweeper.n_trials=5", "resume=true"], cwd=tmp_path, timeout=900)
    assert second.returncode == 0, second.stderr[-3000:]

    study = optuna.load_study(study_name="adhoc", storage=f"sqlite:///{sweep / 'optuna.db'}")
    assert [t.state.name for t in study.trials] == ["COMPLETE"] * 5
    lrs = [t.params["model.optim.lr"] for t in study.trials]
    assert len(set(lrs)) == 5
    jobs = [p.parent.parent for p in sweep.glob("*/.hydra/overrides.yaml")]
    assert len(jobs) == 5
    by_lr = {float(_overrides(job)["model.optim.lr"]): job for job in jobs}
    assert len(by_lr) == 5
    for trial in study.trials:
        (job,) = [j for lr, j in by_lr.items() if math.isclose(lr, trial.params["model.optim.lr"], rel_tol=1e-12)]
        metrics = json.loads((job / "metrics.json").read_text())
        assert trial.value == pytest.approx(metrics["objective"], rel=1e-9)
        assert metrics["objective"] == pytest.approx(metrics["best/val/CMU0/mpjpe"], rel=1e-9)
    (resumed,) = [j for lr, j in by_lr.items() if math.isclose(lr, study.trials[2].params["model.optim.lr"])]
    assert "resuming from" in (resumed / "train.log").read_text()
