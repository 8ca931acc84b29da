"""Procedural room textures and the per-view background images made from them.

The world around the capture space is a floor (z = ``floor_z``), a cylindrical wall of radius
``wall_radius`` around the capture-space centre, and a ceiling at ``wall_height``. Textures are
generated once per seed; each view's background is the exact perspective image of that room
(every pixel's ray is undistorted with the camera's model and intersected with the room), so
all views agree, as they would for a real studio. Texture levels of a small mip pyramid are
chosen by each pixel's footprint to avoid aliasing at a distance.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import List, Tuple

import cv2
import numpy as np

from ...geometry import Camera

FLOOR_PERIOD_MM = 4800.0  # the floor texture repeats every 4.8 m
FLOOR_TEXELS = 1024
WALL_TEXELS = (512, 2048)  # (height, around)
MIP_LEVELS = 5

_FLOOR_BASES = np.array(
    [[160, 120, 80], [140, 140, 135], [70, 80, 110], [95, 115, 80], [190, 175, 150], [75, 72, 78], [120, 95, 90]], float
)
_WALL_BASES = np.array([[200, 200, 195], [170, 175, 185], [150, 140, 125], [90, 95, 100], [185, 170, 150]], float)


def _value_noise(rng: np.random.Generator, height: int, width: int, cells: Tuple[int, ...]) -> np.ndarray:
    """Smooth noise in about [-1, 1], (height, width) float32: octaves of upsampled random grids."""
    out = np.zeros((height, width), np.float32)
    weight = 1.0
    for c in cells:
        grid = rng.normal(size=(max(2, height // c), max(2, width // c))).astype(np.float32)
        out += weight * cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC)
        weight *= 0.5
    return out / max(1e-6, np.abs(out).max())


def _random_marks(rng: np.random.Generator, image: np.ndarray, count: int, max_size: int) -> None:
    """Blend a few random filled shapes (rugs, tape, posters) into a float image, in place."""
    h, w = image.shape[:2]
    mask = np.zeros((h, w), np.uint8)
    for _ in range(count):
        colour = rng.uniform(20, 235, 3)
        mask[:] = 0
        x, y = int(rng.integers(w)), int(rng.integers(h))
        a, b = (int(v) for v in rng.integers(max_size // 6, max_size, 2))
        kind = rng.integers(3)
        if kind == 0:
            cv2.ellipse(mask, (x, y), (a, b), float(rng.uniform(0, 180)), 0, 360, 1, -1)
        elif kind == 1:
            cv2.rectangle(mask, (x, y), (x + a, y + b), 1, -1)
        else:
            cv2.line(mask, (x, y), (x + a, y + b), 1, int(rng.integers(3, 12)))
        alpha = float(rng.uniform(0.4, 0.9))
        sel = mask.astype(bool)
        image[sel] = alpha * colour + (1 - alpha) * image[sel]


def floor_texture(rng: np.random.Generator) -> np.ndarray:
    """(1024, 1024, 3) uint8 RGB floor covering 4.8 x 4.8 m: tiles, grout, noise, marks."""
    n = FLOOR_TEXELS
    tiles = int(rng.choice([4, 6, 8, 12, 16]))
    base = _FLOOR_BASES[rng.integers(len(_FLOOR_BASES))] * rng.uniform(0.8, 1.15, 3)
    tone = cv2.resize(rng.normal(1.0, 0.07, (tiles, tiles)).astype(np.float32), (n, n), interpolation=cv2.INTER_NEAREST)
    img = (base[None, None, :] * tone[..., None]).astype(np.float32)
    img *= 1.0 + 0.12 * _value_noise(rng, n, n, (256, 64, 16, 4))[..., None]
    _random_marks(rng, img, int(rng.integers(2, 8)), n // 4)
    step, grout = n / tiles, max(2, int(rng.integers(2, 5)))
    coords = np.arange(n)
    lines = (coords % step) < grout
    shade = 0.55 if rng.random() < 0.7 else 1.4
    img[lines, :, :] *= shade
    img[:, lines, :] *= shade
    return np.clip(img, 0, 255).astype(np.uint8)


def wall_texture(rng: np.random.Generator) -> np.ndarray:
    """(512, 2048, 3) uint8 RGB wall (rows: top to bottom, columns: around): panels, posters."""
    h, w = WALL_TEXELS
    panels = int(rng.integers(12, 40))
    base = _WALL_BASES[rng.integers(len(_WALL_BASES))] * rng.uniform(0.8, 1.15, 3)
    tone = cv2.resize(rng.normal(1.0, 0.06, (1, panels)).astype(np.float32), (w, h), interpolation=cv2.INTER_NEAREST)
    img = (base[None, None, :] * tone[..., None]).astype(np.float32)
    img *= 1.0 + 0.1 * _value_noise(rng, h, w, (128, 32, 8))[..., None]
    _random_marks(rng, img, int(rng.integers(6, 16)), h // 3)
    seams = (np.arange(w) % (w / panels)) < 3
    img[:, seams, :] *= 0.7
    for row in rng.integers(h // 8, h - h // 8, int(rng.integers(1, 4))):
        img[row : row + 3] *= 0.75
    img[-h // 16 :] *= 0.45  # skirting board
    return np.clip(img, 0, 255).astype(np.uint8)


def _pyramid(texture: np.ndarray) -> List[np.ndarray]:
    levels = [texture]
    for _ in range(MIP_LEVELS - 1):
        levels.append(cv2.resize(levels[-1], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA))
    return levels


@lru_cache(maxsize=64)
def room_textures(seed: int) -> Tuple[List[np.ndarray], List[np.ndarray], Tuple[float, float, float]]:
    """The floor and wall mip pyramids and the ceiling colour of room ``seed`` (about 8 MB;
    the last 64 are cached per process, so frames that share a room seed skip the ~0.1 s)."""
    rng = np.random.default_rng([int(seed), 0x5EED])
    ceiling = tuple(float(v) for v in _WALL_BASES[rng.integers(len(_WALL_BASES))] * 0.8)
    return _pyramid(floor_texture(rng)), _pyramid(wall_texture(rng)), ceiling


@dataclass
class Room:
    """The textured room: floor, cylindrical wall, ceiling (textures as mip pyramids)."""

    floor: List[np.ndarray]
    wall: List[np.ndarray]
    ceiling: Tuple[float, float, float]
    center: Tuple[float, float]
    floor_z: float
    wall_radius: float
    wall_height: float

    @classmethod
    def generate(
        cls, seed: int, center: Tuple[float, float], floor_z: float, wall_radius: float, wall_height: float
    ) -> "Room":
        floor, wall, ceiling = room_textures(int(seed))
        return cls(
            floor,
            wall,
            ceiling,
            center,
            floor_z,
            wall_radius,
            wall_height,
        )

    def render(self, camera: Camera, max_width: int = 960) -> np.ndarray:
        """The background seen by ``camera`` at its image size, (H, W, 3) uint8 RGB.

        Images wider than ``max_width`` are computed at a lower resolution and upsampled.
        """
        full_w, full_h = camera.image_size
        step = max(1, -(-full_w // max_width))
        w, h = -(-full_w // step), -(-full_h // step)
        # Pixel centres of the low-resolution grid in full-resolution pixels.
        us = ((np.arange(w) + 0.5) * full_w / w - 0.5).astype(np.float32)
        vs = ((np.arange(h) + 0.5) * full_h / h - 0.5).astype(np.float32)
        u, v = np.meshgrid(us, vs)
        pix = np.stack([u.ravel(), v.ravel()], -1).reshape(-1, 1, 2)
        xy = cv2.undistortPoints(pix, camera.K, camera.dist).reshape(-1, 2)  # normalised, (N, 2)
        x, y = xy[:, 0], xy[:, 1]
        R = camera.R.astype(np.float32)
        # World ray directions R^T (x, y, 1), one component at a time (N,).
        dx, dy, dz = (x * R[0, k] + y * R[1, k] + R[2, k] for k in range(3))
        origin = camera.position
        focal = 0.5 * (camera.K[0, 0] + camera.K[1, 1]) / step  # pixels of the computed grid
        norm = np.sqrt(dx * dx + dy * dy + dz * dz)
        # Wall: |o_xy - c + s d_xy| = R, the camera inside, the positive root.
        ox, oy = origin[0] - self.center[0], origin[1] - self.center[1]
        a = np.maximum(dx * dx + dy * dy, 1e-12)
        b = 2 * (dx * ox + dy * oy)
        c = ox * ox + oy * oy - self.wall_radius**2
        s_wall = (-b + np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))) / (2 * a)
        height = origin[2] + s_wall * dz - self.floor_z
        with np.errstate(divide="ignore", invalid="ignore"):
            s_floor = np.where(dz < 0, (self.floor_z - origin[2]) / dz, np.inf)
        on_floor = s_floor < s_wall
        on_ceiling = ~on_floor & (height > self.wall_height)
        wall = ~on_floor & ~on_ceiling
        out = np.empty((len(dx), 3), np.float32)
        # Floor: texture coordinates in texels, footprint from distance and obliquity.
        texel = FLOOR_PERIOD_MM / FLOOR_TEXELS
        sf, nf = s_floor[on_floor], norm[on_floor]
        coords = np.stack([origin[0] + sf * dx[on_floor], origin[1] + sf * dy[on_floor]], 1) / texel
        footprint = sf * nf / focal / np.maximum(np.abs(dz[on_floor]) / nf, 0.05) / texel
        out[on_floor] = self._sample(self.floor, coords, footprint)
        # Wall: (around, down) texel coordinates.
        hw, ww = WALL_TEXELS
        sw = s_wall[wall]
        around = (np.arctan2(oy + sw * dy[wall], ox + sw * dx[wall]) + np.pi) / (2 * np.pi) * ww
        down = (1.0 - height[wall] / self.wall_height) * hw
        footprint_w = sw * norm[wall] / focal / (self.wall_height / hw) * 1.5
        out[wall] = self._sample(self.wall, np.stack([around, down], 1), footprint_w)
        out[on_ceiling] = self.ceiling
        image = np.clip(out, 0, 255).astype(np.uint8).reshape(h, w, 3)
        if (w, h) != (full_w, full_h):
            image = cv2.resize(image, (full_w, full_h), interpolation=cv2.INTER_LINEAR)
        return image

    @staticmethod
    def _sample(levels: List[np.ndarray], coords: np.ndarray, footprint: np.ndarray) -> np.ndarray:
        """Bilinear samples (N, 3) at texel coordinates (N, 2) (x wraps, y clamps), mip by footprint."""
        if len(coords) == 0:
            return np.zeros((0, 3), np.float32)
        level = np.clip(np.floor(np.log2(np.maximum(footprint, 1.0))), 0, len(levels) - 1).astype(int)
        out = np.zeros((len(coords), 3), np.float32)
        for k, tex in enumerate(levels):
            sel = level == k
            if not sel.any():
                continue
            scale = tex.shape[1] / levels[0].shape[1]
            x = (coords[sel, 0] * scale) % tex.shape[1]
            y = np.clip(coords[sel, 1] * scale, 0, tex.shape[0] - 1)
            if tex.shape[0] == tex.shape[1]:
                y = coords[sel, 1] * scale % tex.shape[0]
            out[sel] = _remap_flat(tex, x, y)
        return out


def _remap_flat(texture: np.ndarray, x: np.ndarray, y: np.ndarray, row: int = 1024) -> np.ndarray:
    """Bilinear samples of ``texture`` at N points, (N, 3); maps are reshaped into rows because
    OpenCV's remap limits each map dimension to 32767."""
    n = len(x)
    rows = -(-n // row)
    mx = np.zeros(rows * row, np.float32)
    my = np.zeros(rows * row, np.float32)
    mx[:n], my[:n] = x, y
    out = cv2.remap(texture, mx.reshape(rows, row), my.reshape(rows, row), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.reshape(-1, 3)[:n].astype(np.float32)
