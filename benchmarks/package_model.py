"""Package a trained run as the packaged pre-trained MVGFormer (``ckpt=packaged``).

    python benchmarks/package_model.py outputs/anyrig/run [--frames 50] [--metrics SUITE/metrics.json]
        [--net final_step=peaks]

All or nothing: the new checkpoint and its metadata replace the packaged pair together, and only
after the suite passed; until then they are staged in a hidden folder beside the packaged files,
and a failure (the suite fails, a set has no metrics, a field is missing) removes the stage and
leaves the packaged pair as it was.

1. slims ``RUN/checkpoints/best.ckpt`` to what evaluation needs with float16 weights (staged);
2. runs ``mvgformer-suite suite=generalization sources.frames=N`` on the staged file (or takes a
   suite run's ``metrics.json`` given with ``--metrics``: a run of this very checkpoint), and
   checks that every suite set has its metrics (``--net KEY=VALUE``: an evaluation-time network
   setting, e.g. ``final_step=peaks``, written into the package's config first, so the suite and
   every later ``ckpt=packaged`` run use it; recorded as ``evaluation_settings``);
3. writes the metadata (``mvgformer_anyrig.json``): the run config, the commit the run trained
   at (recorded in its checkpoint by training; ``--commit`` only for a run that predates that),
   the exact command, the frames (the run's, and those of the packaged checkpoint's step; for a
   fine-tuned run, ``init_ckpt``, its source checkpoint's commit, step and frames too), the
   wall clock, the machine (CPU with its vector flags, ``benchmarks/machine.py``), the suite's
   frames per set as its own config ran them, the metrics per suite set and the checkpoint's
   sha256;
4. renames the staged checkpoint, then the metadata, over the packaged pair (``--out DIR``
   elsewhere).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import inspect
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import torch
import yaml
from omegaconf import OmegaConf

from machine import machine_line  # benchmarks/machine.py
from mvgformer.model import MVGFormer
from mvgformer.tasks.checkpoint import load_checkpoint, run_config, save_weights
from mvgformer.tasks.packaged import is_packaged, packaged_metadata, packaged_model_path, slim_checkpoint

ROOT = Path(__file__).resolve().parents[1]
SUITE_METRICS = ("ap25", "ap50", "ap100", "ap150", "map", "mpjpe", "recall500", "pcp")


class PackagingError(RuntimeError):
    """The run or the suite cannot make a complete package (the message names file and field)."""


def run_command(run: Path) -> str:
    """The run's command line from its .hydra/overrides.yaml (and the environment it names)."""
    path = run / ".hydra" / "overrides.yaml"
    if not path.is_file():
        raise PackagingError(f"{path}: missing; RUN must be the directory of an mvgformer-train run")
    overrides = yaml.safe_load(path.read_text()) or []
    shown = [o for o in overrides if not o.startswith("hydra.run.dir")]
    return " ".join(["mvgformer-train", *shown])


def wall_clock(run: Path, step: Optional[int] = None) -> dict:
    """Training wall clock (seconds, validation included) and frames from the learning curve, if
    written: the whole run's (``frames_seen``, ``fit_wall_s``) and, where a validation row has
    the packaged checkpoint's optimizer ``step``, the frames its weights were trained on
    (``checkpoint_frames``: a best checkpoint that is not the last)."""
    curve = run / "learning_curve.csv"
    if not curve.is_file():
        return {}
    rows = list(csv.DictReader(curve.open()))
    if not rows:
        return {}
    last = rows[-1]
    out = {"frames_seen": int(float(last["frames"])), "fit_wall_s": round(float(last["elapsed_s"]), 1)}
    at = [r for r in rows if step is not None and int(float(r["step"])) == step]
    if at:
        out["checkpoint_frames"] = int(float(at[-1]["frames"]))
    return out


MAX_LINEAGE = 8  # fine-tunes of fine-tunes followed back this far


