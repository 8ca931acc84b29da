"""A learning-free multi-view baseline in the spirit of Dong et al. (2019): per-view 2D joints
from the backbone's heatmaps, cross-view association by reprojection, triangulation, and
grouping along the skeleton (:mod:`mvgformer.proposals`, the pipeline MVGFormer's
``query_init=proposals`` seeds its queries with). Only the 2D backbone is learned; nothing in 3D is.

It returns what :class:`~mvgformer.model.MVGFormer` returns at evaluation (one "layer" with
``poses_3d``, ``scores``, ``active``), so :class:`~mvgformer.lit.MVGFormerModule`, the
checkpoints and the eval / suite / compare entry points treat it like any network.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional, Union

import torch
from hydra.utils import instantiate
from torch import Tensor, nn

from ..geometry import PANOPTIC15
from ..model.backbone import PoseResNet
from ..model.outputs import LayerOutput, NetworkOutput
from ..model.queries import mean_pose
from ..proposals import ProposalSettings, propose

_OWN_KEYS = (
    "backbone",
    "num_joints",
    "peak_threshold",
    "max_peaks",
    "peak_window",
    "max_reprojection_px",
    "min_views",
    "bone_slack",
    "min_joints",
    "undistort_iterations",
)


def _decoder_keys() -> set:
    """The MVGFormer network's arguments: settings a shared config may give the baseline too."""
    import inspect

    from ..model.mvgformer import MVGFormer

    return set(inspect.signature(MVGFormer.__init__).parameters) - {"self"}


class GeometricBaseline(nn.Module):
    """Heatmap peaks -> reprojection association -> triangulation -> skeleton grouping.

    Args:
        backbone: the PoseResNet (or its config); its heatmap head gives the 2D joints.
        num_joints: J (the Panoptic 15-joint convention).
        peak_threshold: minimum heatmap value of a 2D candidate. max_peaks: candidates per view
            and joint type. peak_window: their non-maximum suppression window (heatmap pixels).
        max_reprojection_px: the association gate, in pixels of a 320-pixel-wide input (scaled
            with the network input width).
        min_views: views that must agree on a 3D joint.
        bone_slack: grouping gate (see :func:`~mvgformer.baseline.grouping.group_persons`).
        min_joints: persons with fewer found joints are dropped.
    """

    def __init__(
        self,
        backbone: Union[nn.Module, Mapping[str, Any]],
        num_joints: int = 15,
        peak_threshold: float = ProposalSettings.peak_threshold,  # the pipeline's defaults, one place
        max_peaks: int = ProposalSettings.max_peaks,
        peak_window: int = ProposalSettings.peak_window,
        max_reprojection_px: float = ProposalSettings.max_reprojection_px,
        min_views: int = ProposalSettings.min_views,
        bone_slack: float = ProposalSettings.bone_slack,
        min_joints: int = ProposalSettings.min_joints,
        undistort_iterations: int = ProposalSettings.undistort_iterations,
        **decoder: Any,  # decoder settings a shared config adds (debug=tiny sets model.net.num_queries, ...)
    ):
        super().__init__()
        unknown = sorted(set(decoder) - _decoder_keys())
        if unknown:
            raise ValueError(
                f"model.net (GeometricBaseline): unknown key(s) {unknown}; it takes {sorted(_OWN_KEYS)} and ignores "
                f"the decoder settings of mvgformer.model.MVGFormer"
            )
        self.backbone: PoseResNet = (
            backbone if isinstance(backbone, nn.Module) else instantiate(dict(backbone), _convert_="all")
        )
        if num_joints != len(PANOPTIC15.joints):
            raise ValueError(
                f"the geometric baseline groups the {len(PANOPTIC15.joints)} Panoptic joints; "
                f"got num_joints={num_joints}"
            )
        self.num_joints = num_joints
        self.settings = ProposalSettings(
            peak_threshold=peak_threshold,
            max_peaks=max_peaks,
            peak_window=peak_window,
            max_reprojection_px=max_reprojection_px,
            min_views=min_views,
            bone_slack=bone_slack,
            min_joints=min_joints,
            undistort_iterations=undistort_iterations,
        )
        self.register_buffer("mean_pose", mean_pose(), persistent=False)

    @torch.no_grad()
    def forward(self, batch: Dict[str, Tensor], pairs: Optional[Any] = None) -> NetworkOutput:
        """Poses for a batch.

        Args:
            batch: ``images`` (B, V, 3, H, W) and the camera tensors of the data contract.
        Returns:
            ``layers``: [{``poses_3d`` (B, K, J, 3) mm, ``scores`` (B, K), ``active`` (B, K)}];
            ``peaks``: (uv (B, V, J, M, 2), score, valid) the 2D candidates.
        """
        if pairs is not None:
            raise RuntimeError(
                "the geometric baseline has nothing to train (only its backbone, pre-trained on heatmaps)"
            )
        images = batch["images"]
        _, hm = self.backbone(images.flatten(0, 1), heatmaps=True)  # (B*V, J, H/4, W/4)
        return self.poses_from_heatmaps(hm.view(*images.shape[:2], *hm.shape[1:]), batch)

    @torch.no_grad()
    def poses_from_heatmaps(self, heatmaps: Tensor, batch: Dict[str, Tensor]) -> NetworkOutput:
        """The learning-free part: heatmaps (B, V, J, H_h, W_h) and the batch's cameras -> poses."""
        images = batch["images"]
        H, W = images.shape[-2:]
        found = propose(heatmaps, batch, (W, H), self.settings, self.mean_pose)
        scores = found.scores * found.valid.to(found.scores.dtype)
        return NetworkOutput(
            layers=[
                LayerOutput(poses_3d=found.poses.to(images.dtype), scores=scores.to(images.dtype), active=found.valid)
            ],
            extras={"peaks": found.peaks},
        )
