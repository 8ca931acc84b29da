"""Synthetic CMU0 frames and their ideal heatmaps (Gaussians at the visible ground-truth joints),
on which the learning-free pipeline must find the ground truth."""

from __future__ import annotations

from typing import Dict

from torch import Tensor

from mvgformer.data import SyntheticMultiViewDataset
from mvgformer.data.collate import collate_samples
from mvgformer.model.heatmaps import gaussian_heatmaps

BACKBONE = {
    "_target_": "mvgformer.model.PoseResNet",
    "depth": 18,
    "width": 8,
    "deconv_channels": [16, 16, 16],
    "frozen": True,
}


def synthetic_batch(n: int = 2, seed: int = 1000) -> Dict[str, Tensor]:
    """n synthetic CMU0 frames (320 x 192 input, up to 4 people), collated."""
    ds = SyntheticMultiViewDataset(
        rig="panoptic", cameras="CMU0", num_frames=n, seed=seed, input_size=[320, 192], scene={"max_people": 4}
    )
    return collate_samples([ds[i] for i in range(n)])


def ideal_heatmaps(batch: Dict[str, Tensor]) -> Tensor:
    """(B, V, 15, 48, 80) Gaussians (sigma 2 heatmap pixels, stride 4) at the visible 2D joints."""
    B, V = batch["images"].shape[:2]
    vis = batch["joints_2d_vis"] & batch["person_valid"][:, None, :, None]
    hm = gaussian_heatmaps(batch["poses_2d"].flatten(0, 1), vis.flatten(0, 1), (48, 80), 4.0, 2.0)
    return hm.view(B, V, 15, 48, 80)
