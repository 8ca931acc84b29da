"""The LightningModules with a real Trainer on synthetic frames."""

import lightning as L
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from mvgformer.data import SyntheticMultiViewDataset
from mvgformer.data.collate import collate_samples
from mvgformer.lit import BackbonePretrainModule, MVGFormerModule

CMU0 = ["00_03", "00_06", "00_12", "00_13", "00_23"]
SPACE = {"center": [0.0, 0.0, 800.0], "size": [3000.0, 3000.0, 2000.0]}
BACKBONE = {"_target_": "mvgformer.model.PoseResNet", "depth": 18, "width": 16, "deconv_channels": [32, 32, 32]}
NET = {
    "_target_": "mvgformer.model.MVGFormer",
    "backbone": BACKBONE,
    "num_queries": 36,
    "num_layers": 2,
    "d_model": 32,
    "n_heads": 4,
    "n_points": 4,
    "ffn_dim": 64,
    "dropout": 0.0,
    "offset_scale": 10.0,
}


def _frames(num_frames, size=(160, 96), rig="panoptic", cameras=CMU0, **kw):
    return SyntheticMultiViewDataset(
        rig,
        cameras,
        num_frames=num_frames,
        seed=0,
        input_size=size,
        scene=kw.pop("scene", {"max_people": 2}),
        space=kw.pop("space", SPACE),
        **kw,
    )


def _trainer(**kw):
    return L.Trainer(
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        **kw,
    )


def _quality_loss_numpy(pair_poses, out, logits, gt, num, tau=150.0):
    """The quality focal loss re-derived in numpy: targets exp(-e / tau), e the MPJPE of each real
    pair's pose (pair_poses (R, J, 3)) to its person in gt (P, J, 3), a query taking its best pair;
    logits (Q, 2); alpha 0.25, beta 2; normalised by ``num`` persons."""
    import math

    targets = np.zeros(logits.shape[0])
    for r in range(out.pair_query.shape[1]):
        if bool(out.pair_mask[0, r]):
            e = np.linalg.norm(pair_poses[r] - gt[int(out.pair_person[0, r])], axis=-1).mean()
            qi = int(out.pair_query[0, r])
            targets[qi] = max(targets[qi], math.exp(-e / tau))
    p = 1 / (1 + np.exp(-logits))
    t = np.stack([np.zeros_like(targets), targets], 1)
    bce = -(t * np.log(p) + (1 - t) * np.log(1 - p))
    return float((bce * np.abs(t - p) ** 2 * np.where(t > 0, 0.25, 0.75)).sum() / num)


def test_hyperparameters_are_plain_and_rebuild_the_model():
    m = MVGFormerModule(NET, eval_sets=["CMU0"])
    hp = dict(m.hparams)
    assert hp["net"] == NET and hp["eval_sets"] == ["CMU0"]
    plain = (dict, list, str, int, float, bool, type(None))
    stack = [hp]
    while stack:
        x = stack.pop()
        assert isinstance(x, plain), type(x)
        stack.extend(x.values() if isinstance(x, dict) else x if isinstance(x, list) else [])
    again = MVGFormerModule(**hp)
    assert again.state_dict().keys() == m.state_dict().keys()


def test_sampling_offsets_get_a_tenth_of_the_learning_rate():
    m = MVGFormerModule(NET, optim={"lr": 1e-3})
    opt = m.configure_optimizers()["optimizer"]
    lrs = sorted(g["lr"] for g in opt.param_groups)
    assert lrs == pytest.approx([1e-4, 1e-3])
    offsets = {id(p) for n, p in m.named_parameters() if "sampling_offsets" in n}
    small = [g for g in opt.param_groups if g["lr"] == pytest.approx(1e-4)][0]
    assert {id(p) for p in small["params"]} == offsets


def test_tiny_model_overfits_a_handful_of_frames():
    """2 frames, up to 2 people each: AP100 = 1.0 after 400 steps (a CPU minute or two). 200 steps
    were enough on the AVX2 and AMX machines of 2026-12-17 to 2026-12-20, not on the AVX-512 AMD
    EPYC of 2026-12-24 (AP100 0.95 there): a tiny run's floats differ from CPU to CPU."""
    L.seed_everything(0)
    ds = _frames(2)
    m = MVGFormerModule(NET, eval_sets=["train"], optim={"lr": 4e-3, "milestones": [10000]}, assignment={"k": 3})
    trainer = _trainer(max_steps=400, gradient_clip_val=0.1, limit_val_batches=0)
    trainer.fit(m, DataLoader(ds, batch_size=2, shuffle=True, collate_fn=collate_samples))
    evaluator = _trainer()
    evaluator.validate(m, DataLoader(ds, batch_size=2, collate_fn=collate_samples), verbose=False)
    metrics = evaluator.callback_metrics
    assert float(metrics["val/train/ap100"]) == pytest.approx(1.0, abs=1e-4), {
        k: float(v) for k, v in metrics.items()
    }  # 1e-5 terms
    assert float(metrics["val/train/mpjpe"]) < 100.0


