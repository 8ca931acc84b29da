"""Rebuild the inputs of the official-forward fixture (tests/fixtures/official/A/README.md):
the formula weights, the formula images and the batch in this project's contract."""

from __future__ import annotations

import hashlib
import json
import zlib
from pathlib import Path

import cv2
import numpy as np
import torch

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "official" / "A"

MEAN, STD = (0.485, 0.456, 0.406), (0.229, 0.224, 0.225)


def formula_weights(keys: dict, seed: int) -> dict:
    """The fixture's weight rule: float32(offset + std * n), n ~ N(0, 1) seeded by crc32(seed:key)."""
    out = {}
    for name, spec in keys.items():
        shape = tuple(spec["shape"])
        if spec["role"] == "num_batches_tracked":
            out[name] = torch.zeros(shape, dtype=torch.int64)
            continue
        if spec["role"] == "constant":
            out[name] = torch.tensor(spec["value"], dtype=torch.float32).reshape(shape)
            continue
        state = np.random.RandomState(zlib.crc32(f"{seed}:{name}".encode()) & 0xFFFFFFFF)
        n = state.standard_normal(shape)
        n = np.abs(n) if spec.get("abs") else n
        std = np.asarray(spec["std"], dtype=np.float64)
        std = std.reshape((-1,) + (1,) * (len(shape) - 1)) if std.ndim == 1 else std
        out[name] = torch.from_numpy(
            np.ascontiguousarray((float(spec.get("offset", 0.0)) + std * n).astype(np.float32))
        )
    return out


def formula_images(seed: int, B: int, V: int) -> np.ndarray:
    """(B, V, 512, 960, 3) uint8: a 24 x 45 normal grid (mean 128, std 64) upsampled bicubically."""
    out = np.zeros((B, V, 512, 960, 3), np.uint8)
    for b in range(B):
        for v in range(V):
            state = np.random.RandomState(zlib.crc32(f"image:{seed}:{b}:{v}".encode()) & 0xFFFFFFFF)
            grid = np.clip(np.rint(state.standard_normal((24, 45, 3)) * 64.0 + 128.0), 0, 255).astype(np.uint8)
            out[b, v] = cv2.resize(grid, (960, 512), interpolation=cv2.INTER_CUBIC)
    return out


IMAGE_TOLERANCE = 0.05  # grey levels: per-image mean / std of a rebuild on another CPU


def check_images(u8: np.ndarray, expected: dict) -> None:
    """The rebuilt images are the fixture's: the same bytes (sha256), or, where OpenCV's bicubic
    resize rounds differently on another CPU (a few pixels one grey level off), per-image means
    and standard deviations within 0.05 grey levels of the originals (image_stats.json, measured
    where the bytes match); the tests then compare the outputs with their own tolerances."""
    B, V = u8.shape[:2]
    sha = [[hashlib.sha256(u8[b, v].tobytes()).hexdigest() for v in range(V)] for b in range(B)]
    if sha == expected["image_sha256"]:
        return
    stats = json.loads((FIXTURE / "image_stats.json").read_text())
    for b in range(B):
        for v in range(V):
            image = u8[b, v].astype(np.float64)
            mean, std = image.mean(), image.std()
            if abs(mean - stats["mean"][b][v]) > IMAGE_TOLERANCE or abs(std - stats["std"][b][v]) > IMAGE_TOLERANCE:
                raise SystemExit(
                    f"the rebuilt image ({b}, {v}) differs from the fixture's: mean {mean:.4f} vs "
                    f"{stats['mean'][b][v]:.4f}, std {std:.4f} vs {stats['std'][b][v]:.4f} (grey levels)"
                )


def fixture_batch(folder: Path, expected: dict) -> dict:
    """The fixture's inputs in this project's batch contract."""
    cams = json.loads((folder / "cameras.json").read_text())
    B, V = int(expected["batch"]), int(expected["num_views"])
    u8 = formula_images(int(expected["image_seed"]), B, V)
    check_images(u8, expected)
    x = torch.from_numpy(u8).permute(0, 1, 4, 2, 3).float() / 255.0  # (B, V, 3, 512, 960)
    x = (x - torch.tensor(MEAN).view(1, 1, 3, 1, 1)) / torch.tensor(STD).view(1, 1, 3, 1, 1)
    views = cams["views"]

    def per_view(key):
        t = torch.tensor([v[key] for v in views], dtype=torch.float32)  # (V, ...)
        return t[None].expand(B, *t.shape).clone()

    size = torch.tensor(cams["image_size_wh"], dtype=torch.float32)
    return {
        "images": x,
        "K": per_view("K"),
        "R": per_view("R"),
        "t": per_view("t"),
        "dist": per_view("dist"),
        "affine": per_view("affine"),
        "image_size": size.expand(B, V, 2).clone(),
        "space_center": torch.tensor(cams["space_center"]).expand(B, 3).clone(),
        "space_size": torch.tensor(cams["space_size"]).expand(B, 3).clone(),
    }
