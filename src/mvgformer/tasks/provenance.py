"""Where a result came from: the git commit of the checkout the package runs from.

Training records it in every checkpoint (``checkpoint["mvgformer"]["commit"]``, taken when the
run starts, :class:`~.checkpoint.SafeCheckpoint`) and the backbone pre-training in its metadata,
so a packaged model names the commit it was trained at, not the one it was packaged at.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

UNKNOWN = "unknown"


def git_commit() -> str:
    """The checkout's commit (``+dirty`` when tracked files have changes), or ``unknown`` (an
    installed package outside a git checkout, or no git)."""
    root = Path(__file__).resolve().parents[3]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return UNKNOWN
    return head + ("+dirty" if dirty else "")