def initialized_from(cfg: Mapping[str, Any], depth: int = 0) -> dict:
    """A fine-tuned run's source (``init_ckpt``): ``{"initialized_from": {checkpoint, commit,
    step, frames, command}}`` from the source checkpoint, its run's learning curve and its run's
    Hydra record (where they are still on disk), or ``{}`` for a run trained from scratch. The
    source's frames come before this run's own. A source that was itself fine-tuned carries its
    own ``initialized_from`` (the config stored in its checkpoint), back to a run from scratch
    or :data:`MAX_LINEAGE` levels."""
    init = cfg.get("init_ckpt")
    if not init:
        return {}
    if is_packaged(init):  # the packaged model of the time: its own metadata has its lineage
        return {"initialized_from": packaged_source()}
    source = Path(str(init))
    source_run = source.parent.parent  # RUN of RUN/checkpoints/NAME.ckpt
    out: Dict[str, Any] = {"checkpoint": str(source)}
    if source.is_file():
        ckpt = load_checkpoint(source)
        out["commit"] = (ckpt.get("mvgformer") or {}).get("commit")
        out["step"] = ckpt.get("global_step")
        frames = wall_clock(source_run, out["step"]).get("checkpoint_frames")
        if frames is not None:
            out["frames"] = frames
        try:
            out["command"] = run_command(source_run)
        except PackagingError:  # the source's run folder has no Hydra record any more
            pass
        if depth + 1 < MAX_LINEAGE:
            out.update(initialized_from(run_config(ckpt), depth + 1))
    return {"initialized_from": out}


def packaged_source() -> Dict[str, Any]:
    """``init_ckpt=packaged``: the packaged model it started from, as its metadata records it
    (file sha256, commit, command, frames and its own ``initialized_from``); packaging reads it
    before the new pair replaces it. A packaged file that no longer matches its metadata's sha256
    is an error (the run's source cannot be named)."""
    meta = packaged_metadata()
    digest = sha256(packaged_model_path())
    if meta.get("sha256") != digest:
        raise PackagingError(
            f"init_ckpt=packaged: {packaged_model_path()} (sha256 {digest[:12]}) does not match its metadata's "
            f"sha256 ({str(meta.get('sha256'))[:12]}); the run's source cannot be named"
        )
    out: Dict[str, Any] = {"checkpoint": "packaged", "sha256": digest}
    for key in ("commit", "command", "checkpoint_step", "checkpoint_frames", "initialized_from"):
        if key in meta:
            out[key] = meta[key]
    return out


def training_commit(ckpt: Mapping[str, Any], given: Optional[str], where: str) -> str:
    """The commit the run trained at: ``mvgformer.commit`` of its checkpoint (written by
    training), else ``given`` (``--commit``); both, and different, is an error."""
    recorded = (ckpt.get("mvgformer") or {}).get("commit")
    if recorded and given and given != recorded:
        raise PackagingError(f"{where}: the run trained at commit {recorded} (mvgformer.commit), not --commit {given}")
    if not (recorded or given):
        raise PackagingError(
            f"{where}: the checkpoint records no training commit (mvgformer.commit: a run from before "
            "training recorded it); pass --commit SHA, the commit the run trained at"
        )
    return str(recorded or given)


def suite_metrics(
    ckpt: Path, frames: int, out: Path, suite: str = "generalization", overrides: Sequence[str] = ()
) -> Path:
    """Run the suite ``suite`` on ``ckpt`` into ``out``; returns its metrics.json."""
    cmd = [
        str(Path(sys.executable).with_name("mvgformer-suite")),
        f"ckpt={ckpt}",
        f"suite={suite}",
        f"sources.frames={frames}",
        f"hydra.run.dir={out}",
        *overrides,
    ]
    print("running:", " ".join(cmd), flush=True)
    result = subprocess.run(cmd, cwd=ROOT)
    if result.returncode != 0:
        raise PackagingError(f"the suite failed (exit {result.returncode}): {' '.join(cmd)}; see {out}")
    return out / "metrics.json"


def _suite_config(suite_dir: Path):
    path = suite_dir / ".hydra" / "config.yaml"
    if not path.is_file():
        raise PackagingError(f"{path}: missing; --metrics must be the metrics.json of an mvgformer-suite run")
    from mvgformer.tasks.config_tools import register_config_store

    register_config_store()  # the mvgformer.* resolvers the config names
    return OmegaConf.load(path)


