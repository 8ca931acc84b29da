"""Which score ranks a checkpoint's detections best: AP100 / MPJPE when NMS and the ranking use
the classifier's score or a learning-free evidence of the reported pose, or a product of the two.

    python benchmarks/rank_signals.py RUN/checkpoints/best.ckpt [--frames 50] [--seed 777]
        [--rig shelf] [--cameras CMU1] [--final-step peaks]

The evidence of a pose is :func:`mvgformer.model.evidence.pose_evidence` of the reported pose
(after the learning-free last step where the checkpoint has one): ``height``, the backbone's
heatmaps at its joints' projections, and ``height_seen``, that times the share of the views that
see the joints. Every scorer sees the same candidates (the active queries whose classifier score
is above the detection threshold: ``MVGFormer(score_evidence=...)``'s rule); the rows
"thresholded" apply the detection threshold to the scorer's value instead; ``oracle`` ranks the
detections NMS made with the classifier's score by their true error (what the ranking costs).
"""

from __future__ import annotations

import argparse
from typing import Callable, Dict

import torch

from _testset import add_rig_arguments, diagnosed_module, person_errors, rig_frames
from mvgformer.data.collate import collate_samples
from mvgformer.data.contract import CAMERA_KEYS
from mvgformer.metrics import PoseAP
from mvgformer.model.evidence import SCORE_EVIDENCE, pose_evidence
from mvgformer.model.nms import postprocess

Scorer = Callable[[Dict[str, torch.Tensor]], torch.Tensor]
SCORERS: Dict[str, Scorer] = {
    "score": lambda f: f["score"],
    "height": lambda f: f["height"],
    "height_seen": lambda f: f["height_seen"],
    "score x height (score_evidence=height)": lambda f: f["score"] * f["height"],
    "score x height_seen (score_evidence=height_seen)": lambda f: f["score"] * f["height_seen"],
    "sqrt(score) x height": lambda f: f["score"].sqrt() * f["height"],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ckpt")
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--seed", type=int, default=777, help="not 1000, the main job's test frames")
    add_rig_arguments(ap)
    a = ap.parse_args()
    ckpt, module = diagnosed_module(a)
    net, post = module.net, dict(module.post_cfg)
    ds = rig_frames(ckpt, a)
    W, H = ds.input_size
    metrics = {name: PoseAP() for name in [*SCORERS, "oracle", *(f"{n}, thresholded" for n in SCORERS)]}
    with torch.no_grad():
        for i in range(len(ds)):
            b = collate_samples([ds[i]])
            last = net(b).last
            _, hm = net.backbone(b["images"][0], heatmaps=True)  # (V, J, H_h, W_h)
            cams = {k: b[k] for k in CAMERA_KEYS}
            f = {"score": last.scores[0].float()}
            for kind in SCORE_EVIDENCE[1:]:  # (Q,) each
                f[kind] = pose_evidence(last.poses_3d.float(), hm[None].float(), cams, (W, H), kind)[0]
            cand = last.active & (last.scores > post["score_threshold"])  # (1, Q): the same for every scorer
            truth = (b["poses_3d"], b["joints_vis"], b["person_valid"])
            for name, scorer in SCORERS.items():
                s = scorer(f)[None].clamp(min=1e-9)  # (1, Q) > 0: the threshold below keeps every candidate
                p, ps, v, _ = postprocess(last.poses_3d, s, cand, **{**post, "score_threshold": 0.0})
                metrics[name].update(p, ps, v, *truth, frame_ids=b["frame_index"])
                p2, ps2, v2, _ = postprocess(last.poses_3d, s, last.active, **post)  # the threshold on s
                metrics[f"{name}, thresholded"].update(p2, ps2, v2, *truth, frame_ids=b["frame_index"])
                if name == "score":  # the oracle re-ranks these detections by their true error
                    P = int(b["person_valid"][0].sum())
                    e = person_errors(p[0], b["poses_3d"][0, :P], b["joints_vis"][0, :P])  # (K, P)
                    oracle = -(e.min(1).values if P else torch.zeros(e.shape[0]))
                    metrics["oracle"].update(p, oracle[None], v, *truth, frame_ids=b["frame_index"])
    print(f"{a.ckpt}: {a.frames} frames (seed {a.seed}, {a.rig} {a.cameras or ''}), final step {net.final_step}\n")
    print("| NMS and ranking by | AP100 | AP150 | recall100 | MPJPE (mm) |\n|---|---|---|---|---|")
    for name, m in metrics.items():
        r = m.compute()
        print(
            f"| {name} | {float(r['ap100']):.3f} | {float(r['ap150']):.3f} | {float(r['recall100']):.3f} | "
            f"{float(r['mpjpe']):.1f} |"
        )


if __name__ == "__main__":
    main()
