import pytest
import torch

from mvgformer.geometry.network_views import project_to_views
from mvgformer.model import assign

from .conftest import make_batch, tiny_model


def test_eval_forward_shapes(batch):
    model = tiny_model().eval()
    with torch.no_grad():
        out = model(batch)
    assert len(out.layers) == 2
    for layer in out.layers:
        assert layer.poses_3d.shape == (2, 16, 15, 3)
        assert layer.scores.shape == (2, 16) and ((layer.scores >= 0) & (layer.scores <= 1)).all()
        assert layer.poses_2d.shape == (2, 5, 16, 15, 2)
        assert layer.view_conf.shape == (2, 5, 16, 15)
        assert layer.active.shape == (2, 16) and layer.active.dtype == torch.bool
        torch.testing.assert_close(layer.view_conf.sum(1), torch.ones(2, 16, 15))
        assert torch.isfinite(layer.poses_3d).all()


def test_training_forward_gives_pair_outputs_and_gradients_reach_g_theta(batch):
    model = tiny_model().train()
    anchors = model.initial_anchors(batch)
    pairs = assign(anchors, batch["poses_3d"], batch["person_valid"], "knn", 3)
    out = model(batch, pairs)
    last = out.layers[-1]
    assert last.pair_poses_3d.shape == (2, 6, 15, 3)
    assert last.pair_poses_2d.shape == (2, 5, 6, 15, 2)
    (last.pair_poses_3d - batch["poses_3d"][0, 0]).abs().mean().backward()
    head = model.layers[-1].pose_embed.MLP.layers
    assert head[-1].weight.grad is not None and head[-1].weight.grad[:2].abs().sum() > 0  # 2D offsets
    assert head[-1].weight.grad[2].abs().sum() > 0  # confidence logit, through the weighted DLT
    assert head[0].weight.grad.abs().sum() > 0


def test_geometry_module_recovers_ground_truth_from_a_2d_oracle(batch):
    """g_theta replaced by an oracle that moves every projection onto the true 2D joint."""
    model = tiny_model(num_queries=2, num_layers=1).eval()
    layer = model.layers[0]
    gt = batch["poses_3d"]  # (B, 2, 15, 3): query q aims at person q
    start = model.initial_anchors(batch)[:, :2]
    r, _ = project_to_views(start.flatten(1, 2), batch, (112, 64))  # (B, V, 30, 2)
    target = batch["poses_2d"].flatten(2, 3)  # (B, V, 30, 2) network px

    class Oracle(torch.nn.Module):
        def forward(self, s):
            offset = target - r * torch.tensor([112.0, 64.0])
            return torch.cat([offset, torch.zeros_like(offset[..., :1])], -1)

    layer.pose_embed = Oracle()
    with torch.no_grad():
        out = model(batch)
    torch.testing.assert_close(out.layers[0].poses_3d[:, :2], gt, atol=1e-1, rtol=0)


