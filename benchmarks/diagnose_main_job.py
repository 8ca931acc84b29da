"""Where the CPU main job loses accuracy: the backbone's 2D joints, an oracle triangulation of
them, and the decoder layer by layer, on unseen synthetic frames (the test set's seed 1000).

    python benchmarks/diagnose_main_job.py outputs/study/mvgformer/checkpoints/best.ckpt [--frames 20]
        [--rig shelf | campus | anyrig | a calibration file] [--cameras CMU1] [--final-step peaks]

Prints (1) the 2D error of the heatmap maximum within 3 heatmap pixels of each true joint,
for joints visible in the view (on their person's pixels) and occluded ones; (2) the MPJPE per
person of a confidence-weighted triangulation of those maxima with the true association, from
every view the joint projects into, occluded or not (a reference, not a bound: on three-camera
rigs an occluded view's maximum can pull it off, and the decoder does better there), and the same
from only the views that see the joint on its own pixels (a perfect occlusion-aware fusion); (1b) how
many views see each joint on its own pixels: a joint seen by fewer than two has no triangulation
from visible evidence, whatever reads it; (3) per decoder layer, the MPJPE of the queries
assigned to each person (KNN, as in training) and of the best active query, and for the assigned
queries' visible joints (on their person's pixels) the 2D error of the layer's reference point
(the projection of its input 3D joint) and of its refined 2D joint, and the mean view confidence
of joints visible in the view (on their person's pixels), occluded in it (in the image, on
another person's or the background's pixels) and outside it (uniform: 1 / V); (4) the
learning-free proposals' own recall (the share of the
people with a proposal within 100 / 300 mm: what ``query_init=proposals`` starts from).

With ``--gt-noise SIGMA`` the decoder starts from the true poses plus N(0, SIGMA) mm noise instead
of the query grid (every query cycles over the frame's people): whether the layers refine from
close to the answer, i.e. use the image, or pull the joints back to a learned prior.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from _testset import add_rig_arguments, diagnosed_module, rig_frames
from mvgformer.data.collate import collate_samples
from mvgformer.data.contract import CAMERA_KEYS
from mvgformer.data.synthetic.occlusion import joints_seen
from mvgformer.geometry.network_views import project_to_views, triangulate_from_views
from mvgformer.model import assign
from mvgformer.model.queries import grid_anchors, noisy_gt_anchors


def _mean(values: list) -> str:
    """The mean to three digits and the count, or "n/a" for none."""
    return f"{np.mean(values):.3f} (n={len(values)})" if values else "n/a (n=0)"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("ckpt")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--gt-noise", type=float, default=0.0, help="start from GT + N(0, sigma) mm (0: the query grid)")
    add_rig_arguments(ap)
    a = ap.parse_args()
    ckpt, module = diagnosed_module(a)
    ds = rig_frames(ckpt, a)
    W, H = ds.input_size
    bb = module.net.backbone
    e_vis, e_occ, oracle, oracle_seen = [], [], [], []
    seen_by = []  # per person, (J,) the number of views each joint is visible in (on its own pixels)
    layers = module.net.N
    pair_err = [[] for _ in range(layers)]
    best_err = [[] for _ in range(layers)]
    final_err = []  # the final step's best active query per person (with --final-step peaks)
    # conf_vis: in the view and on its person's pixels; conf_occ: in the view, on another person's
    # or the background's pixels; conf_out: not in the view (behind it, outside the image)
    ref_2d, uv_2d, conf_vis, conf_occ, conf_out = ([[] for _ in range(layers)] for _ in range(5))
    captured = []
    proposal_err = []  # per person, the nearest proposal's MPJPE (mm)
    noise = torch.Generator().manual_seed(0)
    if a.gt_noise > 0:
        module.net.query_init = "refine"  # from batch["init_poses"]
    for layer in module.net.layers:  # each layer's LayerOutput (uv, conf of the refined queries)
        layer.register_forward_hook(lambda mod, inputs, output: captured.append(output))
    with torch.no_grad():
        for i in range(len(ds)):
            s = ds[i]
            _, labels, _ = ds.render(i, labels=True)
            seen_all = joints_seen(labels, s["poses_2d"], s["joints_2d_vis"])  # (V, P, J) on its own pixels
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
                (e_vis if bool(seen_all[v, p, j]) else e_occ).append(float((pred - g).norm()))
                uv[0, v, p * J + j], wt[0, v, p * J + j] = pred, max(float(win.max()), 1e-3)
            seen_by += list(seen_all[:, :P].sum(0))  # (J,) per person
            X, _ = triangulate_from_views(uv, wt, {k: s[k][None] for k in CAMERA_KEYS})
            oracle += (X[0] - s["poses_3d"][:P].reshape(-1, 3)).norm(dim=-1).view(P, J).mean(1).tolist()
            # a perfect occlusion-aware fusion: only the views that see the joint (all, where fewer than 2 do)
            own = seen_all[:, :P].reshape(1, V, P * J)  # point p * J + j
            only = torch.where((own.sum(1, keepdim=True) >= 2) & ~own, torch.zeros_like(wt), wt)
            X, _ = triangulate_from_views(uv, only, {k: s[k][None] for k in CAMERA_KEYS})
            oracle_seen += (X[0] - s["poses_3d"][:P].reshape(-1, 3)).norm(dim=-1).view(P, J).mean(1).tolist()
            b = collate_samples([s])
            gt = b["poses_3d"][0]
            if a.gt_noise > 0:  # the decoder starts from noisy true poses (query_init refine)
                grid = grid_anchors(module.net.Q, b["space_center"].float(), b["space_size"].float())
                b["init_poses"] = noisy_gt_anchors(
                    module.net.Q, b["poses_3d"], b["person_valid"], a.gt_noise, grid, noise
                )
            found = module.net.proposals(b)
            mine = found.poses[0][found.valid[0]]  # (K, J, 3)
            near = (mine[:, None] - gt[None, :P]).norm(dim=-1).mean(-1).min(0).values if mine.shape[0] else None
            proposal_err += near.tolist() if near is not None else [1e9] * P
            anchors = module.net.initial_anchors(b)
            pairs = assign(anchors, b["poses_3d"], b["person_valid"], "knn", module.assign_cfg["k"])
            captured.clear()
            out = module.net(b, pairs)
            person = out.pair_person[0]
            gt2, vis2 = b["poses_2d"][0][:, person], b["joints_2d_vis"][0][:, person]  # (V, R, J, 2), (V, R, J)
            V, R, J = vis2.shape
            own = seen_all[:, person]  # (V, R, J)
            hid = vis2 & ~own
            cams = {k: b[k] for k in CAMERA_KEYS}
            net_px = torch.tensor([float(W), float(H)])
            prev = anchors[0][out.pair_query[0]]  # (R, J, 3) the first layer's input
            for l, lo in enumerate(out.layers):
                pair_err[l] += (lo.pair_poses_3d[0] - gt[person]).norm(dim=-1).mean(-1).tolist()
                r, _ = project_to_views(prev.reshape(1, R * J, 3), cams, (W, H))  # (1, V, R*J, 2) in [0, 1]
                ref_2d[l] += (r[0].view(V, R, J, 2) * net_px - gt2).norm(dim=-1)[own].tolist()
                uv_2d[l] += (lo.pair_poses_2d[0] - gt2).norm(dim=-1)[own].tolist()
                conf = captured[l].conf[0].view(V, R, J)
                conf_vis[l] += conf[own].tolist()
                conf_occ[l] += conf[hid].tolist()
                conf_out[l] += conf[~vis2].tolist()
                prev = lo.pair_poses_3d[0]
            for l, lo in enumerate(module.net(b).layers):
                poses = lo.poses_3d[0][lo.active[0]]
                err = (poses[:, None] - gt[None, :P]).norm(dim=-1).mean(-1).min(0).values.tolist()
                (best_err[l] if l < layers else final_err).extend(err)
    ev, eo, orc = map(np.array, (e_vis, e_occ, oracle))
    print(
        f"2D, visible joints: median {np.median(ev):.2f} px (n={ev.size}, < 4 px {np.mean(ev < 4):.2f}); "
        f"occluded: median {np.median(eo):.2f} px (n={eo.size})"
    )
    print(
        f"oracle triangulation of the heatmap maxima: MPJPE per person median {np.median(orc):.1f} mm, "
        f"mean {np.mean(orc):.1f} mm, < 100 mm {np.mean(orc < 100):.2f}"
    )
    ors = np.array(oracle_seen)
    print(
        f"the same from only the views that see each joint (all views where fewer than 2 do): median "
        f"{np.median(ors):.1f} mm, mean {np.mean(ors):.1f} mm, < 100 mm {np.mean(ors < 100):.2f}"
    )
    sb = torch.stack(seen_by).numpy()  # (people, J)
    print(
        f"views that see each joint (on its own pixels): joints seen by >= 2 views {np.mean(sb >= 2):.2f}, "
        f"by 1 {np.mean(sb == 1):.2f}, by none {np.mean(sb == 0):.2f}; people with every joint seen by >= 2 views "
        f"{np.mean((sb >= 2).all(1)):.2f}, with at most 2 joints seen by fewer {np.mean((sb < 2).sum(1) <= 2):.2f}"
    )
    pe = np.array(proposal_err)
    print(
        f"proposals (learning-free): people with one within 100 mm {np.mean(pe < 100):.2f}, within 300 mm "
        f"{np.mean(pe < 300):.2f}; nearest median {np.median(pe):.1f} mm"
    )
    for l in range(layers):
        print(
            f"layer {l + 1}: assigned (KNN) queries median {np.median(pair_err[l]):.1f} mm; "
            f"best active query per person median {np.median(best_err[l]):.1f} mm; visible joints in 2D: "
            f"reference {np.median(ref_2d[l]):.1f} px -> refined {np.median(uv_2d[l]):.1f} px (median); "
            f"view confidence visible {_mean(conf_vis[l])}, occluded {_mean(conf_occ[l])}, "
            f"outside the view {_mean(conf_out[l])}"
        )
    if final_err:
        fe = np.array(final_err)
        print(
            f"final step ({module.net.final_step}): best active query per person median {np.median(fe):.1f} mm, "
            f"mean {np.mean(fe):.1f} mm, < 100 mm {np.mean(fe < 100):.2f}"
        )


if __name__ == "__main__":
    main()
