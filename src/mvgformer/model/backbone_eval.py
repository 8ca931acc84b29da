"""How well a backbone localises joints in 2D: the heatmap maxima against the true joints.

For every joint that is *visible* in a view (inside the image, annotated, and on its own
person's pixels in the renderer's label map, i.e. not hidden behind someone), the maximum of
that joint's heatmap within ``radius`` heatmap pixels of the true position is refined to
sub-pixel precision (a parabola through the log heatmap per axis, as
:func:`mvgformer.proposals.peaks.heatmap_peaks` does) and compared with the truth, in
network-input pixels.
"""

from __future__ import annotations

from typing import Dict, Optional, Sequence

import numpy as np
import torch
from torch import Tensor

from ..proposals.peaks import log_parabola_step

# the evaluation views of the packaged backbone: every rig it must serve (rig, arrangement)
CHECK_SETS: Dict[str, tuple] = {
    "CMU0": ("panoptic", "CMU0"),
    "CMU1": ("panoptic", "CMU1"),
    "CMU2": ("panoptic", "CMU2"),
    "CMU3": ("panoptic", "CMU3"),
    "CMU4": ("panoptic", "CMU4"),
    "shelf": ("shelf", None),
    "campus": ("campus", None),
}
CHECK_SEED = 777_777  # a dataset seed no pre-training uses


@torch.no_grad()
def joint_errors(heatmaps: Tensor, poses_2d: Tensor, visible: Tensor, stride: float, radius: int = 3) -> np.ndarray:
    """2D errors (input pixels) of the refined heatmap maxima near the true joints.

    Args:
        heatmaps: (V, J, H_h, W_h) one frame's heatmaps.
        poses_2d: (V, P, J, 2) true joints, network-input pixels.
        visible: (V, P, J) bool, the joints to score.
        stride: input pixels per heatmap pixel.
        radius: half-size of the search window, heatmap pixels.
    Returns:
        (N,) errors of the N visible joints whose window overlaps the heatmap.
    """
    V, J, h, w = heatmaps.shape
    v, p, j = visible.nonzero(as_tuple=True)  # (N,) each
    truth = poses_2d[v, p, j].to(heatmaps.dtype)  # (N, 2)
    centre = torch.round((truth + 0.5) / stride - 0.5).long()  # (N, 2) heatmap pixel of the truth
    offsets = torch.arange(-radius, radius + 1)
    xs, ys = centre[:, :1] + offsets, centre[:, 1:] + offsets  # (N, K) window columns / rows
    inside = ((ys >= 0) & (ys < h))[:, :, None] & ((xs >= 0) & (xs < w))[:, None, :]  # (N, K, K)
    maps = heatmaps[v, j]  # (N, h, w)
    rows = maps.gather(1, ys.clamp(0, h - 1)[:, :, None].expand(-1, -1, w))  # (N, K, w)
    win = rows.gather(2, xs.clamp(0, w - 1)[:, None, :].expand(-1, len(offsets), -1))  # (N, K, K)
    win = win.masked_fill(~inside, float("-inf")).flatten(1)  # row-major, as the window reads
    keep = inside.flatten(1).any(1)
    best = win.argmax(1)  # the first maximum
    K = len(offsets)
    x = xs.gather(1, (best % K)[:, None])[:, 0]  # (N,)
    y = ys.gather(1, (best // K)[:, None])[:, 0]
    logh = maps.clamp(min=1e-6).log()
    n = torch.arange(len(v))

    def at(dy: int, dx: int) -> Tensor:  # the log heatmap next to the maximum, clamped to the map
        return logh[n, (y + dy).clamp(0, h - 1), (x + dx).clamp(0, w - 1)]

    c = at(0, 0)
    dx, dy = log_parabola_step(at(0, -1), c, at(0, 1)), log_parabola_step(at(-1, 0), c, at(1, 0))
    pred = (torch.stack([x + dx, y + dy], -1) + 0.5) * stride - 0.5  # (N, 2) input pixels
    return (pred - truth).norm(dim=-1)[keep].double().numpy()


@torch.no_grad()
def dataset_errors(backbone: torch.nn.Module, dataset, frames: int) -> np.ndarray:
    """Errors of the visible joints over the first ``frames`` frames of a synthetic dataset.

    Args:
        backbone: a PoseResNet (``backbone(images, heatmaps=True)`` -> (features, heatmaps)).
        dataset: a :class:`~mvgformer.data.SyntheticMultiViewDataset` (its label maps tell
            which joints are visible).
    """
    out = []
    for i in range(min(frames, len(dataset))):
        sample = dataset[i]
        _, labels, _ = dataset.render(i, labels=True)  # (V, H, W): 0 background, p + 1 person p
        _, hm = backbone(sample["images"], heatmaps=True)
        W, H = dataset.input_size
        stride = W / hm.shape[-1]
        uv, vis = sample["poses_2d"], sample["joints_2d_vis"].clone()
        px = uv.round().long()
        px[..., 0].clamp_(0, W - 1)
        px[..., 1].clamp_(0, H - 1)
        V, P = vis.shape[:2]
        lab = torch.from_numpy(labels).long()
        on_person = lab[torch.arange(V)[:, None, None], px[..., 1], px[..., 0]] == (torch.arange(P) + 1)[None, :, None]
        out.append(joint_errors(hm.float(), uv, vis & on_person, stride))
    return np.concatenate(out) if out else np.zeros(0)


def rig_errors(
    backbone: torch.nn.Module,
    frames: int = 10,
    seed: int = CHECK_SEED,
    input_size: Sequence[int] = (320, 192),
    sets: Optional[Dict[str, tuple]] = None,
) -> Dict[str, dict]:
    """Median / 90th-percentile 2D error of the visible joints on fresh frames of every check set.

    Returns:
        {set name: {"median_px", "p90_px", "joints"}}.
    """
    from ..data import SyntheticMultiViewDataset

    backbone = backbone.eval()
    result = {}
    for name, (rig, cameras) in (sets or CHECK_SETS).items():
        ds = SyntheticMultiViewDataset(
            rig=rig,
            cameras=cameras,
            num_frames=frames,
            seed=seed,
            input_size=tuple(input_size),
            scene={"max_people": 5},
        )
        e = dataset_errors(backbone, ds, frames)
        result[name] = {
            "median_px": float(np.median(e)) if e.size else float("nan"),
            "p90_px": float(np.percentile(e, 90)) if e.size else float("nan"),
            "joints": int(e.size),
        }
    return result
