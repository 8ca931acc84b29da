"""Scenes: rigs, where people may stand, and random multi-person frames.

A frame is deterministic given ``(seed, index)``: everything is drawn from
``numpy.random.default_rng([seed, index])``. People stand on the floor (z = ``floor_z``) with
their mid-hip inside the rig's *placement area*, which depends on the rig, never on the
arrangement, so every arrangement of a rig sees the same distribution of scenes:

- packaged rigs use the areas people occupy in the real recordings (:data:`RIG_AREAS`):
  Panoptic the 3 x 3 m centre of the dome, Shelf the VoxelPose synthetic range
  x in [-1000, 2000], y in [-1600, 1600] (``docs/protocol.md`` section 3.3), Campus the
  lawn seen fully by its three cameras;
- any other rig uses the floor cells of its capture space (shrunk by a margin) from which a
  standing person is fully seen by at least ``min_views`` cameras (default: 60 % of the best
  cell's count).
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import cv2
import numpy as np
import torch

from ...geometry import (
    PANOPTIC15,
    CalibrationError,
    Camera,
    CaptureSpace,
    Rig,
    available_rigs,
    in_image,
    load_calibration,
    load_rig,
    project_points,
    stack_cameras,
)
from ...geometry.calibration import FORMATS, axes_meeting_point
from .skeleton import DEFAULT_POSTURE_WEIGHTS, POSTURES, Body, sample_body

NUM_JOINTS = PANOPTIC15.num_joints
ROOT = PANOPTIC15.root


@dataclass(frozen=True)
class SceneConfig:
    """How frames are populated.

    Attributes:
        max_people, min_people: persons per frame, drawn uniformly in [min_people, max_people]
            (fewer when the area is too crowded to place them apart).
        min_root_distance: minimum horizontal distance between two mid-hips, mm.
        min_body_gap: minimum horizontal distance between any points of two bodies, mm.
        height_range: body height range, mm. posture_weights: relative frequency of postures.
        floor_z: floor height, mm. area: optional (x_min, x_max, y_min, y_max) placement
            rectangle, mm, instead of the rig's default area. min_views: cameras that must see
            a position of the automatic area (None: 60 % of the best position's count); setting
            it selects the automatic area for the packaged rigs too.
            margin: shrink of the capture space for the automatic area, mm.
            min_camera_distance: roots stay this far (horizontally, mm) from every camera.
        unannotated_joint_prob: probability that a joint (never the root) is marked not
            annotated, to exercise visibility handling. max_tries: placement attempts per person.
    """

    max_people: int = 5
    min_people: int = 1
    min_root_distance: float = 800.0
    min_body_gap: float = 200.0
    height_range: Tuple[float, float] = (1500.0, 1950.0)
    posture_weights: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_POSTURE_WEIGHTS))
    floor_z: float = 0.0
    area: Optional[Tuple[float, float, float, float]] = None
    min_views: Optional[int] = None
    margin: float = 300.0
    min_camera_distance: float = 1000.0
    unannotated_joint_prob: float = 0.0
    max_tries: int = 50

    def __post_init__(self) -> None:
        if int(self.max_people) < 1:
            raise ValueError(f"scene: max_people must be >= 1, got {self.max_people}")
        if not 1 <= int(self.min_people) <= int(self.max_people):
            raise ValueError(f"scene: min_people must be in [1, max_people={self.max_people}], got {self.min_people}")
        lo, hi = (float(v) for v in self.height_range)
        if not 0 < lo <= hi:
            raise ValueError(f"scene: height_range must be 0 < min <= max (mm), got {self.height_range}")
        if self.min_root_distance < 0 or self.min_body_gap < 0:
            raise ValueError("scene: min_root_distance and min_body_gap must be >= 0")
        if not 0.0 <= self.unannotated_joint_prob < 1.0:
            raise ValueError(f"scene: unannotated_joint_prob must be in [0, 1), got {self.unannotated_joint_prob}")
        unknown = sorted(set(self.posture_weights) - set(POSTURES))
        if unknown:
            raise ValueError(f"scene: unknown posture(s) {unknown}; known: {list(POSTURES)}")
        if self.area is not None and not (
            len(self.area) == 4 and self.area[0] < self.area[1] and self.area[2] < self.area[3]
        ):
            raise ValueError(f"scene: area must be (x_min, x_max, y_min, y_max) with min < max, got {self.area}")
        object.__setattr__(self, "max_people", int(self.max_people))
        object.__setattr__(self, "min_people", int(self.min_people))
        object.__setattr__(self, "height_range", (lo, hi))
        object.__setattr__(self, "posture_weights", dict(self.posture_weights))

    @classmethod
    def from_dict(cls, values: Optional[Mapping] = None) -> "SceneConfig":
        """Build from a plain mapping (e.g. a Hydra node); unknown keys raise."""
        values = dict(values or {})
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"scene: unknown option(s) {unknown}; known: {sorted(known)}")
        for key in ("height_range", "area"):
            if values.get(key) is not None:
                values[key] = tuple(float(v) for v in values[key])
        return cls(**values)


@dataclass(frozen=True)
class Appearance:
    """Per-person colours (RGB, 0-255) and clothing cut."""

    skin: Tuple[float, float, float]
    hair: Tuple[float, float, float]
    top: Tuple[float, float, float]
    bottom: Tuple[float, float, float]
    shoes: Tuple[float, float, float]
    long_sleeves: bool
    shorts: bool
    side_shade: float  # left parts x (1 + side_shade), right parts x (1 - side_shade)


@dataclass(frozen=True)
class Person:
    body: Body
    appearance: Appearance
    joints_vis: np.ndarray  # (15,) bool, annotated joints


@dataclass(frozen=True)
class Scene:
    """One frame: its persons and where it came from."""

    seed: int
    index: int
    persons: Tuple[Person, ...]

    @property
    def num_persons(self) -> int:
        return len(self.persons)

    def joints(self) -> np.ndarray:
        """(P, 15, 3) Panoptic joints, mm."""
        return np.stack([p.body.joints for p in self.persons]) if self.persons else np.zeros((0, NUM_JOINTS, 3))

    def joints_vis(self) -> np.ndarray:
        """(P, 15) bool, annotated joints."""
        return np.stack([p.joints_vis for p in self.persons]) if self.persons else np.zeros((0, NUM_JOINTS), bool)


# ----------------------------------------------------------------------------- rigs
def resolve_rig(
    rig: Union[str, Path, Rig],
    image_size: Optional[Tuple[int, int]] = None,
    space: Optional[Union[CaptureSpace, Mapping]] = None,
) -> Rig:
    """A rig from a packaged name (``panoptic``, ``shelf``, ``campus``), a calibration file or a Rig.

    Args:
        rig: the rig.
        image_size: (width, height), needed for a Shelf / Campus format calibration file.
        space: capture space (a CaptureSpace or a mapping with ``center`` and ``size``); by
            default the packaged one, or for a file an 8 x 8 x 2 m box around the point closest
            to all optical axes.
    """
    if isinstance(space, Mapping):
        space = CaptureSpace(tuple(float(v) for v in space["center"]), tuple(float(v) for v in space["size"]))
    if isinstance(rig, Rig):
        return rig if space is None else Rig(rig.name, rig.cameras, space)
    name = str(rig)
    if name in available_rigs() and not Path(name).is_file():
        packaged = load_rig(name)
        return packaged if space is None else Rig(packaged.name, packaged.cameras, space)
    path = Path(name).expanduser()
    if not path.exists():
        raise CalibrationError(
            f"rig '{name}': no such calibration file (packaged rigs: {available_rigs()}; a user rig is a "
            f"calibration file of any supported format: {', '.join(FORMATS)})"
        )
    cameras = load_calibration(path, "auto", tuple(image_size) if image_size is not None else None)
    return Rig(name=path.stem, cameras=tuple(cameras), space=space or _default_space(cameras))


def _default_space(cameras: Sequence[Camera]) -> CaptureSpace:
    """A 2 m high box centred (in x, y) on the least-squares meeting point of the optical axes,
    8 x 8 m or, for a rig whose cameras spread wider, as wide as their horizontal spread (at
    most 24 m)."""
    point = axes_meeting_point(cameras)
    positions = np.array([c.position[:2] for c in cameras])
    spread = positions.max(0) - positions.min(0) if len(cameras) > 1 else np.zeros(2)
    sx, sy = (float(np.clip(v, 8000.0, 24000.0)) for v in spread)
    return CaptureSpace((float(point[0]), float(point[1]), 1000.0), (sx, sy, 2000.0))


# ----------------------------------------------------------------------------- placement
@dataclass(frozen=True)
class PlacementArea:
    """Floor cells where a root may be placed: lower-left corners (N, 2) and cell size (2,), mm.

    Positions closer than ``keep_out_radius`` (horizontally) to a camera centre of
    ``keep_out`` (C, 2) are avoided.
    """

    corners: np.ndarray
    cell: np.ndarray
    keep_out: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    keep_out_radius: float = 0.0

    def sample(self, rng: np.random.Generator, tries: int = 100) -> Tuple[float, float]:
        for _ in range(tries):
            k = int(rng.integers(len(self.corners)))
            xy = self.corners[k] + rng.uniform(0.0, 1.0, size=2) * self.cell
            if len(self.keep_out) == 0 or np.linalg.norm(self.keep_out - xy, axis=1).min() >= self.keep_out_radius:
                break
        return float(xy[0]), float(xy[1])

    @property
    def bounds(self) -> Tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the cells, mm."""
        lo, hi = self.corners.min(0), self.corners.max(0) + self.cell
        return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


# Probe points of a standing person relative to its floor position (mm).
_PROBES = np.array([[0, 0, 50], [0, 0, 1900], [350, 0, 1000], [-350, 0, 1000], [0, 350, 1000], [0, -350, 1000]], float)


# Where people stand in the real recordings, (x_min, x_max, y_min, y_max) mm.
RIG_AREAS: Dict[str, Tuple[float, float, float, float]] = {
    "panoptic": (-1500.0, 1500.0, -1500.0, 1500.0),
    "shelf": (-1000.0, 2000.0, -1600.0, 1600.0),
    "campus": (0.0, 4000.0, 3000.0, 7000.0),
}


def placement_area(rig: Rig, config: SceneConfig, cell: float = 100.0) -> PlacementArea:
    """The placement area: ``config.area``, else the packaged rig's area, else the well-seen cells."""
    area = config.area
    if area is None and config.min_views is None and rig.name in RIG_AREAS and _is_packaged(rig):
        area = RIG_AREAS[rig.name]
    if area is not None:
        x0, x1, y0, y1 = area
        corners, size = np.array([[x0, y0]]), np.array([x1 - x0, y1 - y0])
    else:
        visible = _visible_area(rig, float(config.floor_z), config.min_views, float(config.margin), float(cell))
        corners, size = visible.corners, visible.cell
    centres = np.array([c.position[:2] for c in rig.cameras])
    return PlacementArea(corners, size, centres, float(config.min_camera_distance))


@lru_cache(maxsize=16)
def _visible_area(rig: Rig, floor_z: float, min_views: Optional[int], margin: float, cell: float) -> PlacementArea:
    """Cells of the shrunk capture space from which all probes of a standing person project
    inside the image (2 % margin) of at least ``min_views`` cameras; when the cameras surround
    the capture-space centre, only cells ``margin`` inside the hull of the camera centres.
    Cached per rig object."""
    cx, cy, _ = rig.space.center
    sx, sy, _ = rig.space.size
    xs = np.arange(cx - sx / 2 + margin, cx + sx / 2 - margin - cell + 1e-6, cell)
    ys = np.arange(cy - sy / 2 + margin, cy + sy / 2 - margin - cell + 1e-6, cell)
    corners = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)  # (N, 2)
    centres = np.concatenate([corners + cell / 2, np.full((len(corners), 1), floor_z)], 1)  # (N, 3)
    probes = torch.from_numpy((centres[:, None, :] + _PROBES[None]).reshape(-1, 3))  # (N * 6, 3)
    cams = stack_cameras(rig.cameras, torch.float64)
    uv, depth = project_points(probes[None], cams["K"], cams["R"], cams["t"], cams["dist"])  # (V, N*6, 2)
    shrink = cams["image_size"] * 0.02  # (V, 2)
    inside = in_image(uv - shrink[:, None], depth, cams["image_size"] - 2 * shrink)  # (V, N*6)
    seen = inside.view(len(rig.cameras), len(corners), len(_PROBES)).all(-1).sum(0)  # (N,)
    needed = max(1, math.ceil(0.6 * int(seen.max()))) if min_views is None else int(min_views)
    keep = (seen >= needed).numpy()
    hull = cv2.convexHull(np.array([c.position[:2] for c in rig.cameras], np.float32))
    if len(rig.cameras) >= 3 and cv2.pointPolygonTest(hull, (float(cx), float(cy)), False) > 0:
        inside = [cv2.pointPolygonTest(hull, (float(x), float(y)), True) >= margin for x, y in centres[:, :2]]
        keep &= np.array(inside)
    if not keep.any():
        raise ValueError(
            f"rig '{rig.name}': no floor position of the capture space is fully seen by {needed} of its "
            f"{len(rig.cameras)} cameras; set scene.area or a lower scene.min_views"
        )
    return PlacementArea(corners[keep], np.array([cell, cell]))