def test_validation_logs_every_set_and_pcp_for_14_joint_sets():
    panoptic = _frames(2)
    shelf = _frames(2, rig="shelf", cameras=None, space=None)
    m = MVGFormerModule(NET, eval_sets=["CMU0", "shelf"], pcp_sets=["shelf"], pcp_actors=2)
    trainer = _trainer(max_steps=1)
    loaders = [DataLoader(d, batch_size=2, collate_fn=collate_samples) for d in (panoptic, shelf)]
    trainer.validate(m, loaders, verbose=False)
    keys = set(trainer.callback_metrics)
    for name in ("CMU0", "shelf"):
        assert {f"val/{name}/ap25", f"val/{name}/mpjpe", f"val/{name}/recall500"} <= keys
    assert {"val/shelf/pcp", "val/shelf/pcp_head", "val/shelf/pcp_actor0"} <= keys
    assert not any(k.startswith("val/CMU0/pcp") for k in keys)


def test_backbone_pretraining_reduces_the_heatmap_loss():
    L.seed_everything(0)
    ds = _frames(2)
    m = BackbonePretrainModule(BACKBONE, lr=2e-3)
    batch = collate_samples([ds[0], ds[1]])
    before = float(m._loss(batch))
    _trainer(max_steps=30).fit(m, DataLoader(ds, batch_size=2, collate_fn=collate_samples))
    assert float(m._loss(batch)) < 0.7 * before


def test_foreground_weighted_heatmap_loss_matches_a_numpy_rederivation():
    import numpy as np

    ds = _frames(1)
    batch = collate_samples([ds[0]])
    m = BackbonePretrainModule(BACKBONE, foreground_weight=10.0).eval()
    with torch.no_grad():
        _, hm = m.backbone(batch["images"].flatten(0, 1), heatmaps=True)
        got = float(m._loss(batch))
    V, J, Hh, Wh = hm.shape
    stride = batch["images"].shape[-1] / Wh
    target = np.zeros((V, J, Hh, Wh))
    ys, xs = np.mgrid[0:Hh, 0:Wh]
    uv, vis = batch["poses_2d"][0].double().numpy(), batch["joints_2d_vis"][0].numpy()
    for v, p, j in zip(*np.nonzero(vis & batch["person_valid"][0].numpy()[None, :, None])):
        cx, cy = (uv[v, p, j] + 0.5) / stride - 0.5
        target[v, j] = np.maximum(target[v, j], np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2) / (2 * 2.0**2)))
    want = float((((hm.double().numpy() - target) ** 2) * (1 + 10.0 * target)).mean() * 1000)
    assert got == pytest.approx(want, rel=1e-4)
    plain = BackbonePretrainModule(BACKBONE)
    plain.backbone.load_state_dict(m.backbone.state_dict())
    plain.eval()
    with torch.no_grad():
        assert float(plain._loss(batch)) == pytest.approx(
            float(((hm.double().numpy() - target) ** 2).mean() * 1000), rel=1e-4
        )


def test_one_cycle_pretraining_schedule_warms_up_and_anneals():
    m = BackbonePretrainModule(BACKBONE, lr=1e-2, schedule="onecycle", total_steps=20)
    cfg = m.configure_optimizers()
    opt, sched = cfg["optimizer"], cfg["lr_scheduler"]["scheduler"]
    assert cfg["lr_scheduler"]["interval"] == "step"
    lrs = []
    for _ in range(20):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert lrs[0] < 1e-3 and max(lrs) == pytest.approx(1e-2, rel=1e-3) and lrs[-1] < 1e-4
    assert int(np.argmax(lrs)) == 1  # pct_start 0.1 of 20 steps
    with pytest.raises(ValueError, match="onecycle"):
        BackbonePretrainModule(BACKBONE, schedule="onecycle")
    with pytest.raises(ValueError, match="schedule"):
        BackbonePretrainModule(BACKBONE, schedule="cosine")


