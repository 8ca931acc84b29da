"""What ``mvgformer-predict`` writes: ``poses.npz`` and ``poses.json`` (see :mod:`.predict`),
each written under a temporary name and renamed when complete."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from ..geometry import Camera


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.partial{path.suffix}")
    write(tmp)
    os.replace(tmp, path)


def write_poses(
    out: Path, records: List[Dict[str, Any]], convention, cameras: Sequence[Camera], space, ckpt_path: str
) -> Tuple[Path, Path]:
    """``poses.npz`` and ``poses.json`` from per-frame records (``frame``, ``frame_id``,
    ``files``, ``poses`` (P, J, 3), ``scores`` (P,))."""
    F, J = len(records), len(convention.joints)
    P = max([1] + [len(r["scores"]) for r in records])
    poses = np.zeros((F, P, J, 4), np.float32)
    valid = np.zeros((F, P), bool)
    for i, r in enumerate(records):
        n = len(r["scores"])
        poses[i, :n, :, :3] = r["poses"]
        poses[i, :n, :, 3] = np.asarray(r["scores"])[:, None]
        valid[i, :n] = True
    arrays = {
        "poses": poses,
        "valid": valid,
        "frame": np.array([r["frame"] for r in records], np.int64),
        "frame_id": np.array([r["frame_id"] for r in records], np.int64),
        "joint_names": np.array(convention.joints),
        "convention": np.array(convention.name),
        "cameras": np.array([c.name for c in cameras]),
        "units": np.array("mm"),
        "space_center": np.array(space[0]),
        "space_size": np.array(space[1]),
    }
    npz, js = out / "poses.npz", out / "poses.json"
    _atomic_write(npz, lambda p: np.savez_compressed(open(p, "wb"), **arrays))
    document = {
        "convention": convention.name,
        "joint_names": list(convention.joints),
        "units": "mm",
        "layout": "per person: joints x [x, y, z, score]; score = the detection's score, the same for every joint",
        "checkpoint": str(ckpt_path),
        "cameras": [c.name for c in cameras],
        "space": {"center": list(space[0]), "size": list(space[1])},
        "frames": [
            {
                "frame": r["frame"],
                "frame_id": r["frame_id"],
                "files": r["files"],
                "persons": [
                    {
                        "score": float(s),
                        "joints": np.concatenate([np.asarray(p, np.float64), np.full((J, 1), float(s))], 1)
                        .round(3)
                        .tolist(),
                    }
                    for p, s in zip(r["poses"], r["scores"])
                ],
            }
            for r in records
        ],
    }
    _atomic_write(js, lambda p: p.write_text(json.dumps(document, indent=1)))
    return npz, js