def _is_packaged(rig: Rig) -> bool:
    """Whether the rig's cameras are (a subset of) the packaged rig of the same name."""
    if rig.name not in available_rigs():
        return False
    packaged = {c.name: c for c in load_rig(rig.name).cameras}
    return all(c.name in packaged and (c is packaged[c.name] or c.equals(packaged[c.name])) for c in rig.cameras)


PEOPLE_MARGIN = 300.0  # the capture space reaches this far (mm) beyond the people area
PEOPLE_SPACE_Z = (800.0, 2000.0)  # centre above the floor and height of a capture space, mm


def people_space(area: Tuple[float, float, float, float], floor_z: float = 0.0) -> CaptureSpace:
    """The capture space of people standing in ``area`` (x_min, x_max, y_min, y_max) mm: the
    rectangle grown by :data:`PEOPLE_MARGIN` on each side, 2 m high, centred 800 mm above the
    floor (for Panoptic's 3 x 3 m people area: centre (0, 0, 800), size (3600, 3600, 2000))."""
    x0, x1, y0, y1 = (float(v) for v in area)
    m = PEOPLE_MARGIN
    centre = (0.5 * (x0 + x1), 0.5 * (y0 + y1), float(floor_z) + PEOPLE_SPACE_Z[0])
    return CaptureSpace(centre, (x1 - x0 + 2 * m, y1 - y0 + 2 * m, PEOPLE_SPACE_Z[1]))


