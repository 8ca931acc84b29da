"""Rig-randomized frames: every sample draws its own cameras, room and capture space.

A decoder that is to serve any camera rig should never see one rig twice. Sample ``i`` of an
:class:`AnyRigDataset` with seed ``s`` draws, from ``default_rng([s, 0xA4121, i])``
(:func:`sample_anyrig`):

- a capture space: a floor rectangle of ``space_range`` sides (default 3 to 12 m, each side on
  its own) centred anywhere within ``origin_range`` of the world origin, so nothing can depend
  on where the world origin lies;
- ``V`` cameras, ``V`` in ``views_range`` (default 3 to 10), around it: their azimuths span a
  random arc (a quarter of a turn to a full turn, starting at a random yaw about the vertical,
  so nothing can depend on the world's axes), horizontally 1.05-1.9 half-diagonals of the
  space away, 0.3-4.5 m high, looking at a point near the space centre with a field of view
  that frames the space (x0.9-1.4, within 35-100 deg), an image size of
  :data:`~.viewpoints.VIRTUAL_IMAGE_SIZES`, the principal point within 3 % of the image
  centre, up to +-6 deg of roll and radial distortion (:func:`~.viewpoints.random_camera`);
- the people: 1 to ``scene.max_people`` anywhere on the floor of the space (300 mm inside its
  edges), frame ``i`` of the room seed ``r``: one of ``rooms`` room seeds drawn per frame (the
  room's floor and wall textures; they are cached, which halves the time of a frame).

``V`` comes from ``default_rng([s, 0xB10C, i])`` (:meth:`AnyRigDataset.num_views`), so a frame
(its cameras, view count, room and people) depends on ``(s, i)`` alone: not on the batch size,
the number of processes or the order frames are read in.

Room ``k`` of dataset seed ``s`` is the scene seed ``2^62 + s * 2^32 + k`` (:func:`room_seed`):
one-to-one in ``(s, k)`` for ``0 <= s < 2^29`` and ``k < rooms <= 2^32``, so two any-rig sets
of different seeds never share a room and its people, whatever ``rooms`` is; and it lies above
every other synthetic seed (the evaluation sets' 1000 / 2000, the backbone mix's ``1000 k +
s``), so an any-rig frame never shows the people of an evaluation frame.

No drawn camera is a camera of a packaged rig (Panoptic, Shelf, Campus): a camera whose centre
lies within :data:`SAME_CAMERA_MM` of a packaged camera's centre while its optical axis is
within :data:`SAME_CAMERA_DEG` of that camera's axis is drawn again (:func:`packaged_twin`).
So the decoder trained on these frames never sees a packaged rig; each single test camera is
only ever approximated by nearby random ones. The sample's ``space_center`` / ``space_size``
is the capture space (:func:`people_space` of the people area), so the query grid fills the
room the people are in.

Views per sample vary. Samples are batched by **grouping by count**: the DataModule serves an
any-rig set through :class:`~mvgformer.data.grouped_batches.ViewCountBatchSampler`, which puts
only frames of one view count in a batch (:meth:`AnyRigDataset.view_counts`), shuffled per
epoch from the epoch and the seed, and gives each process a disjoint share of the batches. A
batch that mixes counts is refused with the counts named (:func:`~mvgformer.data.collate_samples`).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from torch.utils.data import Dataset

from ...geometry import Camera, Rig, available_rigs, load_rig
from .dataset import SyntheticMultiViewDataset, check_frame_index
from .renderer import RenderConfig
from .scene import PEOPLE_MARGIN, SceneConfig, people_space
from .viewpoints import random_camera

ANYRIG_STREAM = 0xA4121  # the rng stream of the rigs (the scenes use their own seeds)
VIEWS_STREAM = 0xB10C  # the rng stream of the view counts
ROOM_BASE = 1 << 62  # room seeds: ROOM_BASE + seed * 2^32 + k (room_seed)
MAX_SEED = 1 << 29  # dataset seeds 0 <= s < 2^29 keep room seeds below 2^63
MAX_ROOMS = 1 << 32
SAME_CAMERA_MM = 100.0  # a drawn camera this close to a packaged one ...
SAME_CAMERA_DEG = 2.0  # ... and looking the same way within this angle is drawn again
MAX_REDRAWS = 100


def room_seed(seed: int, k: int) -> int:
    """The scene seed of room ``k`` of the any-rig dataset seed ``seed`` (see the module
    docstring): ``2^62 + seed * 2^32 + k``, one-to-one in (seed, k)."""
    seed, k = int(seed), int(k)
    if not 0 <= seed < MAX_SEED or not 0 <= k < MAX_ROOMS:
        raise ValueError(f"any-rig dataset: room_seed needs 0 <= seed < 2^29 and 0 <= k < 2^32, got ({seed}, {k})")
    return ROOM_BASE + (seed << 32) + k


@lru_cache(maxsize=1)
def _packaged_poses() -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    """Names, centres (C, 3) mm and optical axes (C, 3) of every packaged rig's cameras."""
    cams = [(f"{rig}/{c.name}", c) for rig in available_rigs() for c in load_rig(rig).cameras]
    return (
        tuple(n for n, _ in cams),
        np.array([c.position for _, c in cams]),
        np.array([c.R[2] for _, c in cams]),
    )


