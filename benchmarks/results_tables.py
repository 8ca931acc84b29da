"""Markdown tables for docs/results.md from the outputs of benchmarks/study.sh.

Reads ``<study>/compare/metrics.json`` (mvgformer-compare of the three methods on the
generalization suite) and the sweeps' ``summary.csv`` (queries, layers, KNN), and prints the tables with the
paper's numbers (docs/protocol.md section 5) beside ours.

    python benchmarks/results_tables.py outputs/study [--plots docs]
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import yaml

METHODS = ["MVGFormer", "learned_geometry", "geometric_baseline"]
# the paper's MVGFormer (Panoptic; Shelf / Campus without finetuning)
PAPER_AP25 = {
    "CMU0": 92.3,
    "CMU0ex3": 44.6,
    "CMU0ex4": 83.6,
    "CMU0ex6": 94.7,
    "CMU0ex7": 95.1,
    "CMU1": 86.8,
    "CMU2": 67.9,
    "CMU3": 52.5,
    "CMU4": 91.5,
}
PAPER_MAP = {
    "CMU0ex3": 83.4,
    "CMU0ex4": 96.0,
    "CMU0ex6": 98.5,
    "CMU0ex7": 98.6,
    "CMU1": 96.1,
    "CMU2": 90.3,
    "CMU3": 78.8,
    "CMU4": 97.2,
}
PAPER_PCP = {"shelf": 87.9, "campus": 58.1}
PAPER_QUERIES = {128: 77.9, 256: 86.8, 512: 90.7, 1024: 92.3, 1280: 92.0}
PAPER_LAYERS = {1: 5.2, 2: 79.2, 3: 88.6, 4: 92.3, 5: 91.0}
PAPER_KNN = {1: 86.0, 2: 87.0, 3: 90.5, 4: 91.4, 5: 92.3, 6: 90.8}
CAMERAS = Path(__file__).resolve().parents[1] / "conf" / "cameras"


def num_views(name: str) -> Optional[int]:
    """The number of cameras of a suite set named after a conf/cameras file (the user rig: 5)."""
    path = CAMERAS / f"{name}.yaml"
    if not path.is_file():
        return 5 if name == "user_rig" else None
    return len(yaml.safe_load(path.read_text())["cameras"])


def fmt(v: Optional[float], pct: bool = True) -> str:
    if v is None or v != v:
        return "-"
    return f"{100 * v:.1f}" if pct else f"{v:.0f}"


def table(header: Sequence[str], rows: List[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def method_table(
    m: Dict[str, float], sets: Sequence[str], metrics: Sequence[str], paper: Dict[str, Dict[str, float]]
) -> str:
    header = ["set", "views"]
    for meth in METHODS:
        header += [f"{meth} {x}" for x in metrics]
    header += [f"paper MVGFormer {k}" for k in paper]
    rows = []
    for s in sets:
        row = [s, str(num_views(s) or "")]
        for meth in METHODS:
            for x in metrics:
                row.append(fmt(m.get(f"{meth}/test/{s}/{x}"), pct=x != "mpjpe"))
        row += [str(p.get(s, "-")) for p in paper.values()]
        rows.append(row)
    return table(header, rows)


SPACE_M2 = 3.6 * 3.6  # our query grid's area (the paper's: 8 x 8 m)


def sweep_table(path: Path, key: str, paper: Dict[int, float]) -> str:
    rows = list(csv.DictReader(path.open()))
    queries = key.endswith("num_queries")
    out = []
    for r in sorted(rows, key=lambda r: int(r[key])):

        def g(name):
            return float(r[name]) if r.get(name) not in (None, "") else None

        row = [r[key]] + ([f"{int(r[key]) / SPACE_M2:.1f}"] if queries else [])
        row += [
            r.get("status", ""),
            fmt(g("test/CMU0/ap25")),
            fmt(g("test/CMU0/ap100")),
            fmt(g("test/CMU0/ap150")),
            fmt(g("test/CMU0/map")),
            fmt(g("test/CMU0/mpjpe"), pct=False),
            fmt(g("test/CMU0/recall500")),
        ]
        if not queries:
            row.append(str(paper.get(int(r[key]), "-")))
        out.append(row)
    header = [key.split(".")[-1]] + (["per m2"] if queries else [])
    header += ["status", "AP25", "AP100", "AP150", "mAP", "MPJPE mm", "Recall@500"] + (
        [] if queries else ["paper AP25"]
    )
    text = table(header, out)
    if queries:
        text += "\n\nPaper (8 x 8 m grid): " + ", ".join(
            f"{q} queries ({q / 64:.0f} per m2) AP25 {ap}" for q, ap in paper.items()
        )
    return text


def main(study: Path) -> None:
    m = json.loads((study / "compare" / "metrics.json").read_text())
    print("### In domain (CMU0) and number of views\n")
    print(
        method_table(
            m,
            ["CMU0ex3", "CMU0ex4", "CMU0", "CMU0ex6", "CMU0ex7"],
            ["ap25", "ap100", "map", "mpjpe"],
            {"AP25": PAPER_AP25, "mAP": PAPER_MAP},
        )
    )
    print("\n### Camera arrangements\n")
    print(
        method_table(
            m,
            ["CMU0", "CMU1", "CMU2", "CMU3", "CMU4"],
            ["ap25", "ap100", "map", "mpjpe"],
            {"AP25": PAPER_AP25, "mAP": PAPER_MAP},
        )
    )
    print("\n### Other rigs (Shelf, Campus)\n")
    print(method_table(m, ["shelf", "campus"], ["pcp", "ap100", "map", "mpjpe"], {"PCP": PAPER_PCP}))
    print("\n### A rig given as a calibration file (docs/examples/user_rig.toml)\n")
    print(method_table(m, ["user_rig"], ["ap25", "ap100", "map", "mpjpe"], {}))
    for name, key, paper in (
        ("queries", "model.net.num_queries", PAPER_QUERIES),
        ("layers", "model.net.num_layers", PAPER_LAYERS),
        ("knn", "model.assignment.k", PAPER_KNN),
    ):
        path = study / f"sweep_{name}" / "summary.csv"
        if path.is_file():
            print(f"\n### Sweep: {name}\n")
            print(sweep_table(path, key, paper))


def views_plots(study: Path, out: Path, metrics: Sequence[str]) -> None:
    """``results_views_<metric>.png`` in ``out``: each metric against the number of cameras of
    CMU0ex3 ... CMU0ex7 for the three methods (mvgformer.tasks.compare.views_chart)."""
    from mvgformer.tasks.compare import views_chart

    flat = json.loads((study / "compare" / "metrics.json").read_text())
    results = {meth: {k[len(meth) + 1 :]: v for k, v in flat.items() if k.startswith(meth + "/")} for meth in METHODS}
    pairs = [(s, num_views(s)) for s in ("CMU0ex3", "CMU0ex4", "CMU0", "CMU0ex6", "CMU0ex7")]
    for metric in metrics:
        print(views_chart(results, pairs, metric, out / f"results_views_{metric}.png"))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", nargs="?", default="outputs/study")
    ap.add_argument("--plots", help="also draw results_views_<metric>.png into this folder (e.g. docs)")
    ap.add_argument("--plot-metrics", nargs="+", default=["ap25", "ap100", "mpjpe"])
    a = ap.parse_args()
    main(Path(a.study))
    if a.plots:
        views_plots(Path(a.study), Path(a.plots), a.plot_metrics)