def footprint_space(cameras: Sequence[Camera], floor_z: float = 0.0) -> CaptureSpace:
    """A rig's own capture space from its calibration alone: :func:`people_space` of the floor
    cells that its cameras see well (:func:`placement_area` of the automatic area, searched in
    the rig's default box). The rule of a user rig's suite set and of predict's ``space=auto``."""
    rig = Rig("footprint", tuple(cameras), _default_space(cameras))
    return people_space(placement_area(rig, SceneConfig(floor_z=floor_z)).bounds, floor_z)


# ----------------------------------------------------------------------------- appearance
_SKIN = np.array(
    [[255, 224, 196], [241, 194, 150], [224, 172, 125], [198, 134, 90], [141, 85, 56], [92, 56, 40]], float
)
_HAIR = np.array([[20, 16, 14], [60, 40, 28], [110, 75, 45], [205, 170, 110], [160, 160, 160], [150, 70, 35]], float)
_TROUSERS = np.array([[50, 70, 120], [30, 30, 34], [180, 160, 120], [110, 110, 115], [70, 90, 60]], float)


def _hsv(rng: np.random.Generator, s: Tuple[float, float], v: Tuple[float, float]) -> np.ndarray:
    r, g, b = colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(*s), rng.uniform(*v))
    return np.array([r, g, b]) * 255