def suite_frames(suite_dir: Path) -> Dict[str, Union[int, str]]:
    """Frames per suite set as that suite run's own config made them ({set: count}; a real
    set: ``real <root>``)."""
    from mvgformer.tasks.eval import build_suite_sets

    cfg = _suite_config(suite_dir)
    frames: Dict[str, Union[int, str]] = {}
    for name, spec in build_suite_sets(cfg.suite, cfg.sources).items():
        if "Synthetic" in str(spec.get("_target_", "")):
            frames[name] = int(spec["num_frames"])
        else:
            frames[name] = f"real {spec.get('root')}"
    return frames


def suite_checkpoint(suite_dir: Path) -> Path:
    """The checkpoint a suite run evaluated (its ``ckpt``, relative paths from its cwd)."""
    cfg = _suite_config(suite_dir)
    ckpt = Path(str(cfg.ckpt)).expanduser()
    if not ckpt.is_absolute():
        hydra = suite_dir / ".hydra" / "hydra.yaml"
        cwd = OmegaConf.load(hydra).hydra.runtime.cwd if hydra.is_file() else os.getcwd()
        ckpt = Path(str(cwd)) / ckpt
    return ckpt.resolve()


def per_set(metrics: Mapping[str, Any]) -> dict:
    """{set: {metric: value}} from ``test/<set>/<metric>`` (None stays None: an MPJPE of no match)."""
    table: dict = {}
    for key, value in metrics.items():
        parts = key.split("/")
        if len(parts) == 3 and parts[0] == "test" and parts[2] in SUITE_METRICS:
            table.setdefault(parts[1], {})[parts[2]] = None if value is None else round(float(value), 4)
    return table


def check_suite(table: Mapping[str, Any], sets: Sequence[str], where: Path) -> None:
    """Every set of the suite has its AP and recall (the suite ran to its end)."""
    missing = [s for s in sets if any(table.get(s, {}).get(k) is None for k in ("ap100", "recall500"))]
    if missing:
        raise PackagingError(f"{where}: no test/<set>/ap100 and recall500 for suite sets {missing}")


def evaluation_settings(ckpt: Dict[str, Any], items: Sequence[str], where: str) -> Dict[str, Any]:
    """Set each ``KEY=VALUE`` of ``items`` in the checkpoint's ``hyper_parameters.net`` (in place):
    evaluation-time settings the package ships with (``final_step=peaks``); a key the network
    does not have is refused. Returns them (parsed as YAML scalars)."""
    net = ckpt["hyper_parameters"]["net"]
    known = set(inspect.signature(MVGFormer).parameters)
    out: Dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in known:
            raise PackagingError(f"{where}: --net {item!r} is not KEY=VALUE of a model.net setting")
        out[key] = yaml.safe_load(value)
    net.update(out)
    return out


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def replace_together(staged: Sequence[Path], targets: Sequence[Path]) -> None:
    """Rename each staged file over its target (same folder: atomic renames, the checkpoint first)."""
    for src, dst in zip(staged, targets):
        os.replace(src, dst)


