"""Where MVGFormer's AP100 goes: per true person, whether a pose within 100 mm exists at each stage
from the last decoder layer to the ranked detections, on unseen synthetic frames (seed 1000).

    python benchmarks/recall_stages.py outputs/study/mvgformer/checkpoints/best.ckpt [--frames 100]
        [--filter-threshold 0.1] [--score-threshold 0.1] [--no-nms] [--rig campus] [--cameras CMU1]
        [--final-step none | peaks]

Stages, each a share of the true persons with a pose under 100 / 150 / 300 mm (and the median
error of the nearest pose): (0) the learning-free proposals (:func:`mvgformer.proposals.propose`
on the backbone's heatmaps: what ``query_init=proposals`` starts from) and each decoder layer's
Q queries when none is filtered (and the learning-free last step's, ``model.net.final_step``,
where the checkpoint has it or ``--final-step peaks`` sets it); (1) any of the Q queries after
the last output when no query is filtered between layers (every query refined by every layer);
(2) any query still active after the between-layer filtering (the evaluation's forward); (3) any
active query above the detection threshold; (4) any detection after NMS and the top-K cut, i.e.
the AP100 criterion without the ranking (recall100).
Then AP100 as evaluated (PoseAP over the ranked detections), with the detections re-ranked by
their true error (an oracle ranking of the same detections: what the classifier's scores cost in
the ranking), and with each detection replaced by the most accurate candidate NMS counted as its
duplicate (an oracle pick inside the NMS groups, kept at its detection's score: what the scores
cost in NMS, which keeps the highest-scoring member of a group). That pick draws from every
candidate NMS's rule calls close to the detection, also from other groups, so it bounds the loss
from above; "oracle member of each NMS group" picks within the groups NMS actually forms (each
group's most accurate member, at the group's score): what a better choice inside them could give.
"""

from __future__ import annotations

import argparse
from typing import Dict, List

import torch

from _testset import add_rig_arguments, diagnosed_module, person_errors, print_share_table, rig_frames
from mvgformer.data.collate import collate_samples
from mvgformer.metrics import PoseAP
from mvgformer.model.nms import nearby, nms_groups, postprocess


def nearest(errors: torch.Tensor, num_persons: int) -> List[float]:
    """Per true person, the error of its nearest pose in ``errors`` (N, P); 1e9 when N = 0."""
    return (errors.min(0).values if errors.shape[0] else torch.full((num_persons,), 1e9)).tolist()


