"""CMU Panoptic in its official layout (``docs/protocol.md`` section 3.1), as a map-style Dataset.

Layout under ``root``::

    <seq>/calibration_<seq>.json
    <seq>/hdPose3d_stage1_coco19/body3DScene_XXXXXXXX.json    (8-digit HD frame number)
    <seq>/hdImgs/00_NN/00_NN_XXXXXXXX.jpg

Per sequence: the annotation files are sorted and every ``interval``-th is kept
(``i % interval == 0``; published: 3 for training, 12 for validation), *then* bodies whose
root (mid-hip) is not visible are dropped and frames left without bodies are dropped. A joint
is visible when its score is > 0.1. ``joints19`` (coco19, cm, Panoptic axes) becomes
panoptic15 by joint name, in mm and internal axes ``(x, y, z) -> (x, z, -y)``. Cameras come from
the sequence's calibration file (HD cameras), image sizes from its ``resolution`` fields.

Views are in the arrangement's order (the published code used calibration-file order; the model
is view-permutation invariant). The parsed annotations are cached per sequence
(:mod:`.index_cache`); image existence is checked on every construction: a missing image is an
error naming the file, or with ``skip_missing=True`` its frame is left out and counted in a
warning.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch.utils.data import Dataset

from ..geometry import (
    COCO19,
    PANOPTIC15,
    Camera,
    conversion_indices,
    load_rig,
    read_panoptic_calibration,
    stack_cameras,
)
from ..geometry.affine import get_affine
from ..geometry.camera import select_cameras
from ..geometry.formats.panoptic import PANOPTIC_AXES, PANOPTIC_CM_TO_MM
from .arrangements import Arrangement, ArrangementSpec, load_arrangement
from .augment import Augmentation
from .images import load_views
from .index_cache import DatasetError, IndexCache, cache_key, digest, file_listing
from .sample import assemble_sample

ANNOTATION_DIR = "hdPose3d_stage1_coco19"
IMAGE_DIR = "hdImgs"
VIS_THRESHOLD = 0.1
INDEX_VERSION = 1

TRAIN_SEQUENCES = (
    "160422_ultimatum1",
    "160224_haggling1",
    "160226_haggling1",
    "161202_haggling1",
    "160906_ian1",
    "160906_ian2",
    "160906_ian3",
    "160906_band1",
    "160906_band2",
)
VALIDATION_SEQUENCES = ("160906_pizza1", "160422_haggling1", "160906_ian5", "160906_band4")

_COCO_TO_PANOPTIC, _ = conversion_indices(COCO19, PANOPTIC15)
_COCO_TO_PANOPTIC = _COCO_TO_PANOPTIC.numpy()


def _frame_number(path: Path) -> int:
    tail = path.stem.rsplit("_", 1)[-1]
    if not tail.isdigit():
        raise DatasetError(f"{path}: cannot read the frame number from the file name (body3DScene_XXXXXXXX.json)")
    return int(tail)


def annotation_files(seq_dir: Path) -> List[Path]:
    """The sorted ``body3DScene_*.json`` files of a sequence."""
    folder = seq_dir / ANNOTATION_DIR
    if not folder.is_dir():
        raise FileNotFoundError(f"annotation folder not found: {folder}")
    return sorted(
        folder / e.name for e in os.scandir(folder) if e.name.startswith("body3DScene_") and e.name.endswith(".json")
    )


def read_bodies(path: Path, vis_threshold: float = VIS_THRESHOLD) -> Tuple[np.ndarray, np.ndarray]:
    """The bodies of one annotation file with a visible root.

    Returns:
        poses (N, 15, 3) float64 mm, internal axes; vis (N, 15) bool (score > vis_threshold).
    Raises:
        DatasetError: empty, corrupt or malformed file (the message names it).
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc})") from None
    if not text.strip():
        raise DatasetError(f"{path}: annotation file is empty")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("bodies"), list):
        raise DatasetError(f"{path}: expected an object with a list field 'bodies'")
    poses, vis = [], []
    for k, body in enumerate(data["bodies"]):
        try:
            joints = np.asarray(body["joints19"], dtype=np.float64).reshape(-1, 4)  # (19, 4) x y z score, cm
        except (KeyError, TypeError, ValueError):
            raise DatasetError(f"{path}: body #{k}: field 'joints19' must be a list of 19 x 4 numbers") from None
        if len(joints) != COCO19.num_joints or not np.isfinite(joints).all():
            raise DatasetError(f"{path}: body #{k}: 'joints19' must hold 19 x 4 finite numbers, got {joints.size}")
        joints = joints[_COCO_TO_PANOPTIC]  # (15, 4) panoptic15 order
        v = joints[:, 3] > vis_threshold
        if not v[PANOPTIC15.root]:
            continue  # the root is not visible: the person is dropped
        poses.append(joints[:, :3] @ PANOPTIC_AXES * PANOPTIC_CM_TO_MM)  # (x, z, -y) mm
        vis.append(v)
    if not poses:
        return np.zeros((0, PANOPTIC15.num_joints, 3)), np.zeros((0, PANOPTIC15.num_joints), bool)
    return np.stack(poses), np.stack(vis)