def _one_cycle_reference(max_lr, total, pct_start=0.1, div=25.0, final_div=1e4):
    """Learning rate at each step of a one-cycle cosine schedule, re-derived: cosine warm-up from
    max_lr / div to max_lr over the first pct_start of the steps, then cosine down to
    max_lr / (div * final_div) at the last step."""
    lo, hi = max_lr / div, max_lr
    end = lo / final_div
    peak = pct_start * total - 1
    out = []
    for i in range(total):
        if i <= peak:
            a, b, t = lo, hi, i / peak
        else:
            a, b, t = hi, end, (i - peak) / (total - 1 - peak)
        out.append(b + (a - b) / 2 * (np.cos(np.pi * t) + 1))
    return np.array(out)


def test_decoder_one_cycle_schedule_steps_every_batch_in_a_real_fit():
    L.seed_everything(0)
    ds = _frames(4, size=(128, 64))

    class Record(L.Callback):
        def __init__(self):
            self.lrs = []

        def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
            self.lrs.append([g["lr"] for g in trainer.optimizers[0].param_groups])

    m = MVGFormerModule(NET, optim={"lr": 2e-3, "schedule": "onecycle", "pct_start": 0.3}, assignment={"k": 2})
    rec = Record()
    _trainer(max_steps=10, limit_val_batches=0, callbacks=[rec]).fit(
        m, DataLoader(ds, batch_size=1, shuffle=True, collate_fn=collate_samples)
    )
    got = np.array(rec.lrs)  # (10 steps, 2 groups): others, sampling offsets
    want = _one_cycle_reference(2e-3, 10, pct_start=0.3)
    np.testing.assert_allclose(got[:, 0], want, rtol=1e-6)
    np.testing.assert_allclose(got[:, 1], want * 0.1, rtol=1e-6)


def test_unknown_decoder_schedule_is_an_error():
    # refused when the module is built (mvgformer.options), before any training starts
    with pytest.raises(ValueError, match="optim.schedule: 'linear' is not one of"):
        MVGFormerModule(NET, optim={"schedule": "linear"})


def test_channels_last_pretraining_gives_the_same_loss_and_gradients():
    ds = _frames(1)
    batch = collate_samples([ds[0]])
    nchw = BackbonePretrainModule(BACKBONE).eval()
    nhwc = BackbonePretrainModule(BACKBONE, channels_last=True).eval()
    nhwc.backbone.load_state_dict(nchw.backbone.state_dict())
    assert nhwc.backbone.conv1.weight.is_contiguous(memory_format=torch.channels_last)
    a, b = nchw._loss(batch), nhwc._loss(batch)
    a.backward()
    b.backward()
    assert float(b) == pytest.approx(float(a), rel=1e-4)
    torch.testing.assert_close(nhwc.backbone.conv1.weight.grad, nchw.backbone.conv1.weight.grad, rtol=1e-3, atol=1e-6)


def test_gt_noise_anchors_are_drawn_once_for_the_assignment_and_the_network():
    """With a random query_init the assignment must be made on the anchors the network refines."""
    torch.manual_seed(0)
    batch = collate_samples([_frames(1, size=(128, 64))[0]])
    m = MVGFormerModule({**NET, "query_init": "gt_noise", "gt_noise_sigma": 200.0}, assignment={"k": 2})
    draws, seen = [], []
    original_init, original_forward = m.net.initial_anchors, m.net.forward

    def counted(b, encoded=None):
        draws.append(original_init(b, encoded))
        return draws[-1]

    def recorded(b, pairs=None, anchors=None, encoded=None):
        out = original_forward(b, pairs, anchors=anchors, encoded=encoded)
        seen.append(out.anchors)
        return out

    m.net.initial_anchors, m.net.forward = counted, recorded
    m.training_step(batch, 0)
    assert len(draws) == 1 and len(seen) == 1
    assert torch.equal(seen[0], draws[0])  # the refined anchors are the assigned ones


