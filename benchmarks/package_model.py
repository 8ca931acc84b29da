"""Package a trained run as the packaged pre-trained MVGFormer (``ckpt=packaged``).

    python benchmarks/package_model.py outputs/anyrig/run [--frames 50] [--metrics SUITE/metrics.json]

1. slims ``RUN/checkpoints/best.ckpt`` to what evaluation needs with float16 weights and writes
   it over ``src/mvgformer/resources/models/mvgformer_anyrig.ckpt`` (one file, replaced);
2. runs ``mvgformer-suite ckpt=packaged suite=generalization sources.frames=N`` on it (or reads
   a suite's ``metrics.json`` given with ``--metrics``);
3. writes the metadata beside it (``mvgformer_anyrig.json``): the run config, the commit, the
   exact command, the frames, the wall clock and CPU, and the metrics per suite set.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import torch
import yaml

from machine import cpu_model  # benchmarks/machine.py
from mvgformer.tasks.checkpoint import load_checkpoint, run_config, save_weights
from mvgformer.tasks.packaged import packaged_metadata_path, packaged_model_path, slim_checkpoint

ROOT = Path(__file__).resolve().parents[1]
SUITE_METRICS = ("ap25", "ap50", "ap100", "ap150", "map", "mpjpe", "recall500", "pcp")


def run_command(run: Path) -> str:
    """The run's command line from its .hydra/overrides.yaml (and the environment it names)."""
    overrides = yaml.safe_load((run / ".hydra" / "overrides.yaml").read_text()) or []
    shown = [o for o in overrides if not o.startswith("hydra.run.dir")]
    return " ".join(["mvgformer-train", *shown])


def wall_clock(run: Path) -> dict:
    """Training wall clock (seconds, validation included) from the learning curve, if written."""
    curve = run / "learning_curve.csv"
    if not curve.is_file():
        return {}
    rows = list(csv.DictReader(curve.open()))
    if not rows:
        return {}
    last = rows[-1]
    return {"frames_seen": int(float(last["frames"])), "fit_wall_s": round(float(last["elapsed_s"]), 1)}


def suite_metrics(frames: int, out: Path) -> dict:
    cmd = [
        str(Path(sys.executable).with_name("mvgformer-suite")),
        "ckpt=packaged",
        "suite=generalization",
        f"sources.frames={frames}",
        f"hydra.run.dir={out}",
    ]
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)
    return json.loads((out / "metrics.json").read_text())


def per_set(metrics: dict) -> dict:
    """{set: {metric: value}} from ``test/<set>/<metric>``."""
    table: dict = {}
    for key, value in metrics.items():
        parts = key.split("/")
        if len(parts) == 3 and parts[0] == "test" and parts[2] in SUITE_METRICS:
            table.setdefault(parts[1], {})[parts[2]] = round(float(value), 4)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="the training run directory")
    parser.add_argument("--checkpoint", default="best.ckpt")
    parser.add_argument("--frames", type=int, default=50, help="synthetic frames per suite set")
    parser.add_argument("--metrics", type=Path, help="a suite's metrics.json instead of running the suite")
    parser.add_argument("--commit", help="the commit the run trained at (default: HEAD)")
    args = parser.parse_args()

    ckpt = load_checkpoint(args.run / "checkpoints" / args.checkpoint)
    dst = packaged_model_path()
    save_weights(dst, slim_checkpoint(ckpt))
    print(f"wrote {dst} ({dst.stat().st_size / 1e6:.2f} MB)")
    metrics = (
        json.loads(args.metrics.read_text())
        if args.metrics
        else suite_metrics(args.frames, ROOT / "outputs" / "package_suite" / time.strftime("%Y%m%d-%H%M%S"))
    )
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    cfg = run_config(ckpt)
    meta = {
        "file": dst.name,
        "storage": "float16 weights, read back as float32",
        "command": run_command(args.run),
        "commit": args.commit or head,
        "frames": int(cfg["data"]["train"]["num_frames"]),
        **wall_clock(args.run),
        "cpu": cpu_model(),
        "torch": torch.__version__,
        "selected_by": f"{cfg.get('monitor')} ({cfg.get('monitor_mode')})",
        "suite": {"name": "generalization", "frames_per_set": args.frames, "metrics": per_set(metrics)},
        "config": cfg,
    }
    packaged_metadata_path().write_text(json.dumps(meta, indent=1) + "\n")
    print(f"wrote {packaged_metadata_path()}")


if __name__ == "__main__":
    main()
