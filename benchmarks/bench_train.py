"""Throughput of decoder training at the main job's configuration (conf/train.yaml, no overrides).

Two measurements:

``breakdown``: one process, one thread, a hand-written loop of the main job's training step
(the module's own assignment, network, losses, gradient clipping and Adam) on pre-rendered
frames, with every part timed by wrapping the functions that do it: rendering a frame (the
dataset's ``__getitem__``), the frozen backbone, 3D -> 2D projection and undistortion, the
projective attention (its sampling separately), triangulation, the rest of the decoder layers,
the losses, the backward pass and the optimiser step (ms per frame)::

    python benchmarks/bench_train.py breakdown --batch 1 4

``check``: one line to compare a machine with the figures in docs/performance.md: the CPU
(``lscpu``'s model name and the AVX-512 / AMX flags, benchmarks/machine.py), torch, and the
``breakdown`` loop at batch 1 on one core, turned into the main job's training time::

    python benchmarks/bench_train.py check

Run the breakdown on an older checkout with ``PYTHONPATH=/tmp/old/src python benchmarks/bench_train.py
breakdown`` (its code, this script).

``e2e``: real ``mvgformer-train`` runs (rendering in the loop, Lightning, DDP for 2 processes)
of one or several checkouts, timed by the StepTimer callback (benchmarks/step_timer.py) from
the 4th training batch to the last, validation excluded; frames per second over all processes.
Give each checkout with ``--repo`` (e.g. a git worktree of an older commit, run on this venv)
and one backbone file for all (``--weights``) so the runs differ only in their code::

    git worktree add /tmp/old a09b7b0
    python benchmarks/bench_train.py e2e --repo . /tmp/old --batch 1 --procs 1 2 --frames 48
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def breakdown(batches, steps: int, weights: str = None, show: bool = True) -> Dict[str, List[float]]:
    """Seconds per frame of each part (and frames / s) per batch size; printed as a table if ``show``."""
    import torch
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    import mvgformer.model.attention as att
    import mvgformer.model.decoder as dec
    import mvgformer.model.mvgformer as mv
    from mvgformer.data.collate import collate_samples
    from mvgformer.lit import _num_persons
    from mvgformer.model import assign, layer_losses, total_loss
    from mvgformer.tasks.locations import conf_dir
    from mvgformer.tasks.pretrain import read_backbone_weights

    torch.set_num_threads(1)
    T = collections.defaultdict(float)

    def timed(name, fn):
        @functools.wraps(fn)
        def wrapper(*a, **k):
            t = time.perf_counter()
            out = fn(*a, **k)
            T[name] += time.perf_counter() - t
            return out

        return wrapper

    dec.project_to_views = timed("projection + in-image test", dec.project_to_views)
    dec.triangulate_from_views = timed("triangulation (with undistortion)", dec.triangulate_from_views)
    att.ProjectiveAttention.forward = timed("attention", att.ProjectiveAttention.forward)
    att.gather_bilinear = timed("sampling", att.gather_bilinear)
    att.F.grid_sample = timed("sampling", att.F.grid_sample)
    mv.MVGFormer.features = timed("backbone", mv.MVGFormer.features)
    dec.DecoderLayer.forward = timed("decoder layers", dec.DecoderLayer.forward)

    from mvgformer.tasks.config_tools import register_config_store

    register_config_store()
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["pretrain=none"])
    datamodule = instantiate(cfg.data)
    datamodule.setup("fit")
    ds = datamodule.train_set
    module = instantiate(cfg.model, eval_sets=datamodule.eval_set_names)
    if weights and Path(weights).is_file():
        module.net.backbone.load_state_dict(read_backbone_weights(Path(weights)))
    module.train()
    opt = torch.optim.Adam([p for p in module.parameters() if p.requires_grad], lr=1e-3)
    k = module.assign_cfg["k"]
    rows = collections.OrderedDict()
    for B in batches:
        T.clear()
        n = (steps + 2) * B
        ds[0]  # first-use costs (backgrounds) out of the timing
        t = time.perf_counter()
        samples = [ds[i] for i in range(1, n + 1)]
        render = (time.perf_counter() - t) / n
        data = [collate_samples(samples[i * B : (i + 1) * B]) for i in range(steps + 2)]

        def step(batch):
            t0 = time.perf_counter()
            anchors = module.net.initial_anchors(batch)
            pairs = assign(anchors, batch["poses_3d"], batch["person_valid"], "knn", k)
            t1 = time.perf_counter()
            out = module.net(batch, pairs)
            t2 = time.perf_counter()
            positives = torch.zeros(anchors.shape[:2])
            for b, (q, _) in enumerate(pairs):
                positives[b, q] = 1.0
            num = _num_persons(batch)
            per = [
                layer_losses(l, batch, out.pair_batch, out.pair_person, out.pair_mask, positives, num)
                for l in out.layers
            ]
            loss = total_loss(per, module.loss_cfg["weights"], module.loss_cfg["layer_weighting"])["loss"]
            t3 = time.perf_counter()
            opt.zero_grad()
            loss.backward()
            t4 = time.perf_counter()
            torch.nn.utils.clip_grad_norm_(module.parameters(), 0.1)
            opt.step()
            t5 = time.perf_counter()
            for name, dt in (
                ("assignment", t1 - t0),
                ("forward", t2 - t1),
                ("losses", t3 - t2),
                ("backward", t4 - t3),
                ("clip + optimiser", t5 - t4),
            ):
                T[name] += dt

        for b in data[:2]:
            step(b)
        T.clear()
        t = time.perf_counter()
        for b in data[2:]:
            step(b)
        total = (time.perf_counter() - t) / (steps * B)
        per = {name: v / (steps * B) for name, v in T.items()}
        inner = per.get("decoder layers", 0.0)
        attention = per.get("attention", 0.0)
        values = collections.OrderedDict(
            [
                ("rendering + sample (dataset)", render),
                ("backbone (frozen)", per.get("backbone", 0.0)),
                ("projection + in-image test", per.get("projection + in-image test", 0.0)),
                ("attention: sampling", per.get("sampling", 0.0)),
                ("attention: the rest", attention - per.get("sampling", 0.0)),
                ("triangulation (with undistortion)", per.get("triangulation (with undistortion)", 0.0)),
                (
                    "decoder layers: the rest",
                    inner
                    - attention
                    - per.get("projection + in-image test", 0.0)
                    - per.get("triangulation (with undistortion)", 0.0),
                ),
                ("forward: outside the layers", per["forward"] - inner - per.get("backbone", 0.0)),
                ("assignment", per["assignment"]),
                ("losses", per["losses"]),
                ("backward", per["backward"]),
                ("clip + optimiser", per["clip + optimiser"]),
                ("step total (without rendering)", total),
                ("frames / s with rendering, one core", 1.0 / (total + render)),
            ]
        )
        for name, v in values.items():
            rows.setdefault(name, []).append(v)
    if show:
        print("| part | " + " | ".join(f"batch {b}, ms/frame" for b in batches) + " |")
        print("|---|" + "---|" * len(batches))
        for name, vals in rows.items():
            fmt = (lambda v: f"{v:.2f}") if name.startswith("frames") else (lambda v: f"{1000 * v:.1f}")
            print(f"| {name} | " + " | ".join(fmt(v) for v in vals) + " |")
    return rows


def check(steps: int, weights: str) -> None:
    """One line to compare machines: the CPU, and the main job's training step on one core."""
    from machine import machine_line

    rows = breakdown([1], steps, weights, show=False)
    step, render = rows["step total (without rendering)"][0], rows["rendering + sample (dataset)"][0]
    fps = rows["frames / s with rendering, one core"][0]
    minutes = 4800 / (2 * fps) / 60  # the main job: 4800 frames on 2 processes of one core each
    print(
        f"{machine_line()} | main-job training step {1000 * step:.0f} ms + rendering {1000 * render:.0f} ms "
        f"per frame = {fps:.2f} frames/s per core -> about {minutes:.0f} min for the main job's 4800 frames "
        "on 2 processes (validation, test and start-up not counted)"
    )