def build_sequence_index(files: Sequence[Path], interval: int, vis_threshold: float) -> Dict[str, np.ndarray]:
    """Sample every ``interval``-th file, parse, drop empty frames.

    Returns:
        ``frames`` (N,) HD frame numbers, ``counts`` (N,) persons per frame, ``poses``
        (M, 15, 3) mm and ``vis`` (M, 15) with M = counts.sum(), ``sampled`` () files sampled.
    """
    frames, counts, poses, vis = [], [], [], []
    sampled = files[::interval]  # i % interval == 0, before dropping empty frames
    for path in sampled:
        p, v = read_bodies(path, vis_threshold)
        if len(p) == 0:
            continue
        frames.append(_frame_number(path))
        counts.append(len(p))
        poses.append(p)
        vis.append(v)
    J = PANOPTIC15.num_joints
    return {
        "frames": np.asarray(frames, np.int64),
        "counts": np.asarray(counts, np.int64),
        "poses": np.concatenate(poses) if poses else np.zeros((0, J, 3)),
        "vis": np.concatenate(vis) if vis else np.zeros((0, J), bool),
        "sampled": np.asarray(len(sampled), np.int64),
    }


@dataclass
class _Sequence:
    name: str
    directory: Path
    cameras: List[Camera]
    tensors: Dict[str, torch.Tensor]  # float64 K, R, t, dist, image_size (V, ...)
    affines: np.ndarray  # (V, 3, 3)


