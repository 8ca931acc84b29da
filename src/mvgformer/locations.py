"""Where the checkout is: its root and its ``conf/`` (the bottom layer: no other mvgformer import).

``conf/`` is found from this file's location (``<repo>/src/mvgformer/locations.py`` ->
``<repo>/conf``), which holds for the editable install the project uses, so every app works
from any working directory.
"""

from __future__ import annotations

from pathlib import Path


def repo_root() -> Path:
    """The checkout the package is installed from (``pip install -e .``)."""
    return Path(__file__).resolve().parents[2]


def conf_dir() -> Path:
    """The repository's ``conf/`` directory."""
    return repo_root() / "conf"