def packaged_twin(
    camera: Camera,
    exclude: Optional[Sequence[Camera]] = None,
    tol_mm: float = SAME_CAMERA_MM,
    tol_deg: float = SAME_CAMERA_DEG,
) -> Optional[str]:
    """The name of the camera of ``exclude`` (default: every packaged rig's cameras) that
    ``camera`` duplicates (centre within ``tol_mm`` and optical axis within ``tol_deg``), or None."""
    if exclude is None:
        names, centres, axes = _packaged_poses()
    else:
        names = tuple(c.name for c in exclude)
        centres = np.array([c.position for c in exclude]).reshape(-1, 3)
        axes = np.array([c.R[2] for c in exclude]).reshape(-1, 3)
    near = np.linalg.norm(centres - camera.position, axis=1) < tol_mm
    same_way = axes @ camera.R[2] > math.cos(math.radians(tol_deg))
    hits = np.flatnonzero(near & same_way)
    return names[int(hits[0])] if hits.size else None


def _pair(value: Sequence[float], name: str, low: float) -> Tuple[float, float]:
    lo, hi = (float(v) for v in value)
    if not low <= lo <= hi:
        raise ValueError(f"any-rig dataset: {name} must be {low} <= min <= max, got {list(value)}")
    return lo, hi


def sample_anyrig(
    rng: np.random.Generator,
    num_views: int,
    space_range: Tuple[float, float] = (3000.0, 12000.0),
    origin_range: float = 5000.0,
    name: str = "anyrig",
    exclude: Optional[Sequence[Camera]] = None,
    distance_range: Tuple[float, float] = (1.05, 1.9),
    fov_range: Tuple[float, float] = (0.9, 1.4),
) -> Tuple[Rig, Tuple[float, float, float, float]]:
    """A random rig of ``num_views`` cameras around a random capture space.

    Each camera stands ``distance_range`` half-diagonals of the space away horizontally and
    its horizontal field of view is ``fov_range`` times the angle the space's half-diagonal
    subtends from it (clipped to 35-100 deg): these two set how large the people appear.

    A camera that duplicates one of ``exclude`` (default: the packaged rigs' cameras,
    :func:`packaged_twin`) is drawn again, from the same ``rng``.

    Returns:
        The rig (its ``space`` the capture space: centre z 800 mm, height 2 m) and the people
        area (x_min, x_max, y_min, y_max) mm, 300 mm inside the space's floor rectangle.
    """
    sx, sy = rng.uniform(space_range[0], space_range[1], 2)
    cx, cy = rng.uniform(-origin_range, origin_range, 2)
    yaw = rng.uniform(0.0, 2.0 * math.pi)
    arc = rng.uniform(0.5 * math.pi, 2.0 * math.pi)
    full = arc > 1.8 * math.pi  # spread over the whole turn without doubling the first azimuth
    half_diag = 0.5 * math.hypot(sx, sy)
    cameras = []
    for k in range(int(num_views)):
        step = k / num_views if full else k / max(1, num_views - 1)
        for _ in range(MAX_REDRAWS):
            azimuth = yaw + arc * step + rng.uniform(-0.25, 0.25) * arc / num_views
            distance = half_diag * rng.uniform(*distance_range)
            height = rng.uniform(300.0, 4500.0)
            centre = np.array([cx + distance * math.cos(azimuth), cy + distance * math.sin(azimuth), height])
            target = np.array(
                [cx + rng.uniform(-0.15, 0.15) * sx, cy + rng.uniform(-0.15, 0.15) * sy, rng.uniform(600.0, 1300.0)]
            )
            reach = math.degrees(2.0 * math.atan(half_diag / float(np.linalg.norm(target - centre))))
            fov = float(np.clip(reach * rng.uniform(*fov_range), 35.0, 100.0))
            camera = random_camera(rng, f"{name}_{k}", centre, target, fov)
            if packaged_twin(camera, exclude) is None:
                break
        else:
            raise RuntimeError(f"{name}: camera {k} duplicated an excluded camera {MAX_REDRAWS} times")
        cameras.append(camera)
    m = PEOPLE_MARGIN  # people stand this far inside the space, which people_space grows back
    area = (cx - sx / 2 + m, cx + sx / 2 - m, cy - sy / 2 + m, cy + sy / 2 - m)
    space = people_space(area)
    return Rig(name, tuple(cameras), space), area