def e2e(repos, batches, procs, frames: int, weights: str, extra) -> None:
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for repo in repos:
            repo = Path(repo).resolve()
            commit = subprocess.run(
                ["git", "rev-parse", "--short", "HEAD"], cwd=repo, capture_output=True, text=True
            ).stdout.strip()
            for B in batches:
                for P in procs:
                    out = Path(tmp) / f"{commit}_{B}_{P}.json"
                    n = frames * B * P + 3 * B * P  # 3 warm-up steps per process
                    args = [
                        sys.executable,
                        "-m",
                        "mvgformer.tasks.train",
                        f"trainer={'ddp_cpu' if P == 2 else 'cpu'}",
                        f"pretrain.weights={weights}",
                        f"data.train.num_frames={n}",
                        f"data.batch_size={B}",
                        "test=false",
                        "data.eval_sets.CMU0.num_frames=2",
                        "trainer.enable_progress_bar=false",
                        "callbacks.progress_bar=null",
                        f"+callbacks.step_timer={{_target_: step_timer.StepTimer, out: {out}}}",
                        f"hydra.run.dir={Path(tmp) / f'run_{commit}_{B}_{P}'}",
                        *extra,
                    ]
                    env = dict(
                        os.environ,
                        PYTHONPATH=os.pathsep.join([str(repo / "src"), str(HERE)]),
                        OMP_NUM_THREADS="1" if P == 2 else os.environ.get("OMP_NUM_THREADS", "2"),
                    )
                    env.pop("MVGFORMER_DDP_CONFIG", None)
                    t = time.perf_counter()
                    proc = subprocess.run(args, cwd=repo, env=env, capture_output=True, text=True)
                    if proc.returncode != 0 or not out.is_file():
                        print(proc.stderr[-3000:], file=sys.stderr)
                        raise SystemExit(f"run failed: {repo} batch {B} processes {P}")
                    r = json.loads(out.read_text())
                    r.update(repo=str(repo), commit=commit, wall_s=time.perf_counter() - t, processes=P)
                    results.append(r)
                    print(
                        f"{commit} batch {B} processes {P}: {r['fps']:.2f} frames/s "
                        f"({r['frames']} frames in {r['seconds']:.1f} s)",
                        flush=True,
                    )
    print("\n| commit | batch | processes | frames/s |\n|---|---|---|---|")
    for r in results:
        print(f"| {r['commit']} | {r['batch_size']} | {r['processes']} | {r['fps']:.2f} |")
    if len(repos) == 2:
        print()
        for B in batches:
            for P in procs:
                new, old = [
                    next(
                        r
                        for r in results
                        if r["repo"] == str(Path(x).resolve()) and r["batch_size"] == B and r["processes"] == P
                    )
                    for x in repos
                ]
                print(f"batch {B}, {P} processes: {new['commit']} / {old['commit']} = {new['fps'] / old['fps']:.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="mode", required=True)
    b = sub.add_parser("breakdown")
    b.add_argument("--batch", type=int, nargs="+", default=[1, 4])
    b.add_argument("--steps", type=int, default=6)
    b.add_argument("--weights", default=str(ROOT / "src/mvgformer/resources/backbones/pose_resnet_cpu.pt"))
    c = sub.add_parser("check", help="one line: the machine and the main job's step on one core")
    c.add_argument("--steps", type=int, default=20)
    c.add_argument("--weights", default=str(ROOT / "src/mvgformer/resources/backbones/pose_resnet_cpu.pt"))
    e = sub.add_parser("e2e")
    e.add_argument("--repo", nargs="+", default=[str(ROOT)])
    e.add_argument("--batch", type=int, nargs="+", default=[1])
    e.add_argument("--procs", type=int, nargs="+", default=[1, 2])
    e.add_argument("--frames", type=int, default=48, help="timed frames per process and batch element")
    e.add_argument("--weights", default=str(ROOT / "src/mvgformer/resources/backbones/pose_resnet_cpu.pt"))
    e.add_argument("overrides", nargs="*", help="more mvgformer-train overrides for every run")
    a = ap.parse_args()
    if a.mode == "breakdown":
        breakdown(a.batch, a.steps, a.weights)
    elif a.mode == "check":
        check(a.steps, a.weights)
    else:
        e2e(a.repo, a.batch, a.procs, a.frames, a.weights, a.overrides)


if __name__ == "__main__":
    main()
