"""Which views see a joint on its own person's pixels: the occlusion labels of a synthetic frame.

A joint projected into a view (``joints_2d_vis``: in front of the camera, inside the image) can
still be hidden there, behind another person or where no surface of its own person is drawn. The
renderer's label maps say whose surface each pixel shows (0 background, ``p + 1`` person ``p``);
a joint counts as *seen* in a view when the pixel nearest its projection shows its own person.
The maps name persons, not limbs, so a joint behind its own body still counts as seen.
Training reads these labels to teach the fusion which views to trust
(``model.loss.weights.loss_view``, :func:`mvgformer.model.losses.view_loss`).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor


def joints_seen(label_maps: np.ndarray | Tensor, poses_2d: Tensor, joints_2d_vis: Tensor) -> Tensor:
    """The views that see each joint on its own person's pixels.

    Args:
        label_maps: (V, H, W) integer labels at the network input size (0 background, p + 1
            person p).
        poses_2d: (V, P, J, 2) projected joints, network pixels (pixel centres at integers).
        joints_2d_vis: (V, P, J) bool, in front of the camera and inside the image.
    Returns:
        (V, P, J) bool: ``joints_2d_vis`` and the nearest pixel's label is ``p + 1``.
    """
    labels = torch.as_tensor(np.asarray(label_maps)).long()  # (V, H, W)
    V, H, W = labels.shape
    if poses_2d.shape[0] != V or joints_2d_vis.shape != poses_2d.shape[:-1]:
        raise ValueError(
            f"joints_seen: label maps (V={V}), poses_2d {tuple(poses_2d.shape)} and joints_2d_vis "
            f"{tuple(joints_2d_vis.shape)} disagree"
        )
    P = poses_2d.shape[1]
    px = poses_2d[..., 0].round().long().clamp(0, W - 1)  # (V, P, J)
    py = poses_2d[..., 1].round().long().clamp(0, H - 1)
    at = labels[torch.arange(V)[:, None, None], py, px]  # (V, P, J) the label under each joint
    own = torch.arange(1, P + 1)[None, :, None]  # (1, P, 1)
    return joints_2d_vis.bool() & (at == own)
