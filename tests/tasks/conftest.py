"""Shared pieces of the entry-point tests: tiny overrides, in-process and subprocess runs.

The real configs are composed and shrunk (a tiny model, 128 x 72 images, a few frames, a
2-step backbone pre-training) so a whole train / eval cycle takes seconds. Runs write into
pytest's temporary directories (``paths.log_dir``), never into the repository.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Sequence

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

from mvgformer.tasks.config_tools import register_config_store
from mvgformer.tasks.locations import conf_dir, repo_root

# a tiny, fast setup on top of debug=tiny (synthetic CMU0)
TINY: List[str] = [
    "debug=tiny",
    "data.shared.input_size=[128,72]",
    "data.train.num_frames=6",
    "data.train.scene.max_people=2",
    "data.eval_sets.CMU0.num_frames=4",
    "data.eval_sets.CMU0.scene.max_people=5",
    "+data.val_sets.CMU0.num_frames=8",  # validation frames of their own (seed 2000): enough to match someone
    "model.net.num_queries=16",
    "model.net.backbone.width=8",
    "model.net.backbone.deconv_channels=[16,16,16]",
    "model.net.d_model=16",
    "model.net.n_heads=2",
    "model.net.ffn_dim=32",
    "model.postprocess.score_threshold=0.0",  # an untrained model: keep every query, finite metrics
    "trainer.max_epochs=1",
    "trainer.log_every_n_steps=1",
    "trainer.enable_progress_bar=false",
    "trainer.enable_model_summary=false",
    "callbacks.progress_bar=null",
    "callbacks.last_checkpoint.every_n_train_steps=2",
    "pretrain.max_steps=2",
    "pretrain.progress_bar=false",
    "pretrain.log_every_n_steps=1",
]
# the in_domain suite's synthetic CMU0 frames equal the TINY test set with these
EVAL_TINY: List[str] = ["sources.frames=4", "trainer.enable_progress_bar=false"]


@contextlib.contextmanager
def one_thread():
    """Tiny models are overhead-bound: one intra-op thread is as fast on a free machine and
    avoids OpenMP spin-waits slowing everything tenfold when the CPUs are shared (torch may be
    imported before OMP_WAIT_POLICY=PASSIVE could take effect in the test process)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@pytest.fixture(autouse=True)
def _one_thread():
    with one_thread():
        yield


def compose_cfg(config_name: str, overrides: Sequence[str], out_dir: Path) -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` as the app would, with ``out_dir`` as the run directory."""
    register_config_store()
    GlobalHydra.instance().clear()
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose(config_name, overrides=list(overrides), return_hydra_config=True)
    HydraConfig().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.output_dir = str(out_dir)
        cfg.paths.log_dir = str(out_dir.parent / "logs")
        cfg.paths.cache_dir = str(out_dir.parent / "cache")
    return cfg


def cli_env() -> Dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(repo_root()), env.get("PYTHONPATH", "")])
    env.pop("MVGFORMER_DDP_CONFIG", None)
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def run_cli(module: str, args: Sequence[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python -m mvgformer.tasks.<module> args...`` in ``cwd``."""
    return subprocess.run(
        [sys.executable, "-m", f"mvgformer.tasks.{module}", *args],
        cwd=cwd,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def single_run_dir(log_dir: Path, task: str = "train") -> Path:
    runs = sorted((log_dir / task / "runs").iterdir())
    assert len(runs) == 1, runs
    return runs[0]


def read_metrics(run_dir: Path) -> Dict[str, float]:
    return json.loads((run_dir / "metrics.json").read_text())


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory) -> Path:
    """A tiny training run (in-process) with best.ckpt, last.ckpt and metrics.json."""
    from mvgformer.tasks.train import train

    out = tmp_path_factory.mktemp("trained") / "run"
    cfg = compose_cfg("train", TINY + ["trainer.max_epochs=2"], out)
    with one_thread():
        train(cfg)
    return out
