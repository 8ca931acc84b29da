"""query_init=proposals: the learning-free pipeline's poses seed the first query slots."""

from __future__ import annotations

import pytest
import torch

from mvgformer.baseline import GeometricBaseline
from mvgformer.lit import MVGFormerModule
from mvgformer.model import MVGFormer, PoseResNet, assign, grid_anchors
from mvgformer.model.mvgformer import Encoded
from mvgformer.model.queries import proposal_anchors

from ..proposals.ideal import BACKBONE, ideal_heatmaps, synthetic_batch

NET = dict(
    num_queries=16,
    num_layers=2,
    d_model=32,
    n_heads=4,
    n_points=2,
    ffn_dim=64,
    dropout=0.0,
    query_init="proposals",
    num_proposals=6,
)


def _model(**over) -> MVGFormer:
    torch.manual_seed(0)
    backbone = PoseResNet(18, width=8, deconv_channels=(16, 16, 16), frozen=True)
    return MVGFormer(backbone, **{**NET, **over})


def _encoded(model: MVGFormer, batch, heatmaps) -> Encoded:
    enc = model.encode(batch["images"])
    return Encoded(levels=enc.levels, heatmaps=heatmaps)


def _grid(model, batch):
    return grid_anchors(model.Q, batch["space_center"].float(), batch["space_size"].float())


def test_the_filled_slots_are_the_pipelines_poses_which_the_baseline_reports_too():
    batch = synthetic_batch(2)
    hm = ideal_heatmaps(batch)
    model = _model().eval()
    anchors = model.initial_anchors(batch, _encoded(model, batch, hm))  # (B, Q, J, 3)
    base = GeometricBaseline(BACKBONE).poses_from_heatmaps(hm, batch).layers[0]
    grid = _grid(model, batch)
    for b in range(2):
        n = int(base.active[b].sum())
        people = int(batch["person_valid"][b].sum())
        assert n == people  # ideal heatmaps: one proposal per person
        found = base.poses_3d[b][base.active[b]]
        order = torch.argsort(base.scores[b][base.active[b]], descending=True, stable=True)
        torch.testing.assert_close(anchors[b, :n], found[order], atol=1e-3, rtol=0)
        torch.testing.assert_close(anchors[b, n:], grid[b, n:])  # the rest: the grid
        gt = batch["poses_3d"][b, :people]
        err = (anchors[b, :n, None] - gt[None]).norm(dim=-1).mean(-1).min(1).values  # (n,) mm
        assert (err < 25.0).all(), err  # they are the people


def test_a_frame_without_proposals_gets_the_grid():
    batch = synthetic_batch(1)
    model = _model().eval()
    anchors = model.initial_anchors(batch, _encoded(model, batch, torch.zeros_like(ideal_heatmaps(batch))))
    torch.testing.assert_close(anchors, _grid(model, batch))


@pytest.mark.parametrize("n", [0, 1, 3, 9])
def test_the_query_count_is_as_configured_whatever_the_number_of_proposals(n):
    g = torch.Generator().manual_seed(n)
    grid = torch.randn(2, 10, 15, 3, generator=g)
    poses = torch.randn(2, max(n, 1), 15, 3, generator=g) + 1000
    valid = torch.zeros(2, max(n, 1), dtype=torch.bool)
    valid[:, :n] = True
    scores = torch.rand(2, max(n, 1), generator=g)
    for copies in (1, 2):
        out = proposal_anchors(grid, poses, valid, scores, slots=4, copies=copies, jitter=50.0, generator=g)
        assert out.shape == grid.shape
        filled = min(4, n * copies)
        torch.testing.assert_close(out[:, filled:], grid[:, filled:])  # the grid past the filled slots
        if n:
            best = poses.gather(1, scores.argmax(1)[:, None, None, None].expand(-1, 1, 15, 3))
            torch.testing.assert_close(out[:, :1], best)  # slot 0: the best proposal, unjittered
        if n and copies == 2 and n < 4:  # slot n: the best one's jittered copy (a rigid shift)
            shift = out[:, n] - out[:, 0]  # (B, J, 3)
            torch.testing.assert_close(shift, shift[:, :1].expand_as(shift), atol=1e-3, rtol=0)
            assert shift.abs().max() > 0


def test_gradients_reach_the_decoder_and_not_the_proposals():
    batch = synthetic_batch(1)
    model = _model().train()
    enc = _encoded(model, batch, ideal_heatmaps(batch))
    anchors = model.initial_anchors(batch, enc)
    assert not anchors.requires_grad
    pairs = assign(anchors, batch["poses_3d"], batch["person_valid"], "knn", 2)
    assert {int(q) for q in pairs[0][0]} & set(range(int(batch["person_valid"].sum())))  # proposals assigned
    out = model(batch, pairs, anchors=anchors, encoded=enc)
    out.layers[-1].pair_poses_3d.abs().mean().backward()
    head = model.layers[-1].pose_embed.MLP.layers[-1]  # (the 3D references are detached between layers)
    assert head.weight.grad is not None and head.weight.grad.abs().sum() > 0
    assert all(p.grad is None for p in model.backbone.parameters())


def test_bad_proposal_settings_are_named():
    with pytest.raises(ValueError, match="num_proposals"):
        _model(num_proposals=0)
    with pytest.raises(ValueError, match="proposal_settings: unknown key"):
        _model(proposal_settings={"peak_treshold": 0.2})
    with pytest.raises(ValueError, match="view_weights must be one of"):
        _model(view_weights="heat")


def test_the_lightning_module_trains_a_step_with_proposals_and_heatmap_weights():
    batch = synthetic_batch(1)
    net = {"_target_": "mvgformer.model.MVGFormer", "backbone": BACKBONE, **NET, "view_weights": "gated"}
    module = MVGFormerModule(net, eval_sets=["CMU0"])
    loss = module.training_step(batch, 0)
    loss.backward()
    assert torch.isfinite(loss)
    assert module.net.layers[0].heat_gain.grad is not None