class PanopticDataset(Dataset):
    """CMU Panoptic frames of a list of sequences, seen by a camera arrangement.

    Args:
        root: the folder holding the sequence folders.
        sequences: sequence names (published lists: :data:`TRAIN_SEQUENCES`, :data:`VALIDATION_SEQUENCES`).
        interval: keep every ``interval``-th annotation file (published 3 train, 12 validation).
        cameras: the arrangement: a name of ``conf/cameras`` (``"CMU0"``), a list of camera
            names (``"00_03"``), or a mapping (see :mod:`.arrangements`).
        arrangement: the arrangement's name in ``meta`` (default: the arrangement's own name).
        input_size: network input (width, height).
        vis_threshold: a joint is visible when its score is above this (published 0.1).
        skip_missing: leave out frames with missing images (counted in a warning) instead of raising.
        space: capture space ``{center, size}`` mm (default: the packaged ``panoptic`` rig's).
        augment: optional :class:`~.augment.Augmentation` (or its fields); off by default.
        cache_dir, use_cache: the index cache folder (default :func:`~.index_cache.default_cache_dir`), on/off.
        name: the ``dataset`` entry of ``meta``.
    Sample: the data contract with J = 15 and P = persons in the frame (see ``docs/design.md``).
    """

    def __init__(
        self,
        root: Union[str, os.PathLike],
        sequences: Union[str, Sequence[str]] = VALIDATION_SEQUENCES,
        interval: int = 12,
        cameras: ArrangementSpec = "CMU0",
        arrangement: Optional[str] = None,
        input_size: Tuple[int, int] = (960, 512),
        vis_threshold: float = VIS_THRESHOLD,
        skip_missing: bool = False,
        space: Optional[Mapping] = None,
        augment: Optional[Union[Augmentation, Mapping]] = None,
        cache_dir: Optional[Union[str, os.PathLike]] = None,
        use_cache: bool = True,
        name: str = "panoptic",
    ) -> None:
        self.root = Path(root).expanduser()
        self.sequences = [sequences] if isinstance(sequences, str) else [str(s) for s in sequences]
        if not self.sequences:
            raise ValueError("panoptic: no sequences given")
        if int(interval) < 1:
            raise ValueError(f"panoptic: interval must be >= 1, got {interval}")
        self.interval = int(interval)
        self.vis_threshold = float(vis_threshold)
        self.arrangement_spec: Arrangement = load_arrangement(cameras)
        self.arrangement = arrangement or self.arrangement_spec.name
        self.input_size = (int(input_size[0]), int(input_size[1]))
        self.augment = Augmentation.from_dict(augment)
        space = (
            space
            if space is not None
            else {"center": load_rig("panoptic").space.center, "size": load_rig("panoptic").space.size}
        )
        self.space = (tuple(float(v) for v in space["center"]), tuple(float(v) for v in space["size"]))
        self.name = name
        self.cache = IndexCache(cache_dir, enabled=use_cache)

        self._seqs: List[_Sequence] = []
        parts = []
        for seq in self.sequences:
            self._seqs.append(self._load_cameras(seq))
            parts.append(self._load_index(seq))
        self._build_frames(parts, bool(skip_missing))

    # ------------------------------------------------------------------ construction
    def _load_cameras(self, seq: str) -> _Sequence:
        directory = self.root / seq
        calib = directory / f"calibration_{seq}.json"
        available = read_panoptic_calibration(calib)
        names = self.arrangement_spec.select([c.name for c in available], where=f"panoptic sequence '{seq}' ({calib})")
        cams = select_cameras(available, names, where=str(calib))
        affines = np.stack([get_affine(c.image_size, self.input_size) for c in cams])  # (V, 3, 3)
        return _Sequence(seq, directory, cams, stack_cameras(cams, torch.float64), affines)

    def _load_index(self, seq: str) -> Dict[str, np.ndarray]:
        directory = self.root / seq
        files = annotation_files(directory)
        config = {
            "format": "panoptic",
            "version": INDEX_VERSION,
            "interval": self.interval,
            "vis_threshold": self.vis_threshold,
        }
        key = cache_key(file_listing(files, directory), config)
        name = f"panoptic-{digest(str(directory.resolve()))[:12]}-i{self.interval}"
        arrays, _ = self.cache.get_or_build(
            name, key, lambda: build_sequence_index(files, self.interval, self.vis_threshold)
        )
        return arrays

    def image_paths(self, seq: int, frame: int) -> List[Path]:
        """The V image files of a frame of sequence number ``seq``."""
        s = self._seqs[seq]
        return [s.directory / IMAGE_DIR / c.name / f"{c.name}_{frame:08d}.jpg" for c in s.cameras]

    def _build_frames(self, parts: List[Dict[str, np.ndarray]], skip_missing: bool) -> None:
        seq_ids, frames, poses, vis = [], [], [], []
        dropped, first_missing, total = 0, None, 0
        for s, arrays in enumerate(parts):
            seq = self._seqs[s]
            existing = []
            for cam in seq.cameras:
                folder = seq.directory / IMAGE_DIR / cam.name
                existing.append(set(os.listdir(folder)) if folder.is_dir() else set())
            starts = np.concatenate([[0], np.cumsum(arrays["counts"])])
            for i, frame in enumerate(arrays["frames"].tolist()):
                total += 1
                missing = [c for c, have in zip(seq.cameras, existing) if f"{c.name}_{frame:08d}.jpg" not in have]
                if missing:
                    dropped += 1
                    if first_missing is None:
                        first_missing = (
                            seq.directory / IMAGE_DIR / missing[0].name / f"{missing[0].name}_{frame:08d}.jpg"
                        )
                    continue
                seq_ids.append(s)
                frames.append(frame)
                poses.append(arrays["poses"][starts[i] : starts[i + 1]])
                vis.append(arrays["vis"][starts[i] : starts[i + 1]])
        if dropped and not skip_missing:
            raise FileNotFoundError(
                f"image not found: {first_missing} ({dropped} of {total} frames miss images of arrangement "
                f"'{self.arrangement}'; set data.skip_missing=true to leave such frames out)"
            )
        if dropped:
            warnings.warn(
                f"panoptic: skipped {dropped} of {total} frames with missing images (first: {first_missing})",
                stacklevel=3,
            )
        self.skipped = dropped
        if not frames:
            raise DatasetError(f"panoptic: no usable frame in sequences {self.sequences} under {self.root}")
        self._seq = np.asarray(seq_ids, np.int64)
        self._frame = np.asarray(frames, np.int64)
        counts = np.asarray([len(p) for p in poses], np.int64)
        self._offsets = np.concatenate([[0], np.cumsum(counts)])
        self._poses = np.concatenate(poses)  # (M, 15, 3) float64
        self._vis = np.concatenate(vis)  # (M, 15)

    # ------------------------------------------------------------------ access
    @property
    def camera_names(self) -> List[str]:
        return list(self.arrangement_spec.cameras)

    @property
    def cache_hits(self) -> int:
        """How many sequences were read from the index cache."""
        return self.cache.hits

    def frame_ids(self) -> List[Tuple[str, int]]:
        """(sequence, HD frame number) of every sample, in order."""
        return [(self.sequences[s], int(f)) for s, f in zip(self._seq, self._frame)]

    def __len__(self) -> int:
        return len(self._frame)

    def __getitem__(self, index: int) -> dict:
        index = int(index)
        if not 0 <= index < len(self):
            raise IndexError(f"panoptic: index {index} out of range [0, {len(self)})")
        s, frame = int(self._seq[index]), int(self._frame[index])
        seq = self._seqs[s]
        a, b = self._offsets[index], self._offsets[index + 1]
        poses = torch.from_numpy(self._poses[a:b])  # (P, 15, 3)
        vis = torch.from_numpy(self._vis[a:b])  # (P, 15)
        sizes = [c.image_size for c in seq.cameras]
        images, affines = load_views(self.image_paths(s, frame), seq.affines, self.input_size, sizes, self.augment)
        meta = {
            "dataset": self.name,
            "sequence": seq.name,
            "frame": frame,
            "camera_names": self.camera_names,
            "arrangement": self.arrangement,
            "num_persons": int(b - a),
        }
        return assemble_sample(
            images, seq.tensors, affines, poses, vis, torch.ones(b - a, dtype=torch.bool), self.space, index, meta
        )
