"""How far the learning-free last step reaches, and what the limb search adds: the share of the true
people under 100 / 150 mm when the step starts from the true poses, from the true poses plus noise,
from the decoder's last layer, and from the last layer after the limb search
(``model.net.final_step_search=limbs``); the best active query per person for the layer's starts.

    python benchmarks/step_basin.py RUN/checkpoints/best.ckpt [--frames 30] [--seed 777] [--rig shelf]
        [--failures]

The step here is the checkpoint's (radius, sigma, rounds, weights; ``product`` uses the layer's
view confidences, uniform ones from the true poses). ``--failures`` lists, for each person still
over 100 mm after the search and the step, its joints over 200 mm, the mean heatmap support of
that joint where the pose puts it and where it truly is, and the nearest true joint (person,
joint) to where it was put: a joint on its mirror limb is the backbone's left / right confusion.
"""

from __future__ import annotations

import argparse
from typing import Dict, List

import torch

from _testset import add_rig_arguments, diagnosed_module, print_share_table, rig_frames
from mvgformer.data.collate import collate_samples
from mvgformer.data.contract import CAMERA_KEYS
from mvgformer.geometry.joints import PANOPTIC15
from mvgformer.model.evidence import heights_at
from mvgformer.model.limb_search import search_limbs


def best_per_person(poses: torch.Tensor, gt: torch.Tensor) -> List[float]:
    """Per true person (P, J, 3), the MPJPE of the nearest of poses (N, J, 3)."""
    return (poses[:, None] - gt[None]).norm(dim=-1).mean(-1).min(0).values.tolist()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("ckpt")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--seed", type=int, default=777, help="not 1000, the main job's test frames")
    ap.add_argument("--failures", action="store_true")
    add_rig_arguments(ap)
    a = ap.parse_args()
    ckpt, module = diagnosed_module(a)
    net = module.net
    net.final_step_search = "none"  # net._step is the step alone; the search runs explicitly below
    ds = rig_frames(ckpt, a)
    W, H = ds.input_size
    noise = torch.Generator().manual_seed(0)
    rows: Dict[str, List[float]] = {
        k: []
        for k in ("true poses", "true + 50 mm", "true + 100 mm", "last layer", "layer, step", "layer, search, step")
    }
    with torch.no_grad():
        for i in range(len(ds)):
            b = collate_samples([ds[i]])
            P = int(b["person_valid"][0].sum())
            gt = b["poses_3d"][0, :P]  # (P, J, 3)
            J = gt.shape[1]
            _, hm = net.backbone(b["images"][0], heatmaps=True)  # (V, J, H_h, W_h)
            V = hm.shape[0]
            cams = {k: b[k] for k in CAMERA_KEYS}
            for name, sd in (("true poses", 0.0), ("true + 50 mm", 50.0), ("true + 100 mm", 100.0)):
                start = gt + sd * torch.randn(gt.shape, generator=noise)  # per coordinate
                conf = torch.full((1, V, P, J), 1.0 / V)
                out, _, _ = net._step(start[None], conf, hm[None], cams, (W, H))
                rows[name] += (out[0] - gt).norm(dim=-1).mean(-1).tolist()
            layers = net(b).layers
            last = layers[net.eval_layers - 1]
            act = last.active[0]
            poses, conf = last.poses_3d[:, act], last.view_conf[:, :, act]  # (1, A, J, 3), (1, V, A, J)
            rows["last layer"] += best_per_person(poses[0], gt)
            stepped, _, _ = net._step(poses, conf, hm[None], cams, (W, H))
            rows["layer, step"] += best_per_person(stepped[0], gt)
            searched, _ = search_limbs(poses, hm[None], cams, (W, H), net.final_step_search_settings)
            found, _, _ = net._step(searched, conf, hm[None], cams, (W, H))
            rows["layer, search, step"] += best_per_person(found[0], gt)
            if a.failures:
                err = (found[0][:, None] - gt[None]).norm(dim=-1).mean(-1)  # (A, P)
                for p in range(P):
                    q = int(err[:, p].argmin())
                    if err[q, p] < 100:
                        continue
                    jerr = (found[0, q] - gt[p]).norm(dim=-1)  # (J,)
                    for j in (jerr > 200).nonzero().flatten().tolist():
                        pts = torch.stack([found[0, q, j], gt[p, j]])[None]  # (1, 2, 3)
                        sup, _ = heights_at(pts, torch.tensor([j, j]), hm[None], cams, (W, H))  # (1, V, 2)
                        near = (found[0, q, j] - gt).norm(dim=-1)  # (P, J)
                        pn, jn = divmod(int(near.argmin()), J)
                        print(
                            f"frame {i} person {p} {PANOPTIC15.joints[j]}: {float(jerr[j]):.0f} mm off; support "
                            f"there {float(sup[0, :, 0].mean()):.2f}, at the truth {float(sup[0, :, 1].mean()):.2f}; "
                            f"nearest true joint: person {pn} {PANOPTIC15.joints[jn]} ({float(near.min()):.0f} mm)"
                        )
    print(
        f"{a.ckpt}: {a.frames} frames (seed {a.seed}, {a.rig}); step {net.final_step_weights}, radius "
        f"{net.final_step_radius}, sigma {net.final_step_sigma}, {net.final_step_iterations} rounds\n"
    )
    print_share_table("the step starts from", rows, (100, 150))


if __name__ == "__main__":
    main()
