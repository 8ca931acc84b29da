"""The floor error of ``floor=auto`` after 0, 1, 2, ... correction passes, on the footage of
``tests/tasks/test_floor_auto.py``.

Synthetic footage through the example rig (z-up, floor at z = 0), its calibration written with
the origin 1.234 m above the floor, up estimated from the cameras; pass 0 is the provisional
floor alone (1 m below the optical axes' meeting point). Prints the floor's error (mm) after each
number of passes. The numbers in ``tests/tasks/test_floor_auto.py`` and
``docs/your_own_cameras.md`` are from ``python benchmarks/floor_passes.py --passes 1,2,3`` (and
``--seed 8`` / ``9`` / ``10``, ``--ckpt``).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from mvgformer.data.synthetic.export import export_dataset
from mvgformer.geometry import Camera, read_calibration
from mvgformer.geometry.alignment import resolve_up
from mvgformer.geometry.calibration import axes_meeting_point
from mvgformer.tasks.floor import estimate_world
from mvgformer.tasks.locations import repo_root
from mvgformer.tasks.predict import predict

SHIFT = 1234.0  # mm: the file's origin above the floor, as in the test


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=7, help="the footage's seed (the test's: 7)")
    parser.add_argument("--frames", default="0:12:2", help="frames of the footage the passes use (the test's)")
    parser.add_argument("--passes", default="1,2,3", help="comma-separated pass counts")
    parser.add_argument("--ckpt", default="packaged")
    args = parser.parse_args()
    torch.set_num_threads(1)  # as the test runs
    rig = repo_root() / "docs" / "examples" / "user_rig.toml"
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "footage"
        export_dataset(
            "panoptic",
            root,
            num_frames=int(args.frames.split(":")[1]),
            seed=args.seed,
            rig=str(rig),
            image_size=(640, 360),
            sequence="mine",
            scene={"max_people": 3},
            progress=False,
        )
        raised = [
            Camera(c.name, c.K, c.R, c.t + c.R @ np.array([0.0, 0.0, SHIFT]), c.dist, c.width, c.height)
            for c in read_calibration(root / "mine" / "calibration_mine.json")
        ]
        up, _ = resolve_up(raised)
        provisional = float(axes_meeting_point(raised) @ up) - 1000.0
        print(f"passes 0 (provisional floor alone): floor error {provisional + SHIFT:+.1f} mm")
        for passes in (int(p) for p in args.passes.split(",")):
            tic = time.perf_counter()
            world = estimate_world(predict, raised, args.ckpt, str(root / "mine" / "hdImgs"), None, args.frames, passes)
            floor, ankles = world.floor, world.ankles
            print(
                f"passes {passes}: floor error {floor + SHIFT:+.1f} mm from {ankles} ankles "
                f"({time.perf_counter() - tic:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main()