class AnyRigDataset(Dataset):
    """Frames of random people seen by a random rig each (see the module docstring).

    Args:
        num_frames: dataset length. seed: dataset seed.
        views_range: (min, max) cameras per sample, inclusive.
        space_range: (min, max) side of the capture space's floor rectangle, mm.
        origin_range: the space centre lies within +-origin_range (x and y) of the origin, mm.
        distance_range: (min, max) horizontal camera distance, in half-diagonals of the space.
        fov_range: (min, max) field of view, in multiples of the angle the space's
            half-diagonal subtends (:func:`sample_anyrig`).
        rooms: distinct room textures (room seeds, :func:`room_seed`) the frames draw from
            (1 to 2^32).
        input_size: network input (width, height). scene, render: as for
            :class:`SyntheticMultiViewDataset` (``scene.area`` is the sample's own).
        name: the ``dataset`` entry of ``meta``.
        occlusion_labels: add ``joints_2d_seen`` to each sample (as
            :class:`SyntheticMultiViewDataset`).
    """

    def __init__(
        self,
        num_frames: int = 4800,
        seed: int = 0,
        views_range: Sequence[int] = (3, 10),
        space_range: Sequence[float] = (3000.0, 12000.0),
        origin_range: float = 5000.0,
        distance_range: Sequence[float] = (1.05, 1.9),
        fov_range: Sequence[float] = (0.9, 1.4),
        rooms: int = 48,
        input_size: Tuple[int, int] = (320, 192),
        scene: Optional[Union[SceneConfig, Mapping]] = None,
        render: Optional[Union[RenderConfig, Mapping]] = None,
        name: str = "anyrig",
        occlusion_labels: bool = False,
    ) -> None:
        if int(num_frames) < 1:
            raise ValueError(f"any-rig dataset: num_frames must be >= 1, got {num_frames}")
        lo, hi = (int(v) for v in views_range)
        if not 1 <= lo <= hi:
            raise ValueError(f"any-rig dataset: views_range must be 1 <= min <= max, got {list(views_range)}")
        self.views_range = (lo, hi)
        self.space_range = _pair(space_range, "space_range", 1000.0)
        self.origin_range = float(origin_range)
        self.distance_range = _pair(distance_range, "distance_range", 0.05)
        self.fov_range = _pair(fov_range, "fov_range", 0.05)
        self.num_frames, self.seed = int(num_frames), int(seed)
        if not 0 <= self.seed < MAX_SEED:
            raise ValueError(f"any-rig dataset: seed must be 0 <= seed < 2^29 (room seeds), got {seed}")
        self.rooms = int(rooms)
        if not 1 <= self.rooms <= MAX_ROOMS:
            raise ValueError(f"any-rig dataset: rooms must be 1 <= rooms <= 2^32, got {rooms}")
        self._view_counts: Optional[np.ndarray] = None
        self.input_size = (int(input_size[0]), int(input_size[1]))
        scene = scene.__dict__ if isinstance(scene, SceneConfig) else dict(scene or {})
        if scene.get("area") is not None:
            raise ValueError("any-rig dataset: scene.area is drawn per sample; leave it unset")
        self.scene = {k: v for k, v in scene.items() if k != "area"}
        SceneConfig.from_dict(self.scene)  # fails early on a bad option
        self.render_config = render
        self.name = name
        self.occlusion_labels = bool(occlusion_labels)

    def __len__(self) -> int:
        return self.num_frames

    def num_views(self, index: int) -> int:
        """Cameras of frame ``index``: drawn from ``default_rng([seed, 0xB10C, index])`` alone."""
        index = check_frame_index(index, self.num_frames)
        rng = np.random.default_rng([self.seed, VIEWS_STREAM, index])
        return int(rng.integers(self.views_range[0], self.views_range[1] + 1))

    def view_counts(self) -> np.ndarray:
        """The view count of every frame, (N,) int64 (:meth:`num_views`; computed once), by
        which :class:`~mvgformer.data.grouped_batches.ViewCountBatchSampler` groups batches."""
        if self._view_counts is None:
            self._view_counts = np.array([self.num_views(i) for i in range(self.num_frames)], dtype=np.int64)
        return self._view_counts

    def frame(self, index: int) -> SyntheticMultiViewDataset:
        """Frame ``index``'s rig and room as a one-frame synthetic dataset."""
        index = check_frame_index(index, self.num_frames)
        rng = np.random.default_rng([self.seed, ANYRIG_STREAM, index])
        rig, area = sample_anyrig(
            rng,
            self.num_views(index),
            self.space_range,
            self.origin_range,
            f"anyrig{self.seed}_{index}",
            distance_range=self.distance_range,
            fov_range=self.fov_range,
        )
        return SyntheticMultiViewDataset(
            rig=rig,
            num_frames=index + 1,
            seed=room_seed(self.seed, int(rng.integers(self.rooms))),
            input_size=self.input_size,
            scene={**self.scene, "area": area},
            render=self.render_config,
            name=self.name,
            sequence=f"synthetic_anyrig_s{self.seed}",
            occlusion_labels=self.occlusion_labels,
        )

    def __getitem__(self, index: int) -> dict:
        index = int(index)
        frame = self.frame(index)  # checks the index
        sample = frame[index]  # the people of rng([room seed, index])
        sample["meta"].update(arrangement=f"random{len(frame.cameras)}")
        return sample
