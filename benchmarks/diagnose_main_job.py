"""Where the CPU main job loses accuracy: the backbone's 2D joints, an oracle triangulation of
them, and the decoder layer by layer, on unseen synthetic frames (the test set's seed 1000).

    python benchmarks/diagnose_main_job.py outputs/study/mvgformer/checkpoints/best.ckpt [--frames 20]

Prints (1) the 2D error of the heatmap maximum within 3 heatmap pixels of each true joint,
for joints visible in the view (on their person's pixels) and occluded ones; (2) the MPJPE per
person of a confidence-weighted triangulation of those maxima with the true association (an
upper bound for anything built on these heatmaps); (3) per decoder layer, the MPJPE of the
queries assigned to each person (KNN, as in training) and of the best active query.
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

from mvgformer.data import SyntheticMultiViewDataset
from mvgformer.data.collate import collate_samples
from mvgformer.lit import MVGFormerModule
from mvgformer.model import assign
from mvgformer.model.geometry_module import triangulate_from_views
from mvgformer.tasks.checkpoint import load_checkpoint
from mvgformer.tasks.eval import training_input_size, training_space

CAMS = ("K", "R", "t", "dist", "image_size", "affine")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("ckpt")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1000)
    a = ap.parse_args()
    torch.set_num_threads(1)
    ckpt = load_checkpoint(a.ckpt)
    module = MVGFormerModule(**ckpt["hyper_parameters"])
    module.load_state_dict(ckpt["state_dict"])
    module.eval()
    _, space = training_space(ckpt)
    W, H = training_input_size(ckpt) or (320, 192)
    ds = SyntheticMultiViewDataset(rig="panoptic", cameras="CMU0", num_frames=a.frames, seed=a.seed, input_size=[W, H],
                                   scene={"max_people": 5}, space=space)
    bb = module.net.backbone
    e_vis, e_occ, oracle = [], [], []
    layers = module.net.N
    pair_err = [[] for _ in range(layers)]
    best_err = [[] for _ in range(layers)]
    with torch.no_grad():
        for i in range(len(ds)):
            s = ds[i]
            _, labels, _ = ds.render(i, labels=True)
            _, hm = bb(s["images"], heatmaps=True)
            V, J, h, w = hm.shape
            st = W / w
            P = int(s["person_valid"].sum())
            uv = torch.zeros(1, V, P * J, 2)
            wt = torch.zeros(1, V, P * J)
            for v, p, j in s["joints_2d_vis"][:, :P].nonzero().tolist():
                g = s["poses_2d"][v, p, j]
                cx, cy = [int(round(c)) for c in ((g + 0.5) / st - 0.5).tolist()]
                x0, x1, y0, y1 = max(cx - 3, 0), min(cx + 4, w), max(cy - 3, 0), min(cy + 4, h)
                if x0 >= x1 or y0 >= y1:
                    continue
                win = hm[v, j, y0:y1, x0:x1]
                yy, xx = divmod(int(win.argmax()), win.shape[1])
                pred = torch.tensor([(xx + x0 + 0.5) * st - 0.5, (yy + y0 + 0.5) * st - 0.5])
                gx, gy = min(max(int(g[0]), 0), W - 1), min(max(int(g[1]), 0), H - 1)
                (e_vis if labels[v, gy, gx] == p + 1 else e_occ).append(float((pred - g).norm()))
                uv[0, v, p * J + j], wt[0, v, p * J + j] = pred, max(float(win.max()), 1e-3)
            X, _ = triangulate_from_views(uv, wt, {k: s[k][None] for k in CAMS})
            oracle += (X[0] - s["poses_3d"][:P].reshape(-1, 3)).norm(dim=-1).view(P, J).mean(1).tolist()
            b = collate_samples([s])
            gt = b["poses_3d"][0]
            anchors = module.net.initial_anchors(b)
            pairs = assign(anchors, b["poses_3d"], b["person_valid"], "knn", module.assign_cfg["k"])
            out = module.net(b, pairs)
            for l, lo in enumerate(out["layers"]):
                pair_err[l] += (lo["pair_poses_3d"][0] - gt[out["pair_person"][0]]).norm(dim=-1).mean(-1).tolist()
            for l, lo in enumerate(module.net(b)["layers"]):
                poses = lo["poses_3d"][0][lo["active"][0]]
                best_err[l] += (poses[:, None] - gt[None, :P]).norm(dim=-1).mean(-1).min(0).values.tolist()
    ev, eo, orc = map(np.array, (e_vis, e_occ, oracle))
    print(f"2D, visible joints: median {np.median(ev):.2f} px (n={ev.size}, < 4 px {np.mean(ev < 4):.2f}); "
          f"occluded: median {np.median(eo):.2f} px (n={eo.size})")
    print(f"oracle triangulation of the heatmap maxima: MPJPE per person median {np.median(orc):.1f} mm, "
          f"< 100 mm {np.mean(orc < 100):.2f}")
    for l in range(layers):
        print(f"layer {l + 1}: assigned (KNN) queries median {np.median(pair_err[l]):.1f} mm; "
              f"best active query per person median {np.median(best_err[l]):.1f} mm")


if __name__ == "__main__":
    main()