def test_permuting_views_leaves_outputs_unchanged(batch):
    model = tiny_model().eval()
    perm = torch.tensor([3, 0, 4, 2, 1])
    permuted = {
        k: (
            v[:, perm]
            if k in ("images", "K", "R", "t", "dist", "image_size", "affine", "poses_2d", "joints_2d_vis")
            else v
        )
        for k, v in batch.items()
    }
    with torch.no_grad():
        a = model(batch).layers[-1]
        b = model(permuted).layers[-1]
    torch.testing.assert_close(a.poses_3d, b.poses_3d, atol=1e-2, rtol=1e-4)
    torch.testing.assert_close(a.scores, b.scores, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(a.view_conf[:, perm], b.view_conf, atol=1e-5, rtol=1e-4)


def test_filtering_keeps_survivor_predictions_identical(batch):
    model = tiny_model(num_queries=25, num_layers=3, filter_threshold=0.5).eval()
    with torch.no_grad():
        filtered = model(batch).layers
        model.filter_queries = False
        full = model(batch).layers
    active = filtered[-1].active
    assert 0 < active.sum() < active.numel()
    torch.testing.assert_close(filtered[-1].poses_3d[active], full[-1].poses_3d[active], atol=1e-3, rtol=1e-5)
    torch.testing.assert_close(filtered[-1].scores[active], full[-1].scores[active], atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize(
    "over",
    [
        dict(fusion="attention"),
        dict(fusion="mean"),
        dict(use_ffn=False),
        dict(share_layers=True),
        dict(embedding="joint"),
        dict(embedding="human"),
        dict(geometry="regression"),
        dict(query_init="gt_noise"),
        dict(mask_outside_views=True),
        dict(feature_levels=(0,)),
        dict(offset_query=True),
        dict(feature_levels=(0, "heatmaps")),
    ],
)
def test_variants_run_forward_and_backward(batch, over):
    model = tiny_model(**over).train()
    pairs = assign(model.initial_anchors(batch), batch["poses_3d"], batch["person_valid"], "knn", 2)
    out = model(batch, pairs)
    loss = out.layers[-1].pair_poses_3d.abs().mean() + out.layers[-1].logits.sum()
    loss.backward()
    grads = {n: p.grad for n, p in model.named_parameters() if p.grad is not None}
    assert grads and all(torch.isfinite(g).all() for g in grads.values())
    # every decoder layer is reached (through the features; the references are detached), and the
    # last layer's classifier and 2D-offset head learn from the loss on its outputs
    for l, layer in enumerate(model.layers):
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in layer.parameters()), f"layer {l}"
    last = dict(model.layers[-1].named_parameters())
    for name in [n for n in last if n.startswith(("class_embed", "pose_embed"))]:
        if over.get("geometry") == "regression" and name.startswith("pose_embed"):
            continue  # regression predicts 3D directly; the 2D head is not on the loss path
        assert last[name].grad is not None and last[name].grad.abs().sum() > 0, name


def test_shared_layers_have_one_set_of_weights():
    assert len(tiny_model(share_layers=True).layers) == 1
    assert len(tiny_model().layers) == 2


def test_refine_mode_starts_from_given_poses(batch):
    model = tiny_model(query_init="refine")
    batch = dict(batch, init_poses=batch["poses_3d"])
    anchors = model.initial_anchors(batch)
    torch.testing.assert_close(anchors[:, :2], batch["poses_3d"])
    with pytest.raises(KeyError, match="init_poses"):
        tiny_model(query_init="refine").initial_anchors(make_batch())


def test_heatmap_level_is_the_projected_joint_heatmaps(batch):
    model = tiny_model(feature_levels=(0, "heatmaps")).eval()
    flat = batch["images"].flatten(0, 1)  # (B * V, 3, H, W)
    with torch.no_grad():
        feats = model.features(batch["images"])
        # the backbone's path to its heatmaps, written out: final 1x1 conv after the last deconv block
        b = model.backbone
        x = b.maxpool(b.relu(b.bn1(b.conv1(flat))))
        x = b.layer4(b.layer3(b.layer2(b.layer1(x))))
        hm = b.final_layer(b.deconv_layers(x))
        proj = model.input_proj[1]
        want = torch.nn.functional.conv2d(hm, proj.weight, proj.bias)
    assert hm.shape[1] == 15 and feats[1].shape == (10, 32, *feats[0].shape[-2:])  # at level 0's stride
    torch.testing.assert_close(feats[1], want)


@pytest.mark.parametrize("offset_query", [False, True])
def test_offset_head_reads_the_sample_plus_the_query_feature_when_asked(batch, offset_query):
    model = tiny_model(offset_query=offset_query, filter_queries=False).eval()
    layer = model.layers[0]
    seen = {}
    layer.proj_attn.register_forward_hook(lambda m, i, o: seen.setdefault("s", o))  # (B, V, L, C)
    layer.norm3.register_forward_hook(lambda m, i, o: seen.setdefault("f", o))  # (B, L, C)
    layer.pose_embed.register_forward_hook(lambda m, i, o: seen.setdefault("x", i[0]))
    with torch.no_grad():
        model(batch)
    want = seen["s"] + seen["f"].unsqueeze(1) if offset_query else seen["s"]
    torch.testing.assert_close(seen["x"], want)


def test_bad_options_raise():
    with pytest.raises(ValueError, match="feature_levels"):
        tiny_model(feature_levels=(0, "heatmap"))
    with pytest.raises(ValueError, match="feature_levels"):
        tiny_model(feature_levels=(3,))
    with pytest.raises(ValueError, match="fusion"):
        tiny_model(fusion="max")
    with pytest.raises(ValueError, match="query_init"):
        tiny_model(query_init="random")


@pytest.mark.parametrize("precision", ["32", "bf16"])
def test_the_frozen_backbone_fast_path_matches_the_plain_forward(precision):
    """A frozen backbone runs channels-last (and optionally in bf16) without gradients: the same
    features as the plain float32 NCHW forward, to rounding (bf16: about 1 % of their range)."""
    model = tiny_model(backbone_precision=precision)
    model.backbone.frozen = True
    model.eval()
    images = torch.randn(1, 2, 3, 64, 96)
    with torch.no_grad():
        raw, _ = model.backbone(images.flatten(0, 1))  # before the layout switch
        plain = [proj(f) for proj, f in zip(model.input_proj, raw)]
        fast = model.features(images)
    tol = 1e-5 if precision == "32" else 2e-2
    for p, f in zip(plain, fast):
        assert f.dtype == torch.float32 and not f.requires_grad
        assert (f - p).abs().max() <= tol * p.abs().max(), precision
        if precision == "bf16":
            assert (f - p).abs().max() > 0  # it did run in bfloat16
    with pytest.raises(ValueError, match="backbone_precision"):
        tiny_model(backbone_precision="fp8")


def test_eval_layers_run_the_refinement_longer_at_evaluation_only(batch):
    model = tiny_model(num_layers=2, eval_layers=4, share_layers=True).eval()
    with torch.no_grad():
        out = model(batch)
    assert len(out.layers) == 4  # the shared layer applied twice more
    moved = (out.layers[3].poses_3d - out.layers[1].poses_3d).abs().amax()
    assert moved > 0  # the extra applications refine further
    model.train()
    pairs = assign(model.initial_anchors(batch), batch["poses_3d"], batch["person_valid"], "knn", 2)
    assert len(model(batch, pairs).layers) == 2  # training: the layers it has
    with pytest.raises(ValueError, match="eval_layers must be >= num_layers"):
        tiny_model(num_layers=2, eval_layers=1)


def test_the_peak_step_is_one_more_output_at_evaluation_only(batch):
    model = tiny_model(num_layers=2, final_step="peaks").eval()
    with torch.no_grad():
        out = model(batch)
        heatmaps = model.encode(batch["images"]).heatmaps
    assert heatmaps is not None  # the step reads the backbone's heatmaps
    assert len(out.layers) == 3  # two layers and the step
    last, step = out.layers[1], out.layers[2]
    assert torch.equal(step.scores, last.scores) and torch.equal(step.active, last.active)
    assert step.poses_3d.shape == last.poses_3d.shape and torch.isfinite(step.poses_3d).all()
    # the step's weights are a distribution over the views wherever a joint has evidence
    sums = step.view_conf.sum(1)
    assert torch.all(((sums - 1).abs() < 1e-4) | (sums == 0))
    model.train()
    pairs = assign(model.initial_anchors(batch), batch["poses_3d"], batch["person_valid"], "knn", 2)
    assert len(model(batch, pairs).layers) == 2  # training: the layers alone
    for bad, match in (
        (dict(final_step="snap"), "final_step must be one of"),
        (dict(final_step_weights="mean"), "final_step_weights must be one of"),
        (dict(final_step_iterations=0), "final_step_iterations"),
    ):
        with pytest.raises(ValueError, match=match):
            tiny_model(**bad)