def sample_appearance(rng: np.random.Generator) -> Appearance:
    """Random skin, hair and clothing colours; clothing cut; the left / right shade."""

    def jit(c: np.ndarray, amount: float) -> Tuple[float, float, float]:
        return tuple(float(v) for v in np.clip(c * rng.uniform(1 - amount, 1 + amount, 3), 0, 255))

    bottom = _TROUSERS[rng.integers(len(_TROUSERS))] if rng.random() < 0.6 else _hsv(rng, (0.2, 0.9), (0.2, 0.9))
    shoes = np.array([40, 36, 34]) if rng.random() < 0.6 else _hsv(rng, (0.0, 0.4), (0.5, 1.0))
    return Appearance(
        skin=jit(_SKIN[rng.integers(len(_SKIN))], 0.06),
        hair=jit(_HAIR[rng.integers(len(_HAIR))], 0.1),
        top=jit(_hsv(rng, (0.15, 0.95), (0.25, 0.95)), 0.0),
        bottom=jit(bottom, 0.08),
        shoes=jit(shoes, 0.1),
        long_sleeves=bool(rng.random() < 0.6),
        shorts=bool(rng.random() < 0.2),
        side_shade=float(rng.uniform(0.07, 0.13)),
    )


# ----------------------------------------------------------------------------- frames
def _apart(body: Body, others: Sequence[Body], config: SceneConfig) -> bool:
    root = body.joints[ROOT, :2]
    for other in others:
        if np.linalg.norm(other.joints[ROOT, :2] - root) < config.min_root_distance:
            return False
        gap = np.linalg.norm(body.points[:, None, :2] - other.points[None, :, :2], axis=-1).min()
        if gap < config.min_body_gap:
            return False
    return True


