"""How the up estimate does on each kind of rig of ``tests/geometry/test_alignment.py``'s generator.

For each kind (a ring of rolled cameras, ceiling cameras, a portrait camera among upright ones,
a parallel pair, ...) and seeds 0..N-1, each rig in a z-up world and in camera 0's frame, prints
the share of confident (not ambiguous) estimates, the largest error of a confident one against
the generator's true up, how many were further off than their own reported uncertainty, and the
median uncertainty. The numbers in ``docs/your_own_cameras.md`` are from
``python benchmarks/up_estimate_table.py --seeds 300``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root, for tests.geometry
from tests.geometry.test_alignment import FRAMES, KINDS, degrees_between, in_frame, random_rig  # noqa: E402

from mvgformer.geometry.up_direction import up_estimate  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100, help="rigs of each kind (each in both frames)")
    args = parser.parse_args()
    print(
        f"{'kind':28s} {'rigs':>5s} {'confident':>10s} {'max error':>10s} {'> uncertainty':>14s} {'median unc.':>12s}"
    )
    for kind in KINDS:
        errors, uncertainties, beyond = [], [], 0
        for seed in range(args.seeds):
            for frame in FRAMES:
                cams, truth = in_frame(random_rig(kind, np.random.default_rng(seed)), frame)
                report = up_estimate(cams)
                uncertainties.append(report.uncertainty_deg)
                if not report.ambiguous:
                    errors.append(degrees_between(report.up, truth))
                    beyond += errors[-1] > report.uncertainty_deg
        n = 2 * args.seeds
        worst = f"{max(errors):.2f} deg" if errors else "-"
        print(
            f"{kind:28s} {n:5d} {100 * len(errors) / n:9.1f}% {worst:>10s} {beyond:14d} "
            f"{np.median(uncertainties):8.1f} deg"
        )


if __name__ == "__main__":
    main()
