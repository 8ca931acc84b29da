"""The recipe ablation's table (docs/results.md): one row per lever, over the runs found below the
given directories (each run directory holds metrics.json and .hydra/overrides.yaml; a multirun's
jobs are found inside it). A row is the runs whose overrides agree apart from the seed, the
experiment, the sweep and hydra's own; with several seeds it gives mean +- std (n - 1) and n.

    python benchmarks/ablation_table.py outputs/train/multiruns/recipe/<time> [more run dirs]
        [--set CMU0] [--ref lever=ref]

Columns: test AP100, mAP, MPJPE (mm), recall100 (the share of people with a detection under
100 mm: the AP100 criterion without the ranking, as in benchmarks/recall_stages.py), the best
validation MPJPE (what selected the checkpoint), and the minutes of fitting (training and
validation, Lightning's fit).
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections import OrderedDict
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import yaml

from mvgformer.tasks.sweep_jobs import recorded_overrides

IGNORED = ("seed=", "experiment=", "sweep=", "hydra.", "resume=", "+callbacks", "callbacks.")
LEVERS = Path(__file__).resolve().parents[1] / "conf" / "lever"


def _leaves(node, prefix=""):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, f"{prefix}{k}.")
    else:
        yield f"{prefix[:-1]}={v_text(node)}"


def v_text(value) -> str:
    return "[" + ",".join(map(v_text, value)) + "]" if isinstance(value, list) else str(value)


def lever_overrides() -> Dict[str, str]:
    """Each lever's overrides as one sorted string, -> ``lever=<name>`` (so that a run given the
    same change on the command line gets the lever's row)."""
    out = {}
    for path in sorted(LEVERS.glob("*.yaml")):
        values = yaml.safe_load(path.read_text()) or {}
        out[" ".join(sorted(_leaves(values)))] = f"lever={path.stem}"
    return out


def runs(roots: Sequence[str]) -> List[Path]:
    """Every run directory (with metrics.json) at or below the roots, in path order."""
    found: List[Path] = []
    for root in map(Path, roots):
        found += sorted({p.parent for p in root.rglob("metrics.json") if (p.parent / ".hydra").is_dir()})
    return found


def label_and_seed(run: Path) -> Tuple[str, str]:
    overrides = recorded_overrides(run) or []  # job.json of a sweep job, else .hydra/overrides.yaml
    kept = [o.replace(" ", "") for o in overrides if not o.startswith(IGNORED) and not o.startswith("resume=")]
    seed = next((o.split("=", 1)[1] for o in overrides if o.startswith("seed=")), "42")
    label = " ".join(sorted(kept))
    return lever_overrides().get(label, label) or "lever=ref", seed


def cell(values: List[float], fmt: str) -> str:
    if len(values) == 1:
        return format(values[0], fmt)
    return f"{format(statistics.mean(values), fmt)} +- {format(statistics.stdev(values), fmt)}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--set", default="CMU0", help="the test / validation set of the columns")
    a = ap.parse_args()
    columns = OrderedDict(
        [
            ("AP100", (f"test/{a.set}/ap100", ".3f", 1.0)),
            ("mAP", (f"test/{a.set}/map", ".3f", 1.0)),
            ("MPJPE mm", (f"test/{a.set}/mpjpe", ".1f", 1.0)),
            ("recall100", (f"test/{a.set}/recall100", ".3f", 1.0)),
            ("val MPJPE mm", (f"best/val/{a.set}/mpjpe", ".1f", 1.0)),
            ("fit min", ("time/fit_s", ".1f", 1 / 60)),
        ]
    )
    rows: Dict[str, Dict[str, List[float]]] = OrderedDict()
    seeds: Dict[str, List[str]] = OrderedDict()
    for run in runs(a.dirs):
        metrics = json.loads((run / "metrics.json").read_text())
        label, seed = label_and_seed(run)
        row = rows.setdefault(label, {c: [] for c in columns})
        seeds.setdefault(label, []).append(seed)
        for name, (key, _, scale) in columns.items():
            if key in metrics:
                row[name].append(float(metrics[key]) * scale)
    print("| lever | seeds | " + " | ".join(columns) + " |")
    print("|---|---|" + "---|" * len(columns))
    for label, row in rows.items():
        cells = [cell(row[c], columns[c][1]) if row[c] else "" for c in columns]
        print(f"| {label} | {','.join(seeds[label])} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