def sample_scene(seed: int, index: int, rig: Rig, config: SceneConfig, area: Optional[PlacementArea] = None) -> Scene:
    """The frame ``index`` of the dataset ``seed``: 1..max_people persons, apart, on the floor.

    ``area`` is the rig's :func:`placement_area` (computed when not given).
    """
    rng = np.random.default_rng([int(seed), int(index)])
    area = placement_area(rig, config) if area is None else area
    wanted = int(rng.integers(config.min_people, config.max_people + 1))
    bodies: List[Body] = []
    persons: List[Person] = []
    for _ in range(wanted):
        for _ in range(config.max_tries):
            body = sample_body(
                rng,
                heading=float(rng.uniform(0, 2 * np.pi)),
                root_xy=area.sample(rng),
                posture_weights=config.posture_weights,
                height_range=config.height_range,
                floor_z=config.floor_z,
            )
            if _apart(body, bodies, config):
                break
        else:
            continue  # too crowded: this person is left out
        vis = rng.random(NUM_JOINTS) >= config.unannotated_joint_prob
        vis[ROOT] = True
        bodies.append(body)
        persons.append(Person(body=body, appearance=sample_appearance(rng), joints_vis=vis))
    return Scene(seed=int(seed), index=int(index), persons=tuple(persons))
