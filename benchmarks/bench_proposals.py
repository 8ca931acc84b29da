"""What proposal-seeded queries cost: the main job's training step with ``query_init=grid`` and
with ``query_init=proposals`` (the default's queries; both with the learned view weights,
``lever=learned_weights``), at 5 and at 10 Panoptic views, and the
learning-free pipeline alone (heatmaps -> poses, the baseline's cost without its backbone).

    python benchmarks/bench_proposals.py [--views 5 10] [--steps 8]
    PYTHONPATH=/tmp/old/src python benchmarks/bench_proposals.py --pipeline-only   # an older checkout

One process, one thread; frames pre-rendered (rendering excluded); the two step kinds are timed
alternately, step by step, so that a change in the machine's load reaches both alike. The step
is the module's own training_step (backbone, proposals, assignment, decoder, losses), backward
and Adam. Prints one table row per view count (ms per step, median over the steps).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
# ten HD cameras of the Panoptic dome: CMU0's five, CMU0ex7's two more, three others
CAMERAS = {5: ["00_03", "00_06", "00_12", "00_13", "00_23"]}
CAMERAS[10] = CAMERAS[5] + ["00_10", "00_16", "00_01", "00_19", "00_28"]


def frames(views: int, n: int):
    from mvgformer.data import SyntheticMultiViewDataset
    from mvgformer.data.collate import collate_samples

    ds = SyntheticMultiViewDataset(
        rig="panoptic", cameras=CAMERAS[views], num_frames=n, seed=7, input_size=[320, 192], scene={"max_people": 5}
    )
    return [collate_samples([ds[i]]) for i in range(n)]


def pipeline_ms(batches) -> float:
    """Median ms of the learning-free pipeline on the batches' ideal heatmaps (old or new code)."""
    from mvgformer.model.heatmaps import gaussian_heatmaps

    try:
        from mvgformer.model.queries import mean_pose
        from mvgformer.proposals import ProposalSettings, propose

        def run(hm, b):
            return propose(hm, b, (320, 192), ProposalSettings(), mean_pose())
    except ImportError:  # a checkout before mvgformer.proposals: the baseline's own loop
        from mvgformer.baseline import GeometricBaseline

        base = GeometricBaseline(
            {
                "_target_": "mvgformer.model.PoseResNet",
                "depth": 18,
                "width": 8,
                "deconv_channels": [16, 16, 16],
                "frozen": True,
            }
        )

        def run(hm, b):
            return base.poses_from_heatmaps(hm, b)

    times = []
    for b in batches:
        B, V = b["images"].shape[:2]
        vis = b["joints_2d_vis"] & b["person_valid"][:, None, :, None]
        hm = gaussian_heatmaps(b["poses_2d"].flatten(0, 1), vis.flatten(0, 1), (48, 80), 4.0, 2.0).view(
            B, V, 15, 48, 80
        )
        t = time.perf_counter()
        run(hm, b)
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times[1:])


def modules(overrides):
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    from mvgformer.tasks.config_tools import register_config_store
    from mvgformer.tasks.locations import conf_dir
    from mvgformer.tasks.pretrain import read_backbone_weights

    register_config_store()
    weights = read_backbone_weights(ROOT / "src/mvgformer/resources/backbones/pose_resnet_cpu.pt")
    out = {}
    for name, extra in overrides.items():
        with initialize_config_dir(str(conf_dir()), version_base="1.3"):
            cfg = compose("train", overrides=["pretrain=none", *extra])
        torch.manual_seed(0)
        module = instantiate(cfg.model, eval_sets=["CMU0"])
        module.net.backbone.load_state_dict(weights)
        module.train()
        opt = torch.optim.Adam([p for p in module.parameters() if p.requires_grad], lr=1e-3)
        out[name] = (module, opt)
    return out


def step(module, opt, batch) -> float:
    t = time.perf_counter()
    loss = module.training_step(batch, 0)
    opt.zero_grad()
    loss.backward()
    opt.step()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--views", type=int, nargs="+", default=[5, 10])
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--pipeline-only", action="store_true", help="time the learning-free pipeline alone")
    a = ap.parse_args()
    torch.set_num_threads(1)
    import logging
    import warnings

    warnings.filterwarnings("ignore")
    logging.getLogger("lightning").setLevel(logging.ERROR)
    if a.pipeline_only:
        print("| views | learning-free pipeline, ideal heatmaps (ms, median) |\n|---|---|")
        for V in a.views:
            print(f"| {V} | {pipeline_ms(frames(V, a.steps + 1)):.1f} |")
        return
    nets = modules({"grid": ["lever=grid", "model.net.view_weights=learned"], "proposals": ["lever=learned_weights"]})
    print("| views | grid step (ms) | proposals step (ms) | ratio | pipeline alone, ideal heatmaps (ms) |")
    print("|---|---|---|---|---|")
    for V in a.views:
        data = frames(V, a.steps + 2)
        times = {k: [] for k in nets}
        for i, b in enumerate(data):
            for name, (module, opt) in nets.items():
                dt = step(module, opt, b)
                if i >= 2:  # two warm-up steps
                    times[name].append(dt)
        g, p = (1000 * statistics.median(times[k]) for k in ("grid", "proposals"))
        print(f"| {V} | {g:.0f} | {p:.0f} | {p / g:.2f} | {pipeline_ms(data):.1f} |")


if __name__ == "__main__":
    main()
