"""What ``mvgformer-predict`` writes: ``poses.npz`` and ``poses.json`` (see :mod:`.predict`),
each written under a temporary name and renamed when complete, from the run's journal
(:mod:`.predict_resume`): the frames it predicted, and those it skipped with the camera, file
and reason of each view that could not be read.

Every output is in the calibration's own world: with ``align=true`` the network ran in the
aligned world (z up, floor at z = 0), and the poses, the capture space and the 3D pictures go
back through the alignment, which the outputs record (:func:`output_world`)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..geometry import Camera
from ..geometry.alignment import WorldAlignment


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.partial{path.suffix}")
    write(tmp)
    os.replace(tmp, path)


def output_world(alignment: Optional[WorldAlignment], space) -> Dict[str, Any]:
    """The capture space and the alignment as the outputs record them, in the calibration's world.

    ``space``: (centre (3,), size (3,)) mm in the world the network ran in (the aligned one with
    an alignment). Returns ``space``: ``center`` (in the calibration's world), ``size`` and
    ``axes`` (3x3, rows: the directions of the box's x, y, z edges in the calibration's world;
    the identity without alignment), and ``alignment``: :meth:`WorldAlignment.record` or None."""
    center = np.asarray(space[0], float)
    axes = np.eye(3)
    if alignment is not None:
        center = alignment.to_original(center)
        axes = np.asarray(alignment.Q, float)  # aligned axis k is row k of Q in the original world
    return {
        "space": {
            "center": center.round(6).tolist(),
            "size": [float(v) for v in space[1]],
            "axes": axes.round(9).tolist(),
        },
        "alignment": None if alignment is None else alignment.record(),
    }


def skipped_views(skipped: Sequence[Mapping[str, Any]]) -> List[Dict[str, Any]]:
    """One row per view of a skipped frame: ``frame``, ``frame_id``, ``camera``, ``file``, ``reason``."""
    return [
        {
            "frame": int(r["frame"]),
            "frame_id": int(r["frame_id"]),
            **{k: str(v[k]) for k in ("camera", "file", "reason")},
        }
        for r in skipped
        for v in r["skipped"]
    ]


def write_poses(
    out: Path,
    records: List[Dict[str, Any]],
    convention,
    cameras: Sequence[Camera],
    space,
    ckpt_path: str,
    skipped: Sequence[Mapping[str, Any]] = (),
    world: Optional[Mapping[str, Any]] = None,
) -> Tuple[Path, Path]:
    """``poses.npz`` and ``poses.json`` from per-frame records (``frame``, ``frame_id``,
    ``files``, ``poses`` (P, J, 3), ``scores`` (P,)) and the records of skipped frames
    (``frame``, ``frame_id``, ``files``, ``skipped``: ``{camera, file, reason}`` per bad view).

    ``poses.npz`` holds the skipped views as ``skipped_frame`` (K,) int64 (rig frames),
    ``skipped_camera``, ``skipped_file``, ``skipped_reason`` (K,) str; ``poses.json`` as
    ``skipped``, one entry per frame with its ``views``.

    ``world`` (:func:`output_world`) gives the capture space in the calibration's world
    (``space_center``, ``space_size``, ``space_axes`` (3, 3)) and the alignment (``aligned``,
    ``alignment_rotation`` (3, 3), ``alignment_offset`` (3,): ``X_aligned = R X + offset``, the
    identity and zero without one; in ``poses.json``, ``alignment``)."""
    world = dict(world) if world is not None else output_world(None, space)
    aligned = world["alignment"] is not None
    bad = skipped_views(skipped)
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
        "space_center": np.array(world["space"]["center"]),
        "space_size": np.array(world["space"]["size"]),
        "space_axes": np.array(world["space"]["axes"]),
        "aligned": np.array(aligned),
        "alignment_rotation": np.array(world["alignment"]["rotation"] if aligned else np.eye(3)),
        "alignment_offset": np.array(world["alignment"]["offset"] if aligned else np.zeros(3)),
        "skipped_frame": np.array([b["frame"] for b in bad], np.int64),
        "skipped_camera": np.array([b["camera"] for b in bad], dtype=str),
        "skipped_file": np.array([b["file"] for b in bad], dtype=str),
        "skipped_reason": np.array([b["reason"] for b in bad], dtype=str),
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
        "space": world["space"],
        "alignment": world["alignment"],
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
        "skipped": [
            {"frame": int(r["frame"]), "frame_id": int(r["frame_id"]), "views": [dict(v) for v in r["skipped"]]}
            for r in skipped
        ],
    }
    _atomic_write(js, lambda p: p.write_text(json.dumps(document, indent=1)))
    return npz, js