def test_quality_targets_change_only_the_last_layers_classification_term():
    """Same weights, same frame: binary and quality targets give the same 3D / 2D terms and the
    same classification terms in every layer but the last, whose quality term is the quality
    focal loss on the targets exp(-e / tau) re-derived here from the pairs' output errors."""

    torch.manual_seed(0)
    batch = collate_samples([_frames(1, size=(128, 64))[0]])
    binary = MVGFormerModule(NET, assignment={"k": 2})
    quality = MVGFormerModule(NET, assignment={"k": 2}, loss={"ce_target": "quality", "quality_tau": 150.0})
    quality.load_state_dict(binary.state_dict())
    logged = {}
    for name, m in (("binary", binary), ("quality", quality)):
        m.eval()  # no dropout (NET has none) and the same anchors: a deterministic forward
        m.log = lambda *a, **k: None
        m.log_dict = lambda d, **k: logged.setdefault(name, {k2: float(v) for k2, v in d.items()})
        total = float(m.training_step(batch, 0).detach())
        logged[name]["total"] = total
    b, q = logged["binary"], logged["quality"]
    assert b["train/loss_3d"] == pytest.approx(q["train/loss_3d"]) and b["train/loss_2d"] == pytest.approx(
        q["train/loss_2d"]
    )
    assert b["train/loss_ce"] != pytest.approx(q["train/loss_ce"])
    w = binary.loss_cfg["weights"]["loss_ce"]  # the layers' other terms are equal: only the last ce differs
    diff = w * (q["train/loss_ce"] - b["train/loss_ce"])
    assert q["total"] - b["total"] == pytest.approx(diff, abs=1e-6 * b["total"] + 1e-3 * abs(diff))
    # the last layer's quality term from its outputs, re-derived in numpy
    with torch.no_grad():
        anchors = quality.net.initial_anchors(batch)
        from mvgformer.model import assign

        pairs = assign(anchors, batch["poses_3d"], batch["person_valid"], "knn", 2)
        out = quality.net(batch, pairs, anchors=anchors)
    last = out.layers[-1]
    gt = batch["poses_3d"][0].numpy()
    num = float(batch["person_valid"].sum())
    want = _quality_loss_numpy(last.pair_poses_3d[0].numpy(), out, last.logits[0].numpy(), gt, num)
    assert q["train/loss_ce"] == pytest.approx(want, rel=1e-4)


def test_quality_targets_in_every_layer_match_a_re_derivation_per_layer():
    """quality_layers=all: each layer's logged classification term is the quality focal loss on
    exp(-e / tau) of that layer's own pair errors, re-derived here in numpy from the outputs."""

    from mvgformer.model import assign

    torch.manual_seed(0)
    batch = collate_samples([_frames(1, size=(128, 64))[0]])
    module = MVGFormerModule(
        NET, assignment={"k": 2}, loss={"ce_target": "quality", "quality_tau": 150.0, "quality_layers": "all"}
    )
    module.eval()
    logged = {}
    module.log = lambda *a, **k: None
    module.log_dict = lambda d, **k: logged.update({k2: float(v) for k2, v in d.items()})
    module.training_step(batch, 0)
    with torch.no_grad():
        anchors = module.net.initial_anchors(batch)
        pairs = assign(anchors, batch["poses_3d"], batch["person_valid"], "knn", 2)
        out = module.net(batch, pairs, anchors=anchors)
    gt = batch["poses_3d"][0].numpy()
    num = float(batch["person_valid"].sum())
    assert len(out.layers) >= 2
    for i, layer in enumerate(out.layers):
        want = _quality_loss_numpy(layer.pair_poses_3d[0].numpy(), out, layer.logits[0].numpy(), gt, num)
        assert logged[f"train/loss_ce_layer{i}"] == pytest.approx(want, rel=1e-4), i


def test_a_bad_quality_layers_value_names_its_group():
    from mvgformer.options import OptionsError

    with pytest.raises(OptionsError, match="model.loss.quality_layers"):
        MVGFormerModule(NET, loss={"quality_layers": "some"})


