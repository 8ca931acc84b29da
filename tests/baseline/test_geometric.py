"""The geometric baseline end to end: ideal heatmaps (rendered from the ground truth) must give
back the ground-truth poses; and it runs inside MVGFormerModule like any network."""

import pytest
import torch

from mvgformer.baseline import GeometricBaseline
from mvgformer.lit import MVGFormerModule
from mvgformer.model.nms import postprocess

from ..proposals.ideal import BACKBONE, ideal_heatmaps, synthetic_batch


def test_ideal_heatmaps_give_the_ground_truth():
    batch = synthetic_batch(3)
    net = GeometricBaseline(BACKBONE)
    out = net.poses_from_heatmaps(ideal_heatmaps(batch), batch).layers[0]
    poses, scores, valid, _ = postprocess(out.poses_3d, out.scores, out.active)
    for b in range(3):
        P = int(batch["person_valid"][b].sum())
        gt = batch["poses_3d"][b, :P]
        pred = poses[b][valid[b]]
        assert pred.shape[0] == P
        err = (pred[:, None] - gt[None]).norm(dim=-1).mean(-1).min(0).values  # (P,) mm
        assert torch.all(err < 25.0), err  # 320 x 192 input, stride-4 heatmaps


def test_missing_views_drop_joints_not_persons():
    batch = synthetic_batch(1)
    hm = ideal_heatmaps(batch)
    hm[:, 1:4] = 0  # three of the five views see nothing: two views are left
    net = GeometricBaseline(BACKBONE)
    out = net.poses_from_heatmaps(hm, batch).layers[0]
    assert out.active.sum() >= 1
    hm[:, 1:] = 0  # one view: nothing can be triangulated
    out = net.poses_from_heatmaps(hm, batch).layers[0]
    assert not out.active.any()


def test_runs_inside_the_lightning_module():
    batch = synthetic_batch(1)
    module = MVGFormerModule(
        {"_target_": "mvgformer.baseline.GeometricBaseline", "backbone": BACKBONE}, eval_sets=["CMU0"]
    )
    assert not any(p.requires_grad for p in module.parameters())
    pred = module.predict_poses(batch)
    assert pred["pred_poses"].shape[-2:] == (15, 3)
    module.ap[0].update(
        pred["pred_poses"],
        pred["pred_scores"],
        pred["pred_valid"],
        batch["poses_3d"],
        batch["joints_vis"],
        batch["person_valid"],
    )
    assert set(module.ap[0].compute()) >= {"ap25", "mpjpe"}


def test_a_misspelled_option_is_an_error_but_decoder_settings_are_ignored():
    from mvgformer.baseline import GeometricBaseline

    backbone = {"_target_": "mvgformer.model.PoseResNet", "depth": 18, "width": 8, "deconv_channels": [16, 16, 16]}
    GeometricBaseline(backbone, num_queries=36, d_model=32)  # what debug=tiny adds to model.net
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['peak_treshold'\]"):
        GeometricBaseline(backbone, peak_treshold=0.2)
