import math

import pytest
import torch

from mvgformer.model import layer_weights, sigmoid_focal_loss
from mvgformer.model.losses import (
    inverse_sigmoid,
    layer_losses,
    quality_focal_loss,
    quality_targets,
    total_loss,
    view_loss,
)
from mvgformer.model.outputs import LayerOutput


def test_focal_loss_hand_values():
    # p = sigmoid(0) = 0.5; target 1: ce = ln 2, (1 - p_t)^2 = 0.25, alpha 0.25
    v = sigmoid_focal_loss(torch.tensor([0.0, 0.0]), torch.tensor([1.0, 0.0]))
    assert v[0].item() == pytest.approx(math.log(2) * 0.25 * 0.25)
    assert v[1].item() == pytest.approx(math.log(2) * 0.25 * 0.75)


def test_inverse_sigmoid_clamps():
    assert inverse_sigmoid(torch.tensor([0.0])).item() == pytest.approx(math.log(1e-5))
    assert inverse_sigmoid(torch.tensor([0.5])).item() == 0.0


def test_layer_weightings():
    assert layer_weights(4, "none") == [1, 1, 1, 1]
    assert layer_weights(4, "final_only") == [0, 0, 0, 1]
    assert layer_weights(4, "linear") == [0.25, 0.5, 0.75, 1.0]
    assert layer_weights(3, "exp") == [0.25, 0.5, 1.0]
    with pytest.raises(ValueError):
        layer_weights(2, "cosine")


def test_2d_loss_uses_each_views_own_visibility():
    """Pair 0 is visible only in view 0, pair 1 only in view 1 (where the published code's
    view-major weights would be misaligned)."""
    B, V, P, J = 1, 2, 2, 1
    batch = {
        "poses_3d": torch.zeros(B, P, J, 3),
        "joints_vis": torch.ones(B, P, J, dtype=torch.bool),
        "poses_2d": torch.zeros(B, V, P, J, 2),
        "joints_2d_vis": torch.tensor([[[[True], [False]], [[False], [True]]]]),  # (B, V, P, J)
    }
    pred2d = torch.zeros(B, V, 2, J, 2)
    pred2d[0, 0, 0] = 3.0  # visible error: pair 0 in view 0
    pred2d[0, 1, 0] = 100.0  # invisible: pair 0 in view 1
    pred2d[0, 1, 1] = 5.0  # visible: pair 1 in view 1
    pred2d[0, 0, 1] = 100.0  # invisible
    layer = LayerOutput(
        poses_3d=torch.zeros(B, 4, J, 3),
        scores=torch.zeros(B, 4),
        active=torch.ones(B, 4, dtype=torch.bool),
        logits=torch.zeros(B, 4, 2),
        pair_poses_3d=torch.zeros(B, 2, J, 3),
        pair_poses_2d=pred2d,
    )
    out = layer_losses(
        layer,
        batch,
        torch.zeros(1, 2, dtype=torch.long),
        torch.tensor([[0, 1]]),
        torch.ones(1, 2, dtype=torch.bool),
        torch.zeros(1, 4),
        num_samples=2.0,
    )
    # (3 + 3 + 5 + 5) / (num_samples 2 * V 2 * J 1 * 2 coords)
    assert out["loss_2d"].item() == pytest.approx(16 / 8)
    assert out["loss_3d"].item() == 0.0


def test_quality_focal_loss_hand_values_and_minimum_at_the_target():
    # p = 0.5, t = 0.8: BCE = -(0.8 ln 0.5 + 0.2 ln 0.5) = ln 2, |t - p|^2 = 0.09, alpha 0.25
    v = quality_focal_loss(torch.tensor([0.0, 0.0]), torch.tensor([0.8, 0.0]))
    assert v[0].item() == pytest.approx(math.log(2) * 0.09 * 0.25)
    assert v[1].item() == pytest.approx(math.log(2) * 0.25 * 0.75)
    logits = torch.linspace(-6, 6, 2401)
    best = logits[quality_focal_loss(logits, torch.full_like(logits, 0.3)).argmin()].sigmoid()
    assert best.item() == pytest.approx(0.3, abs=2e-3)


