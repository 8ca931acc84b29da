"""Where things are: the checkout and its ``conf/`` (:mod:`mvgformer.locations`, re-exported
here), and run directories."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from omegaconf import DictConfig

from ..locations import conf_dir, repo_root

__all__ = ["conf_dir", "output_dir", "repo_root", "resume_run_dir"]


def resume_run_dir(ckpt_path: Optional[str], default: str) -> str:
    """The run directory a resumed run reuses: RUN for ``RUN/checkpoints/<file>.ckpt`` of a
    Hydra run (RUN holds ``.hydra/``), else ``default``."""
    if ckpt_path:
        ckpt = Path(str(ckpt_path)).expanduser().resolve()
        run = ckpt.parent.parent
        if ckpt.parent.name == "checkpoints" and (run / ".hydra").is_dir():
            return str(run)
    return str(default)


def output_dir(cfg: DictConfig) -> Path:
    """The run directory (``paths.output_dir``), created."""
    path = Path(str(cfg.paths.output_dir)).expanduser().resolve()
    path.mkdir(parents=True, exist_ok=True)
    return path
