"""The generalization-suite table of docs/results.md: the CMU0-trained main job, the packaged
any-rig model and the learning-free baseline side by side, with the paper's columns.

    python benchmarks/anyrig_table.py --compare COMPARE_RUN/metrics.json \
        --labels "main job" baseline --packaged src/mvgformer/resources/models/mvgformer_anyrig.json

``--compare``: the metrics.json of ``mvgformer-compare ckpts=[MAIN,BASELINE] labels=[...]``
(keys ``<label>/test/<set>/<metric>``); ``--packaged``: the packaged model's metadata (its suite
metrics per set). Prints a Markdown table: AP100 and MPJPE per method, the packaged model's
AP25 / mAP / PCP, and the paper's figures (docs/protocol.md section 5; percent there, fractions
here) where the paper has the set.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from omegaconf import OmegaConf

from mvgformer.locations import conf_dir

SETS = list(OmegaConf.load(conf_dir() / "suite" / "generalization.yaml").sets)  # the suite's sets, in order
# the paper (MVGFormer, trained on CMU0): AP25, mAP (Table 1, 2) and PCP without finetuning (Table 3)
PAPER = {
    "CMU0": "AP25 0.923, AP100 0.993, MPJPE 16.0",
    "CMU0ex3": "AP25 0.446, mAP 0.834",
    "CMU0ex4": "AP25 0.836, mAP 0.960",
    "CMU0ex6": "AP25 0.947, mAP 0.985",
    "CMU0ex7": "AP25 0.951, mAP 0.986",
    "CMU1": "AP25 0.868, mAP 0.961",
    "CMU2": "AP25 0.679, mAP 0.903",
    "CMU3": "AP25 0.525, mAP 0.788",
    "CMU4": "AP25 0.915, mAP 0.972",
    "shelf": "PCP 0.879 (real Shelf)",
    "campus": "PCP 0.581 (real Campus)",
}


def fmt(value, digits=3):
    return "" if value is None else (f"{value:.{digits}f}" if digits else f"{value:.0f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--compare", type=Path, required=True)
    parser.add_argument("--labels", nargs=2, default=["main job", "baseline"], help="the main job's and the baseline's")
    parser.add_argument("--packaged", type=Path, required=True)
    args = parser.parse_args()
    compare = json.loads(args.compare.read_text())
    packaged = json.loads(args.packaged.read_text())["suite"]["metrics"]
    main_label, base_label = args.labels

    def get(label, name, metric):
        return compare.get(f"{label}/test/{name}/{metric}")

    header = [
        "set",
        "AP100 main job",
        "AP100 any-rig",
        "AP100 baseline",
        "MPJPE main job",
        "MPJPE any-rig",
        "MPJPE baseline",
        "any-rig AP25 / mAP / PCP",
        "paper (CMU0-trained, real data)",
    ]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for name in SETS:
        p = packaged.get(name, {})
        extra = f"{fmt(p.get('ap25'))} / {fmt(p.get('map'))}" + (f" / {fmt(p['pcp'])}" if "pcp" in p else "")
        row = [
            name,
            fmt(get(main_label, name, "ap100")),
            fmt(p.get("ap100")),
            fmt(get(base_label, name, "ap100")),
            fmt(get(main_label, name, "mpjpe"), 0),
            fmt(p.get("mpjpe"), 0),
            fmt(get(base_label, name, "mpjpe"), 0),
            extra,
            PAPER.get(name, ""),
        ]
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