def test_quality_targets_from_the_pairs_errors():
    """Pairs 50 mm and 100 mm off (every joint); query 2 has two pairs and takes the better one;
    a padded pair (weight 0) leaves its query at 0."""
    J = 2
    gt = torch.zeros(1, 4, J, 3)
    pred = gt.clone()
    pred[0, 0, :, 0] = 50.0  # pair 0 -> query 1, 50 mm
    pred[0, 1, :, 1] = 100.0  # pair 1 -> query 2, 100 mm
    pred[0, 2, :, 2] = 30.0  # pair 2 -> query 2, 30 mm (the better one)
    pred[0, 3] = 7.0  # padding -> query 0
    vis = torch.ones(1, 4, J)
    vis[0, 3] = 0
    vis[0, 1, 1] = 0  # pair 1: only joint 0 counts (also 100 mm)
    t = quality_targets(pred, gt, vis, torch.tensor([[1, 2, 2, 0]]), num_queries=4, tau=100.0)
    expected = torch.tensor([[0.0, math.exp(-0.5), math.exp(-0.3), 0.0]])
    torch.testing.assert_close(t, expected)


def test_layer_losses_with_quality_targets_use_the_output_error():
    """One pair, 100 mm off: the classification term is the quality focal loss at target
    exp(-1) on logit 1 of its query, and the negatives' terms are those of the focal loss."""
    B, V, J, Q = 1, 1, 1, 3
    batch = {
        "poses_3d": torch.zeros(B, 1, J, 3),
        "joints_vis": torch.ones(B, 1, J, dtype=torch.bool),
        "poses_2d": torch.zeros(B, V, 1, J, 2),
        "joints_2d_vis": torch.ones(B, V, 1, J, dtype=torch.bool),
    }
    pair3d = torch.tensor([[[[100.0, 0.0, 0.0]]]])
    layer = LayerOutput(
        poses_3d=torch.zeros(B, Q, J, 3),
        scores=torch.zeros(B, Q),
        active=torch.ones(B, Q, dtype=torch.bool),
        logits=torch.zeros(B, Q, 2),
        pair_poses_3d=pair3d,
        pair_poses_2d=torch.zeros(B, V, 1, J, 2),
    )
    args = (layer, batch, torch.zeros(1, 1, dtype=torch.long), torch.zeros(1, 1, dtype=torch.long))
    args += (torch.ones(1, 1, dtype=torch.bool), torch.tensor([[0.0, 1.0, 0.0]]), 1.0)
    out = layer_losses(*args, pair_query=torch.tensor([[1]]), quality_tau=100.0)
    t = math.exp(-1.0)
    positive = math.log(2) * (t - 0.5) ** 2 * 0.25  # BCE at p = 0.5 is ln 2 for any target
    negative = math.log(2) * 0.25 * 0.75  # p = 0.5, target 0
    assert out["loss_ce"].item() == pytest.approx(positive + 5 * negative)
    binary = layer_losses(*args)["loss_ce"].item()
    assert binary == pytest.approx(math.log(2) * 0.25 * 0.25 + 5 * negative)
    with pytest.raises(ValueError, match="pair_query"):
        layer_losses(*args, quality_tau=100.0)


def test_view_loss_hand_values():
    """-log of the weight on the views that see the joint, over joints seen by >= 2 views."""
    conf = torch.tensor([0.5, 0.3, 0.2])[None, :, None, None].repeat(1, 1, 1, 3)  # (B=1, V=3, R=1, J=3)
    seen = torch.tensor([[True, False, True], [False, False, True], [True, True, True]]).T  # (V, J)
    seen = seen[None, :, None, :]  # joint 0: views 0, 2; joint 1: view 2 alone; joint 2: all
    got = view_loss(conf, seen, num_samples=2.0)
    # joint 0: -log 0.7; joint 1 (one view) not counted; joint 2: -log 1 = 0; / (2 persons * 3 joints)
    assert got.item() == pytest.approx(-math.log(0.7) / 6)
    assert view_loss(conf, torch.zeros_like(seen), 1.0).item() == 0.0


