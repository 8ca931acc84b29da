"""Synthetic frames seen from many viewpoints: the packaged backbone's pre-training data.

A 2D backbone that is to serve any camera arrangement should not learn one rig's views. The
:class:`ViewpointMixDataset` interleaves frames from many *sources*, each a
:class:`~.dataset.SyntheticMultiViewDataset` of ``views`` cameras:

- every camera of the packaged rigs (Panoptic's 31 HD cameras, Shelf's 5, Campus' 3), cut into
  groups of ``views`` cameras (the last group of a rig wraps around to its first cameras);
- ``virtual_rigs`` rigs of ``views`` random virtual cameras around a capture space
  (:func:`virtual_rig`): distance, height, look-at point, field of view, image size, principal
  point, roll and lens distortion all drawn at random.

Frame ``i`` is frame ``i // S`` of source ``i % S`` (S sources), so any run of S consecutive
frames visits every source once. Source ``s`` of a mix with seed ``k`` renders the scenes of
dataset seed ``1000 k + s`` (its own room texture and people; a scene depends on the seed and
the rig, not on the cameras), so ``k = 1`` would show the people of the evaluation seed 1000
(conf/data/synthetic.yaml) from other viewpoints: use 0 or >= 2. Every sample has ``views``
views, so they batch like any other samples.
"""

from __future__ import annotations

import math
from typing import List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch.utils.data import Dataset

from ...geometry import Camera, CaptureSpace, Rig, load_rig
from .dataset import SyntheticMultiViewDataset, check_frame_index
from .renderer import RenderConfig
from .scene import SceneConfig

# image sizes (width, height) a virtual camera is drawn from: HD, 720p, Shelf, VGA, Campus
VIRTUAL_IMAGE_SIZES: Tuple[Tuple[int, int], ...] = ((1920, 1080), (1280, 720), (1032, 776), (640, 480), (360, 288))
VIRTUAL_SPACE = CaptureSpace((0.0, 0.0, 1000.0), (8000.0, 8000.0, 2000.0))