def package(
    run: Path,
    checkpoint: str = "best.ckpt",
    out_dir: Optional[Path] = None,
    frames: int = 50,
    metrics_file: Optional[Path] = None,
    commit: Optional[str] = None,
    overrides: Sequence[str] = (),
    suite: str = "generalization",
    suite_dir: Optional[Path] = None,
    net_settings: Sequence[str] = (),
    selected_by: Optional[str] = None,
) -> Dict[str, Any]:
    """Package ``run`` (see the module docstring); returns the metadata written. ``selected_by``
    says how a checkpoint other than ``best.ckpt`` (the run's monitor's pick) was chosen."""
    source = run / "checkpoints" / checkpoint
    if checkpoint != "best.ckpt" and not selected_by:
        raise PackagingError(
            f"{source}: not the run's best.ckpt; say how it was chosen (--selected-by TEXT), the metadata records it"
        )
    ckpt = load_checkpoint(source)
    settings = evaluation_settings(ckpt, net_settings, str(source))
    trained_at = training_commit(ckpt, commit, str(source))
    cfg = run_config(ckpt)
    command = run_command(run)  # fails early on a run without its .hydra record
    dst = (out_dir or packaged_model_path().parent) / packaged_model_path().name
    meta_dst = dst.with_suffix(".json")
    stage = dst.parent / f".package-{os.getpid()}"
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    try:
        staged = save_weights(stage / dst.name, slim_checkpoint(ckpt))
        print(f"staged {staged} ({staged.stat().st_size / 1e6:.2f} MB)")
        if metrics_file is not None:
            evaluated = suite_checkpoint(metrics_file.parent)
            if evaluated != source.resolve():
                raise PackagingError(
                    f"{metrics_file.parent}/.hydra/config.yaml: the suite evaluated ckpt={evaluated}, "
                    f"not this run's {source.resolve()}"
                )
        else:
            out = suite_dir or ROOT / "outputs" / "package_suite" / time.strftime("%Y%m%d-%H%M%S")
            metrics_file = suite_metrics(staged, frames, out, suite, overrides)
            evaluated = staged
        if not metrics_file.is_file():
            raise PackagingError(f"{metrics_file}: the suite wrote no metrics")
        counts = suite_frames(metrics_file.parent)
        table = per_set(json.loads(metrics_file.read_text()))
        check_suite(table, list(counts), metrics_file)
        common = set(counts.values())
        meta = {
            "file": dst.name,
            "sha256": sha256(staged),
            "storage": "float16 weights, read back as float32",
            "command": command,
            "commit": trained_at,
            "frames": int(cfg["data"]["train"]["num_frames"]),
            "checkpoint_step": ckpt.get("global_step"),
            **wall_clock(run, ckpt.get("global_step")),
            **initialized_from(cfg),
            "cpu": machine_line(),
            "torch": torch.__version__,
            "selected_by": selected_by or f"{cfg.get('monitor')} ({cfg.get('monitor_mode')})",
            "evaluation_settings": settings,
            "suite": {
                "name": str(_suite_config(metrics_file.parent).suite.get("name", suite)),
                "dir": str(metrics_file.parent),
                "evaluated": "these float16 weights" if evaluated == staged else f"{evaluated} (float32)",
                "frames_per_set": common.pop() if len(common) == 1 else counts,
                "metrics": table,
            },
            "config": cfg,
        }
        (stage / meta_dst.name).write_text(json.dumps(meta, indent=1) + "\n")
        replace_together([staged, stage / meta_dst.name], [dst, meta_dst])
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    print(f"wrote {dst} and {meta_dst}")
    return meta


def main(argv: Optional[List[str]] = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="the training run directory")
    parser.add_argument("--checkpoint", default="best.ckpt")
    parser.add_argument("--selected-by", help="how --checkpoint was chosen, where it is not best.ckpt")
    parser.add_argument("--frames", type=int, default=50, help="synthetic frames per suite set")
    parser.add_argument("--metrics", type=Path, help="a suite run's metrics.json (of RUN's checkpoint) instead")
    parser.add_argument("--commit", help="the commit the run trained at, for a checkpoint that does not record it")
    parser.add_argument("--out", type=Path, help="write the pair here instead of the package (a folder)")
    parser.add_argument("--suite", default="generalization", help="the suite config (conf/suite/) to run")
    parser.add_argument("--suite-dir", type=Path, help="the suite run's folder (outputs/package_suite/<time>)")
    parser.add_argument("--override", action="append", default=[], help="an extra Hydra override of the suite run")
    parser.add_argument(
        "--net", action="append", default=[], help="KEY=VALUE: an evaluation-time model.net setting to ship"
    )
    args = parser.parse_args(argv)
    try:
        package(
            args.run,
            args.checkpoint,
            args.out,
            args.frames,
            args.metrics,
            args.commit,
            args.override,
            args.suite,
            args.suite_dir,
            args.net,
            args.selected_by,
        )
    except PackagingError as exc:
        sys.exit(f"package_model: {exc}; nothing was replaced")


if __name__ == "__main__":
    main()