def group_oracle(last, cand: torch.Tensor, post: Dict, gt: torch.Tensor, vis: torch.Tensor, K: int):
    """Detections (1, K, J, 3), scores (1, K), valid (1, K): the groups NMS forms over the
    candidates ``cand`` (Q,) of sample 0, each reported by its member nearest a true person, at
    the group's top score (ranked by it)."""
    J = last.poses_3d.shape[2]
    poses, scores = last.poses_3d.new_zeros(1, K, J, 3), last.scores.new_zeros(1, K)
    valid = torch.zeros(1, K, dtype=torch.bool)
    idx = torch.nonzero(cand).flatten()
    if idx.numel() == 0:
        return poses, scores, valid
    rank = (last.scores if last.rank_scores is None else last.rank_scores)[0, idx]  # (C,) what NMS reads
    cp = last.poses_3d[0, idx]  # (C, J, 3)
    err = person_errors(cp, gt, vis).min(1).values  # (C,)
    groups = nms_groups(cp, rank, post["dist_thr"], post["num_nearby_joints"]) if post["nms"] else []
    groups = groups or [(i, [i]) for i in range(len(idx))]
    picked = sorted(((float(rank[top]), members[int(err[members].argmin())]) for top, members in groups), reverse=True)
    for k, (score, member) in enumerate(picked[:K]):
        poses[0, k], scores[0, k], valid[0, k] = cp[member], score, True
    return poses, scores, valid


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ckpt")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1000, help="1000: the in-domain test frames")
    ap.add_argument("--filter-threshold", type=float, default=None, help="default: the checkpoint's")
    ap.add_argument("--score-threshold", type=float, default=None, help="default: the checkpoint's")
    ap.add_argument("--no-nms", action="store_true")
    ap.add_argument("--nms-keep", default=None, help="top | medoid | mean (default: the checkpoint's)")
    add_rig_arguments(ap)
    a = ap.parse_args()
    ckpt, module = diagnosed_module(a)
    net, post = module.net, dict(module.post_cfg)
    if a.filter_threshold is not None:
        net.filter_threshold = a.filter_threshold
    if a.score_threshold is not None:
        post["score_threshold"] = a.score_threshold
    if a.no_nms:
        post["nms"] = False
    if a.nms_keep is not None:
        post["nms_keep"] = a.nms_keep
    ds = rig_frames(ckpt, a)
    names = ["proposals"] + [f"layer {l + 1}, all queries" for l in range(net.eval_layers)]
    if net.final_step != "none":
        names.append(f"the last step ({net.final_step}), all queries")
    names += ["all queries", "active", "above threshold", "detections"]
    stages: Dict[str, List[float]] = {k: [] for k in names}
    ap_eval, ap_oracle, ap_pick, ap_group = PoseAP(), PoseAP(), PoseAP(), PoseAP()
    n_det, n_dup = 0, 0
    with torch.no_grad():
        for i in range(len(ds)):
            b = collate_samples([ds[i]])
            P = int(b["person_valid"][0].sum())
            gt, vis = b["poses_3d"][0, :P], b["joints_vis"][0, :P]
            found = net.proposals(b)
            stages["proposals"] += nearest(person_errors(found.poses[0][found.valid[0]], gt, vis), P)
            net.filter_queries = False
            unfiltered = net(b)
            everything = unfiltered.last
            for name, layer in zip(names[1:], unfiltered.layers):  # each layer, then the last step
                stages[name] += nearest(person_errors(layer.poses_3d[0], gt, vis), P)
            net.filter_queries = True
            last = net(b).last
            stages["all queries"] += nearest(person_errors(everything.poses_3d[0], gt, vis), P)
            active = last.active[0]
            stages["active"] += nearest(person_errors(last.poses_3d[0][active], gt, vis), P)
            cand = active & (last.scores[0] > post["score_threshold"])
            stages["above threshold"] += nearest(person_errors(last.poses_3d[0][cand], gt, vis), P)
            p, s, v, kept = postprocess(last.poses_3d, last.scores, last.active, **post, rank_scores=last.rank_scores)
            e = person_errors(p[0][v[0]], gt, vis)  # (K, P)
            stages["detections"] += nearest(e, P)
            if e.shape[0]:  # detections nearer than 100 mm to a person that is nearer to another detection
                n_det += e.shape[0]
                near = e.min(1).values < 100
                n_dup += int(near.sum()) - int((e.min(0).values < 100).sum())
            args = (b["poses_3d"], b["joints_vis"], b["person_valid"])
            ap_eval.update(p, s, v, *args, frame_ids=b["frame_index"])
            oracle = s.clone()
            if e.shape[0]:
                oracle[0, v[0]] = -e.min(1).values  # nearest true person's error, lower ranks higher
            ap_oracle.update(p, oracle, v, *args, frame_ids=b["frame_index"])
            picked = p.clone()
            cidx = torch.nonzero(cand).flatten()
            n = int(v[0].sum())
            if cidx.numel() and n:
                cp = last.poses_3d[0][cidx]  # (C, J, 3) the candidates
                close = nearby(p[0, :n], cp, post["dist_thr"], post["num_nearby_joints"])  # (n, C), NMS's rule
                close |= cidx[None] == kept[0, :n, None]  # a detection is in its own group
                ce = person_errors(cp, gt, vis).min(1).values  # (C,)
                picked[0, :n] = cp[ce[None].expand(n, -1).masked_fill(~close, float("inf")).argmin(1)]
            ap_pick.update(picked, s, v, *args, frame_ids=b["frame_index"])
            ap_group.update(*group_oracle(last, cand, post, gt, vis, p.shape[1]), *args, frame_ids=b["frame_index"])
    print(
        f"{a.ckpt}: {a.frames} frames, filter_threshold {net.filter_threshold}, "
        f"score_threshold {post['score_threshold']}, nms {post['nms']}, nms_keep {post['nms_keep']}\n"
    )
    print_share_table("stage: the people with a pose", stages)
    m, o, k, g = ap_eval.compute(), ap_oracle.compute(), ap_pick.compute(), ap_group.compute()
    print("\n| detections | AP100 | recall100 | mAP | MPJPE (mm) |\n|---|---|---|---|---|")
    rows = (("as evaluated", m), ("oracle ranking", o), ("oracle pick in the NMS groups", k))
    for name, r in (*rows, ("oracle member of each NMS group", g)):
        print(
            f"| {name} | {float(r['ap100']):.3f} | {float(r['recall100']):.3f} | {float(r['map']):.3f} | "
            f"{float(r['mpjpe']):.1f} |"
        )
    print(f"{n_det} detections, {n_dup} of them within 100 mm of a person another detection is nearer to")


if __name__ == "__main__":
    main()
