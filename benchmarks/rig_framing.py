"""How large the people appear: the packaged rigs against the random rigs of the any-rig data.

A person is a 1.7 m vertical segment standing at a random point of the rig's placement area
(the packaged rigs' :data:`~mvgformer.data.synthetic.scene.RIG_AREAS`; an any-rig frame's own
people area). Per camera that sees both of its ends inside the image, its length in network
pixels (the image scaled to fit the network input, 320 x 192 by default) is one sample. Printed
per rig: the median and the 10th / 90th percentiles, and the share of (person, camera) pairs
seen whole. Geometry only: nothing is rendered.

    python benchmarks/rig_framing.py                          # the packaged rigs and today's any-rig framing
    python benchmarks/rig_framing.py --space 3000 6000 --distance 1.0 1.9 --fov 0.5 1.0
"""

from __future__ import annotations

import argparse
from typing import List, Sequence, Tuple

import numpy as np
import torch

from mvgformer.data.arrangements import load_arrangement
from mvgformer.data.synthetic.anyrig import AnyRigDataset
from mvgformer.data.synthetic.scene import RIG_AREAS
from mvgformer.geometry import Camera, get_affine, load_rig

PERSON_MM = 1700.0
PACKAGED = (("panoptic", "CMU0"), ("panoptic", "CMU1"), ("panoptic", "CMU0ex3"), ("shelf", None), ("campus", None))


def person_heights(
    cameras: Sequence[Camera],
    area: Tuple[float, float, float, float],
    rng: np.random.Generator,
    people: int,
    input_size: Tuple[int, int],
) -> Tuple[List[float], int]:
    """Network-pixel lengths of ``people`` random 1.7 m segments in ``area`` in every camera that
    sees them whole, and the number of (person, camera) pairs tried."""
    out, tried = [], 0
    for _ in range(people):
        x, y = rng.uniform(area[0], area[1]), rng.uniform(area[2], area[3])
        ends = torch.tensor([[x, y, 0.0], [x, y, PERSON_MM]], dtype=torch.float64)  # (2, 3)
        for cam in cameras:
            tried += 1
            uv, depth = cam.project(ends)  # (2, 2) px, (2,) mm
            width, height = cam.image_size
            uv = uv.numpy()
            inside = (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)
            if bool((depth > 0).all()) and bool(inside.all()):
                scale = get_affine((width, height), input_size)[0, 0]  # image to network pixels
                out.append(float(np.linalg.norm(uv[0] - uv[1])) * scale)
    return out, tried


def report(name: str, heights: List[float], tried: int) -> None:
    h = np.asarray(heights)
    print(
        f"{name}: person height median {np.median(h):.0f} px (p10 {np.percentile(h, 10):.0f}, "
        f"p90 {np.percentile(h, 90):.0f}); seen whole {len(h) / max(tried, 1):.2f} of (person, camera) pairs"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--space", type=float, nargs=2, default=(3000.0, 12000.0), help="any-rig space_range, mm")
    parser.add_argument("--distance", type=float, nargs=2, default=(1.05, 1.9), help="any-rig distance_range")
    parser.add_argument("--fov", type=float, nargs=2, default=(0.9, 1.4), help="any-rig fov_range")
    parser.add_argument("--frames", type=int, default=200, help="any-rig frames drawn (seed 0)")
    parser.add_argument("--input-size", type=int, nargs=2, default=(320, 192))
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    size = tuple(args.input_size)
    for rig_name, arrangement in PACKAGED:
        rig = load_rig(rig_name)
        cameras = list(rig.cameras)
        if arrangement:
            names = load_arrangement(arrangement).select([c.name for c in cameras])
            cameras = [c for c in cameras if c.name in names]
        heights, tried = person_heights(cameras, RIG_AREAS[rig_name], rng, 300, size)
        report(f"{rig_name} {arrangement or ''}".strip(), heights, tried)
    data = AnyRigDataset(
        num_frames=args.frames, seed=0, space_range=args.space, distance_range=args.distance, fov_range=args.fov
    )
    heights, tried = [], 0
    for i in range(args.frames):
        frame = data.frame(i)
        h, n = person_heights(frame.cameras, frame.scene_config.area, rng, 4, size)
        heights += h
        tried += n
    report(f"any-rig space {args.space} distance {args.distance} fov {args.fov}", heights, tried)


if __name__ == "__main__":
    main()