def test_quality_from_step_judges_the_last_layer_by_the_step_poses():
    """quality_from=step: the last layer's classification term is the quality focal loss on
    exp(-e / tau) of the errors of the poses the last step makes of the pairs' outputs (re-derived
    in numpy from the forward and an independent run of the step), not of the outputs' own errors;
    the backbone's heatmaps are the ground truth's Gaussians, so the step moves the joints."""

    from mvgformer.data.contract import CAMERA_KEYS
    from mvgformer.model import assign, gaussian_heatmaps
    from mvgformer.model.peak_snap import peak_step

    torch.manual_seed(0)
    batch = collate_samples([_frames(1, size=(128, 64))[0]])
    net = {**NET, "final_step": "peaks", "final_step_radius": 8, "query_init": "gt_noise", "gt_noise_sigma": 40.0}
    loss = {"ce_target": "quality", "quality_tau": 150.0}
    layer_q = MVGFormerModule(net, assignment={"k": 2}, loss=loss)
    step_q = MVGFormerModule(net, assignment={"k": 2}, loss={**loss, "quality_from": "step"})
    step_q.load_state_dict(layer_q.state_dict())
    B, V = batch["images"].shape[:2]
    logged = {}
    for name, m in (("layer", layer_q), ("step", step_q)):
        encode = m.net.encode

        def truth_heatmaps(images, encode=encode):  # the ground truth's heatmaps, stride 4
            enc = encode(images)
            hm = gaussian_heatmaps(
                batch["poses_2d"].flatten(0, 1), batch["joints_2d_vis"].flatten(0, 1), enc.heatmaps.shape[-2:], 4.0
            )  # (B * V, J, H_h, W_h)
            enc.heatmaps = hm.view(B, V, *hm.shape[1:])
            return enc

        m.net.encode = truth_heatmaps
        m.eval()  # no dropout; gt_noise anchors drawn from the same seed for both modules
        m.log = lambda *a, **k: None
        m.log_dict = lambda d, name=name, **k: logged.setdefault(name, {k2: float(v) for k2, v in d.items()})
        torch.manual_seed(1)
        m.training_step(batch, 0)
    torch.manual_seed(1)
    with torch.no_grad():
        enc = step_q.net.encode(batch["images"])
        anchors = step_q.net.initial_anchors(batch, enc)
        pairs = assign(anchors, batch["poses_3d"], batch["person_valid"], "knn", 2)
        out = step_q.net(batch, pairs, anchors=anchors, encoded=enc)
    last = out.layers[-1]
    R, J = last.pair_poses_3d.shape[1:3]
    cams = {k: batch[k] for k in CAMERA_KEYS}
    stepped, _, _ = peak_step(
        last.pair_poses_3d.reshape(1, R * J, 3),
        last.pair_view_conf.reshape(1, V, R * J),
        enc.heatmaps,
        cams,
        (128, 64),
        "product",
        8,
        2.0,
        2,
    )
    stepped = stepped.view(R, J, 3).numpy()
    gt = batch["poses_3d"][0].numpy()
    moved = np.linalg.norm(stepped - last.pair_poses_3d[0].numpy(), axis=-1).mean()
    assert moved > 1.0  # the step moved the pairs' joints (mm)
    num = float(batch["person_valid"].sum())
    want = _quality_loss_numpy(stepped, out, last.logits[0].numpy(), gt, num)
    assert logged["step"]["train/loss_ce"] == pytest.approx(want, rel=1e-4)
    assert logged["layer"]["train/loss_ce"] != pytest.approx(logged["step"]["train/loss_ce"], rel=1e-3)
    assert logged["step"]["train/loss_3d"] == pytest.approx(logged["layer"]["train/loss_3d"])


def test_quality_from_step_needs_the_step():
    from mvgformer.options import OptionsError

    with pytest.raises(OptionsError, match="model.loss.quality_from"):
        MVGFormerModule(NET, loss={"ce_target": "quality", "quality_from": "step"})
    with pytest.raises(OptionsError, match="model.loss.quality_from"):
        MVGFormerModule(NET, loss={"quality_from": "peaks"})


def test_the_view_term_moves_the_fusions_weight_onto_the_views_that_see_the_joints():
    """Steps on the view term alone, on occlusion-labelled frames, move the last layer's
    triangulation weight onto the views that see the joints: the term (-log of that weight)
    drops, and a real fit with every term logs it."""
    L.seed_everything(0)
    ds = _frames(2, size=(128, 64), occlusion_labels=True, scene={"max_people": 4})
    batch = collate_samples([ds[0], ds[1]])
    loss = {"weights": {"loss_3d": 0.0, "loss_2d": 0.0, "loss_ce": 0.0, "loss_view": 1.0}}
    m = MVGFormerModule(NET, assignment={"k": 2}, loss=loss)
    logged = {}
    m.log = lambda *a, **k: None
    m.log_dict = lambda d, **k: logged.update({k2: float(v) for k2, v in d.items()})
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    terms = []
    for _ in range(12):
        opt.zero_grad()
        m.training_step(batch, 0).backward()
        terms.append(logged["train/loss_view"])
        opt.step()
    assert terms[0] > 0.02  # the untrained fusion puts weight on views that do not see the joints
    assert terms[-1] < 0.8 * terms[0], terms
    fit = MVGFormerModule(NET, assignment={"k": 2}, loss={"weights": {"loss_view": 2.0}})
    trainer = _trainer(max_steps=3, limit_val_batches=0)
    trainer.fit(fit, DataLoader(ds, batch_size=2, collate_fn=collate_samples))
    assert np.isfinite(float(trainer.callback_metrics["train/loss_view"]))