def look_at(center: np.ndarray, target: np.ndarray, roll: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
    """World-to-camera R (3, 3) and t (3,) of a camera at ``center`` looking at ``target``
    (OpenCV axes: x right, y down, z forward; world z up), rolled by ``roll`` radians about its
    optical axis."""
    forward = target - center
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-6:  # looking straight up or down
        right = np.array([1.0, 0.0, 0.0])
    right = right / np.linalg.norm(right)
    down = np.cross(forward, right)
    c, s = math.cos(roll), math.sin(roll)
    right, down = c * right + s * down, -s * right + c * down
    R = np.stack([right, down, forward])  # rows: camera axes in world coordinates
    return R, -R @ center


def random_camera(
    rng: np.random.Generator, name: str, centre: np.ndarray, target: np.ndarray, fov: Union[float, Tuple[float, float]]
) -> Camera:
    """A camera at ``centre`` looking at ``target`` with a horizontal field of view of ``fov``
    degrees (a (min, max) pair: drawn after the image size): up to +-6 deg of roll, an image
    size from :data:`VIRTUAL_IMAGE_SIZES`, the principal point within 3 % of the image centre,
    aspect 0.99-1.01 and radial distortion k1 in [-0.25, 0.05], k2 in [-0.05, 0.1] (drawn in
    this order from ``rng``)."""
    R, t = look_at(np.asarray(centre, float), np.asarray(target, float), rng.uniform(-0.1, 0.1))
    width, height = VIRTUAL_IMAGE_SIZES[int(rng.integers(len(VIRTUAL_IMAGE_SIZES)))]
    fov = rng.uniform(*fov) if isinstance(fov, tuple) else float(fov)
    focal = 0.5 * width / math.tan(0.5 * math.radians(fov))
    K = np.array(
        [
            [focal, 0.0, width * (0.5 + rng.uniform(-0.03, 0.03))],
            [0.0, focal * rng.uniform(0.99, 1.01), height * (0.5 + rng.uniform(-0.03, 0.03))],
            [0.0, 0.0, 1.0],
        ]
    )
    dist = np.array([rng.uniform(-0.25, 0.05), rng.uniform(-0.05, 0.1), 0.0, 0.0, 0.0])
    return Camera(name, K, R, t, dist, width, height)


def virtual_rig(seed: int, index: int, num_cameras: int, space: CaptureSpace = VIRTUAL_SPACE) -> Rig:
    """A rig of ``num_cameras`` random cameras around ``space`` (deterministic in (seed, index)).

    The cameras stand at azimuths spread evenly around the space centre (plus up to +-35 deg),
    2.5-8 m away horizontally, 0.3-4 m above the floor, look at a point within 0.6 m of the
    centre at 0.6-1.3 m height, with a horizontal field of view of 40-85 deg, an image size from
    :data:`VIRTUAL_IMAGE_SIZES`, the principal point within 3 % of the image centre, up to
    +-6 deg of roll and radial distortion k1 in [-0.25, 0.05], k2 in [-0.05, 0.1].
    """
    rng = np.random.default_rng([int(seed), 7919, int(index)])
    cx, cy, _ = space.center
    base = rng.uniform(0.0, 2.0 * math.pi)
    cameras: List[Camera] = []
    for k in range(int(num_cameras)):
        azimuth = base + 2.0 * math.pi * k / num_cameras + rng.uniform(-0.6, 0.6)
        distance = rng.uniform(2500.0, 8000.0)
        centre = np.array(
            [cx + distance * math.cos(azimuth), cy + distance * math.sin(azimuth), rng.uniform(300.0, 4000.0)]
        )
        target = np.array(
            [cx + rng.uniform(-600.0, 600.0), cy + rng.uniform(-600.0, 600.0), rng.uniform(600.0, 1300.0)]
        )
        cameras.append(random_camera(rng, f"virtual{index:03d}_{k}", centre, target, (40.0, 85.0)))
    return Rig(f"virtual{index:03d}", tuple(cameras), space)


def camera_groups(names: Sequence[str], size: int) -> List[List[str]]:
    """``names`` cut into groups of ``size``; the last group wraps around to the first names."""
    groups = []
    for start in range(0, len(names), size):
        groups.append([names[(start + k) % len(names)] for k in range(size)])
    return groups


class ViewpointMixDataset(Dataset):
    """Frames interleaved from every camera of the given rigs and from random virtual rigs.

    Args:
        rigs: packaged rig names whose every camera is used (grouped ``views`` at a time).
        views: cameras per sample (at most the smallest rig's camera count).
        virtual_rigs: number of random virtual rigs of ``views`` cameras each.
        num_frames: dataset length (frames over all sources). seed: dataset seed (each source
            gets its own, derived from it).
        input_size: network input (width, height). scene, render: as for
            :class:`SyntheticMultiViewDataset`, shared by every source.
    """

    def __init__(
        self,
        rigs: Sequence[str] = ("panoptic", "shelf", "campus"),
        views: int = 3,
        virtual_rigs: int = 32,
        num_frames: int = 100000,
        seed: int = 0,
        input_size: Tuple[int, int] = (320, 192),
        scene: Optional[Union[SceneConfig, Mapping]] = None,
        render: Optional[Union[RenderConfig, Mapping]] = None,
    ) -> None:
        views, num_frames = int(views), int(num_frames)
        if views < 1:
            raise ValueError(f"viewpoint mix: views must be >= 1, got {views}")
        if num_frames < 1:
            raise ValueError(f"viewpoint mix: num_frames must be >= 1, got {num_frames}")
        sources: List[Tuple[Rig, List[str]]] = []
        for name in rigs:
            rig = load_rig(str(name))
            if len(rig.cameras) < views:
                raise ValueError(
                    f"viewpoint mix: rig '{name}' has {len(rig.cameras)} cameras, fewer than views={views}"
                )
            sources += [(rig, group) for group in camera_groups(rig.camera_names, views)]
        for k in range(int(virtual_rigs)):
            rig = virtual_rig(seed, k, views)
            sources.append((rig, rig.camera_names))
        if not sources:
            raise ValueError("viewpoint mix: no rig and no virtual rig to draw frames from")
        per_source = math.ceil(num_frames / len(sources))
        self.sources = [
            SyntheticMultiViewDataset(
                rig=rig,
                cameras=names,
                arrangement=f"{rig.name}:{'+'.join(names)}",
                num_frames=per_source,
                seed=int(seed) * 1000 + s,
                input_size=input_size,
                scene=scene,
                render=render,
                name="viewpoint_mix",
            )
            for s, (rig, names) in enumerate(sources)
        ]
        self.num_frames = num_frames
        self.views = views

    def __len__(self) -> int:
        return self.num_frames

    def __getitem__(self, index: int) -> dict:
        index = check_frame_index(index, self.num_frames)
        s = index % len(self.sources)
        sample = self.sources[s][index // len(self.sources)]
        sample["frame_index"] = torch.tensor(index, dtype=torch.int64)  # unique over the mix
        return sample