def _view_layer(conf):
    B, V, R, J = conf.shape
    return LayerOutput(
        poses_3d=torch.zeros(B, 4, J, 3),
        scores=torch.zeros(B, 4),
        active=torch.ones(B, 4, dtype=torch.bool),
        logits=torch.zeros(B, 4, 2),
        pair_poses_3d=torch.zeros(B, R, J, 3),
        pair_poses_2d=torch.zeros(B, V, R, J, 2),
        pair_view_conf=conf,
    )


def test_layer_losses_add_the_view_term_only_with_labels_and_skip_padded_pairs():
    B, V, P, J = 1, 2, 1, 1
    batch = {
        "poses_3d": torch.zeros(B, P, J, 3),
        "joints_vis": torch.ones(B, P, J, dtype=torch.bool),
        "poses_2d": torch.zeros(B, V, P, J, 2),
        "joints_2d_vis": torch.ones(B, V, P, J, dtype=torch.bool),
    }
    conf = torch.tensor([[[[0.9], [0.5]], [[0.1], [0.5]]]])  # (B, V, R=2, J): pair 1 is padding
    args = (torch.zeros(1, 2, dtype=torch.long), torch.zeros(1, 2, dtype=torch.long))
    mask = torch.tensor([[True, False]])
    assert "loss_view" not in layer_losses(_view_layer(conf), batch, *args, mask, torch.zeros(1, 4), 1.0)
    seen = {**batch, "joints_2d_seen": torch.ones(B, V, P, J, dtype=torch.bool)}
    # both views see the joint: all the weight is on seeing views, 0 for the real pair
    assert layer_losses(_view_layer(conf), seen, *args, mask, torch.zeros(1, 4), 1.0)["loss_view"].item() == 0.0
    seen["joints_2d_seen"] = torch.tensor([[[[True]], [[False]]]])  # only view 0 sees it: not counted
    assert layer_losses(_view_layer(conf), seen, *args, mask, torch.zeros(1, 4), 1.0)["loss_view"].item() == 0.0
    V3 = torch.tensor([[[[0.6], [0.3]], [[0.3], [0.3]], [[0.1], [0.4]]]])  # (B, V=3, R=2, J)
    b3 = {k: (torch.ones(B, 3, P, J, dtype=torch.bool) if "vis" in k else v) for k, v in batch.items()}
    b3["poses_2d"] = torch.zeros(B, 3, P, J, 2)
    b3["joints_2d_seen"] = torch.tensor([True, True, False])[None, :, None, None]  # views 0, 1 see it
    got = layer_losses(_view_layer(V3), b3, *args, mask, torch.zeros(1, 4), 1.0)["loss_view"].item()
    assert got == pytest.approx(-math.log(0.9))  # the padded pair (0.6 on a non-seeing view) is left out


def test_total_loss_weights_the_view_term_and_needs_it_when_weighted():
    one = {"loss_3d": torch.tensor(1.0), "loss_2d": torch.tensor(2.0), "loss_ce": torch.tensor(3.0)}
    with_view = {**one, "loss_view": torch.tensor(4.0)}
    w = {"loss_3d": 1.0, "loss_2d": 1.0, "loss_ce": 1.0, "loss_view": 0.5}
    assert total_loss([with_view, with_view], w)["loss"].item() == pytest.approx(2 * (6 + 2))
    assert total_loss([one, one], {**w, "loss_view": 0.0})["loss"].item() == pytest.approx(12)
    with pytest.raises(ValueError, match="occlusion_labels"):
        total_loss([one, one], w)
