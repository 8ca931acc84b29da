"""Which signal picks the most accurate of a person's candidate poses (what NMS keeps from a group):
per true person, its candidates are the active queries above the detection threshold within
300 mm of it after the last output layer (with ``--final-step peaks``, the learning-free step);
each signal picks one, and the table gives the share of the people whose pick is under 100 mm.

    python benchmarks/nms_pick.py RUN/checkpoints/best.ckpt [--frames 40] [--seed 777] [--rig shelf]
        [--final-step peaks]

Signals: the classifier's score (what NMS uses), the mean over the joints of the joint heatmap's
value at the pose's projection averaged over the views it projects into (``height mean``), the
least such value over the joints (``height min``), the least mean shift by the last step, the
score x height mean, the least view-weighted reprojection residual of the step's 2D peaks, and
the oracle (the candidate nearest the person).
"""

from __future__ import annotations

import argparse
import collections
from typing import Dict, List

import numpy as np
import torch

from _testset import add_rig_arguments, diagnosed_module, rig_frames
from mvgformer.data.collate import collate_samples
from mvgformer.data.contract import CAMERA_KEYS
from mvgformer.geometry.network_views import project_to_views
from mvgformer.model.peak_snap import snap_to_peaks


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("ckpt")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--seed", type=int, default=777, help="not 1000, the main job's test frames")
    add_rig_arguments(ap)
    a = ap.parse_args()
    ckpt, module = diagnosed_module(a)
    net = module.net
    ds = rig_frames(ckpt, a)
    W, H = ds.input_size
    size = torch.tensor([float(W), float(H)])
    groups: Dict[tuple, List[np.ndarray]] = collections.defaultdict(list)
    with torch.no_grad():
        for i in range(len(ds)):
            b = collate_samples([ds[i]])
            out = net(b)
            last, before = out.layers[-1], out.layers[-2] if len(out.layers) > 1 else out.layers[-1]
            _, hm = net.backbone(b["images"][0], heatmaps=True)  # (V, J, H_h, W_h)
            P = int(b["person_valid"][0].sum())
            gt = b["poses_3d"][0, :P]  # (P, J, 3)
            Q, J = last.poses_3d.shape[1:3]
            cams = {k: b[k] for k in CAMERA_KEYS}
            r, inside = project_to_views(last.poses_3d[0].reshape(1, Q * J, 3), cams, (W, H))  # (1, V, L, 2)
            _, height = snap_to_peaks(hm[None], r * size, W / hm.shape[-1], 0, 1.0)  # (1, V, L) at the projection
            per_joint = (height * inside).sum(1) / inside.sum(1).clamp(min=1)  # (1, L)
            per_joint = per_joint.view(Q, J)
            resid = (r * size - last.poses_2d[0].reshape(1, -1, Q * J, 2)).norm(dim=-1)  # (1, V, L)
            resid = (last.view_conf[0].reshape(1, -1, Q * J) * resid).sum(1).view(Q, J).mean(-1)  # (Q,)
            shift = (last.poses_3d[0] - before.poses_3d[0]).norm(dim=-1).mean(-1)  # (Q,)
            err = (last.poses_3d[0][:, None] - gt[None]).norm(dim=-1).mean(-1)  # (Q, P)
            e, person = err.min(1)
            cand = last.active[0] & (last.scores[0] > module.post_cfg["score_threshold"]) & (e < 300)
            for q in cand.nonzero().flatten().tolist():
                row = [e[q], last.scores[0, q], per_joint[q].mean(), per_joint[q].min(), shift[q], resid[q]]
                groups[(i, int(person[q]))].append(np.array([float(x) for x in row]))
    pickers = {
        "score": lambda g: g[:, 1].argmax(),
        "height mean": lambda g: g[:, 2].argmax(),
        "height min": lambda g: g[:, 3].argmax(),
        "least step shift": lambda g: g[:, 4].argmin(),
        "score x height": lambda g: (g[:, 1] * g[:, 2]).argmax(),
        "least residual": lambda g: g[:, 5].argmin(),
        "oracle": lambda g: g[:, 0].argmin(),
    }
    print(f"{a.ckpt}: {a.frames} frames (seed {a.seed}, {a.rig}), final step {net.final_step}, {len(groups)} people\n")
    print("| pick by | people under 100 mm | median mm |\n|---|---|---|")
    for name, pick in pickers.items():
        picked = np.array([g[pick(g), 0] for g in map(np.stack, groups.values())])
        print(f"| {name} | {np.mean(picked < 100):.3f} | {np.median(picked):.1f} |")


if __name__ == "__main__":
    main()
