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
  edges), frame ``i`` of the scene seed ``r``, one of ``rooms`` room seeds drawn per frame (the
  room's floor and wall textures; they are cached, which halves the time of a frame).

No camera is one of a packaged rig (Panoptic, Shelf, Campus), so every packaged rig, the example
user rig and any rig a user brings is unseen by a decoder trained on these frames. The sample's
``space_center`` / ``space_size`` is the capture space (:func:`people_space` of the people
area), so the query grid fills the room the people are in.

Views per sample vary. Samples are batched by **grouping by count**: the view count is drawn
per block of ``views_block`` consecutive indices, and :class:`~mvgformer.data.MultiViewDataModule`
sets ``views_block`` to the global batch (batch size x processes) and serves the set in order
(every frame is an independent draw, so order carries no information), so each process's batch
holds frames of one view count. A batch that mixes counts is refused with the counts named
(:func:`~mvgformer.data.collate_samples`).
"""

from __future__ import annotations

import math
from typing import Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from torch.utils.data import Dataset

from ...geometry import Rig
from .dataset import SyntheticMultiViewDataset, check_frame_index
from .renderer import RenderConfig
from .scene import PEOPLE_MARGIN, SceneConfig, people_space
from .viewpoints import random_camera

ANYRIG_STREAM = 0xA4121  # the rng stream of the rigs (the scenes use their own seeds)
VIEWS_STREAM = 0xB10C
ROOM_SEEDS = 10_000_000  # room seeds: 10^7 + 1000 x dataset seed + k, k < rooms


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
) -> Tuple[Rig, Tuple[float, float, float, float]]:
    """A random rig of ``num_views`` cameras around a random capture space.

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
        azimuth = yaw + arc * step + rng.uniform(-0.25, 0.25) * arc / num_views
        distance = half_diag * rng.uniform(1.05, 1.9)
        height = rng.uniform(300.0, 4500.0)
        centre = np.array([cx + distance * math.cos(azimuth), cy + distance * math.sin(azimuth), height])
        target = np.array(
            [cx + rng.uniform(-0.15, 0.15) * sx, cy + rng.uniform(-0.15, 0.15) * sy, rng.uniform(600.0, 1300.0)]
        )
        reach = math.degrees(2.0 * math.atan(half_diag / float(np.linalg.norm(target - centre))))
        fov = float(np.clip(reach * rng.uniform(0.9, 1.4), 35.0, 100.0))
        cameras.append(random_camera(rng, f"{name}_{k}", centre, target, fov))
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
        rooms: distinct room textures (room seeds) the frames draw from.
        views_block: consecutive frames that share their view count (set by the DataModule to
            the global batch size).
        input_size: network input (width, height). scene, render: as for
            :class:`SyntheticMultiViewDataset` (``scene.area`` is the sample's own).
        name: the ``dataset`` entry of ``meta``.
    """

    def __init__(
        self,
        num_frames: int = 4800,
        seed: int = 0,
        views_range: Sequence[int] = (3, 10),
        space_range: Sequence[float] = (3000.0, 12000.0),
        origin_range: float = 5000.0,
        rooms: int = 48,
        views_block: int = 1,
        input_size: Tuple[int, int] = (320, 192),
        scene: Optional[Union[SceneConfig, Mapping]] = None,
        render: Optional[Union[RenderConfig, Mapping]] = None,
        name: str = "anyrig",
    ) -> None:
        if int(num_frames) < 1:
            raise ValueError(f"any-rig dataset: num_frames must be >= 1, got {num_frames}")
        lo, hi = (int(v) for v in views_range)
        if not 1 <= lo <= hi:
            raise ValueError(f"any-rig dataset: views_range must be 1 <= min <= max, got {list(views_range)}")
        self.views_range = (lo, hi)
        self.space_range = _pair(space_range, "space_range", 1000.0)
        self.origin_range = float(origin_range)
        self.num_frames, self.seed = int(num_frames), int(seed)
        self.views_block = int(views_block)
        self.rooms = int(rooms)
        if self.rooms < 1:
            raise ValueError(f"any-rig dataset: rooms must be >= 1, got {rooms}")
        self.input_size = (int(input_size[0]), int(input_size[1]))
        scene = scene.__dict__ if isinstance(scene, SceneConfig) else dict(scene or {})
        if scene.get("area") is not None:
            raise ValueError("any-rig dataset: scene.area is drawn per sample; leave it unset")
        self.scene = {k: v for k, v in scene.items() if k != "area"}
        SceneConfig.from_dict(self.scene)  # fails early on a bad option
        self.render_config = render
        self.name = name

    def __len__(self) -> int:
        return self.num_frames

    def num_views(self, index: int) -> int:
        """Cameras of frame ``index`` (one count per block of ``views_block`` frames)."""
        block = check_frame_index(index, self.num_frames) // max(1, self.views_block)
        rng = np.random.default_rng([self.seed, VIEWS_STREAM, block])
        return int(rng.integers(self.views_range[0], self.views_range[1] + 1))

    def frame(self, index: int) -> SyntheticMultiViewDataset:
        """Frame ``index``'s rig and room as a one-frame synthetic dataset."""
        index = check_frame_index(index, self.num_frames)
        rng = np.random.default_rng([self.seed, ANYRIG_STREAM, index])
        rig, area = sample_anyrig(
            rng, self.num_views(index), self.space_range, self.origin_range, f"anyrig{self.seed}_{index}"
        )
        room_seed = ROOM_SEEDS + 1000 * self.seed + int(rng.integers(self.rooms))  # never an evaluation seed
        return SyntheticMultiViewDataset(
            rig=rig,
            num_frames=index + 1,
            seed=room_seed,
            input_size=self.input_size,
            scene={**self.scene, "area": area},
            render=self.render_config,
            name=self.name,
            sequence=f"synthetic_anyrig_s{self.seed}",
        )

    def __getitem__(self, index: int) -> dict:
        index = int(index)
        frame = self.frame(index)  # checks the index
        sample = frame[index]  # the people of rng([room seed, index])
        sample["meta"].update(arrangement=f"random{len(frame.cameras)}")
        return sample
