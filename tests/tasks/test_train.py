"""mvgformer-train: fast_dev_run, a real tiny training, safe checkpoints, the backbone cache."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from mvgformer.tasks.checkpoint import load_checkpoint, run_config
from mvgformer.tasks.pretrain import ensure_backbone

from .conftest import TINY, compose_cfg, read_metrics, run_cli, single_run_dir


def test_fast_dev_run_from_another_directory_writes_metrics_json(tmp_path):
    work = tmp_path / "elsewhere"
    work.mkdir()
    logs = tmp_path / "logs"
    result = run_cli("train", ["debug=fdr", *TINY[1:], "debug=fdr", f"paths.log_dir={logs}"], cwd=work)
    assert result.returncode == 0, result.stderr[-3000:]
    run = single_run_dir(logs)
    metrics = read_metrics(run)
    assert metrics["train/global_step"] == 1
    assert {"test/CMU0/ap25", "test/CMU0/ap100", "test/CMU0/mpjpe", "test/CMU0/map"} <= set(metrics)
    assert (run / ".hydra" / "config.yaml").is_file() and (run / "train.log").is_file()
    assert not list(work.iterdir())  # nothing written in the working directory


def test_training_tests_the_best_checkpoint_and_returns_its_metric(trained_run):
    metrics = read_metrics(trained_run)
    assert metrics["train/global_step"] == 12 and metrics["train/epochs"] == 2  # 6 frames x 2 epochs
    for name in ("ap25", "ap50", "ap100", "ap150", "map", "mpjpe", "recall500"):
        assert f"test/CMU0/{name}" in metrics
    assert metrics["objective"] == metrics["best/val/CMU0/mpjpe"]
    assert (trained_run / "checkpoints" / "best.ckpt").is_file()
    assert (trained_run / "checkpoints" / "last.ckpt").is_file()
    assert list((trained_run / "csv").glob("version_*/metrics.csv"))


def test_checkpoints_load_with_weights_only_and_carry_plain_configs(trained_run):
    for name in ("best.ckpt", "last.ckpt"):
        ckpt = torch.load(trained_run / "checkpoints" / name, map_location="cpu", weights_only=True)
        net = ckpt["hyper_parameters"]["net"]
        assert type(net) is dict and net["_target_"] == "mvgformer.model.MVGFormer"
        assert type(net["backbone"]) is dict and net["num_queries"] == 16
        cfg = run_config(ckpt)
        assert cfg["data"]["shared"]["input_size"] == [128, 72] and cfg["val_set"] == "CMU0"
        json.dumps(cfg)  # plain all the way down
    assert load_checkpoint(trained_run / "checkpoints" / "best.ckpt")["epoch"] in (0, 1)


def test_the_pretrained_backbone_is_cached_and_reused(trained_run, tmp_path):
    cfg = compose_cfg("train", TINY + ["trainer.max_epochs=2"], trained_run.parent / "again")
    cached = ensure_backbone(cfg, trained_run.parent / "again")
    assert cached is not None and cached.parent == trained_run.parent / "cache" / "backbones"
    stamp = cached.stat().st_mtime_ns
    assert ensure_backbone(cfg, trained_run.parent / "again") == cached and cached.stat().st_mtime_ns == stamp
    other = compose_cfg("train", TINY + ["pretrain.lr=0.01"], trained_run.parent / "other")
    from mvgformer.tasks.pretrain import cache_key

    key = lambda c: cache_key(c.model.net.backbone, c.pretrain)[0]  # noqa: E731
    assert key(other) != key(cfg)
    frozen = compose_cfg("train", TINY + ["model.net.backbone.frozen=false", "trainer=ddp_cpu"], tmp_path / "x")
    assert key(frozen) == key(cfg)  # freezing and the trainer do not change the pre-trained weights


def test_the_decoder_trains_on_the_frozen_pretrained_backbone(trained_run):
    ckpt = load_checkpoint(trained_run / "checkpoints" / "last.ckpt")
    backbone = torch.load(next((trained_run.parent / "cache" / "backbones").glob("*.pt")), weights_only=True)
    for k, v in backbone["state_dict"].items():
        assert torch.equal(ckpt["state_dict"][f"net.backbone.{k}"], v), k


def test_no_pretraining_and_no_test(tmp_path):
    from mvgformer.tasks.train import train

    tiny = [o for o in TINY if not o.startswith("pretrain.")]
    cfg = compose_cfg("train", tiny + ["pretrain=none", "test=false", "trainer.max_epochs=1"], tmp_path / "run")
    metrics, objects = train(cfg)
    assert not any(k.startswith("test/") for k in metrics) and metrics["time/pretrain_s"] < 1.0
    assert not math.isnan(metrics["objective"])
    assert not (tmp_path / "cache").exists()


def test_pretraining_takes_its_own_number_of_fresh_frames(tmp_path):
    import pytest

    from mvgformer.tasks.pretrain import cache_key, pretrain_dataset

    cfg = compose_cfg("train", ["pretrain=scratch"], tmp_path)
    assert cfg.data.train.num_frames == 4800  # the decoder's frames
    assert pretrain_dataset(cfg.pretrain)["num_frames"] == cfg.pretrain.num_frames == 5000
    assert cfg.data.train.num_frames == 4800  # untouched
    cfg2 = compose_cfg("train", ["pretrain=scratch", "pretrain.num_frames=null"], tmp_path)
    assert pretrain_dataset(cfg2.pretrain)["num_frames"] == 4800
    from mvgformer.tasks.config_tools import plain

    assert (
        cache_key(plain(cfg.model.net.backbone), plain(cfg.pretrain))[0]
        != cache_key(plain(cfg2.model.net.backbone), plain(cfg2.pretrain))[0]
    )
    with pytest.raises(ValueError, match="num_frames"):
        pretrain_dataset({"num_frames": 10, "data": {"train": {"_target_": "x.Real"}}})


def test_the_sweeps_reuse_the_main_jobs_cached_backbone(tmp_path, monkeypatch):
    """experiment=cpu_sweep trains the decoder on fewer frames, but pre-trains on the same 5000:
    the cache key hashes the frames actually used, so the main job's backbone is reused."""
    import mvgformer.tasks.pretrain as pretrain_mod
    from mvgformer.model import PoseResNet

    cache = ["paths.cache_dir=" + str(tmp_path / "cache"), "pretrain=scratch"]
    cfg = compose_cfg("train", cache, tmp_path / "run")
    backbone = {k: v for k, v in cfg.model.net.backbone.items() if k != "_target_"}
    fake = {"state_dict": PoseResNet(**backbone).state_dict(), "loss": 0.0, "steps": 0, "time_s": 0.0}
    monkeypatch.setattr(pretrain_mod, "pretrain_backbone", lambda *a, **k: dict(fake))  # the main job pre-trains
    main_job = pretrain_mod.ensure_backbone(cfg, tmp_path / "run")

    def miss(*a, **k):
        raise AssertionError("pre-trained again instead of reusing the main job's backbone")

    monkeypatch.setattr(pretrain_mod, "pretrain_backbone", miss)
    for overrides in (["experiment=cpu_sweep"], ["model=baseline"]):
        other = compose_cfg("train", overrides + cache, tmp_path / "run")
        assert pretrain_mod.ensure_backbone(other, tmp_path / "run") == main_job


def test_auto_pretraining_precision_follows_native_bfloat16(monkeypatch):
    from mvgformer.tasks import pretrain as pretrain_mod

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: True)
    assert pretrain_mod.pretrain_precision({"precision": "auto", "accelerator": "cpu"}) == "bf16-mixed"
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: False)
    assert pretrain_mod.pretrain_precision({"precision": "auto", "accelerator": "cpu"}) == "32-true"
    assert pretrain_mod.pretrain_precision({"precision": "16-mixed", "accelerator": "cpu"}) == "16-mixed"
    assert pretrain_mod.pretrain_precision({}) == "32-true"


def test_loader_and_thread_settings_stay_out_of_the_cache_key_and_auto_precision_is_keyed_resolved(
    tmp_path, monkeypatch
):
    """ensure_backbone keys what the weights depend on: the resolved precision, not 'auto', and
    not how many rendering workers or compute threads produced them."""
    import pytest

    from mvgformer.tasks import pretrain as pretrain_mod

    class Stop(Exception):
        pass

    def stop(*args, **kwargs):  # a cache miss would pre-train: stop there
        raise Stop

    keys = []
    monkeypatch.setattr(pretrain_mod, "pretrain_backbone", stop)
    monkeypatch.setattr(pretrain_mod, "cache_key", lambda b, p: keys.append(p) or ("k", {}))
    for extra in (["pretrain.num_workers=0"], ["pretrain.num_workers=1", "pretrain.num_threads=2"]):
        cfg = compose_cfg(
            "train",
            ["paths.cache_dir=" + str(tmp_path / "c"), "pretrain=scratch", "pretrain.precision=auto"] + extra,
            tmp_path / "run",
        )
        with pytest.raises(Stop):
            ensure_backbone(cfg, tmp_path / "run")
    a, b = keys
    assert (a["num_workers"], b["num_workers"], b["num_threads"]) == (0, 1, 2)  # the keyed configs do differ
    assert (
        a["precision"] == b["precision"] == pretrain_mod.pretrain_precision({"precision": "auto", "accelerator": "cpu"})
    )
    monkeypatch.undo()
    assert pretrain_mod.cache_key({}, a)[0] == pretrain_mod.cache_key({}, b)[0]
    assert pretrain_mod.cache_key({}, dict(a, sigma=1.5))[0] != pretrain_mod.cache_key({}, a)[0]


# a tiny rig-randomized run: random rigs of 2-4 views, two frames per batch (one view count each)
ANYRIG = [
    "data=synthetic_anyrig",
    "data.shared.input_size=[128,72]",
    "data.train.num_frames=8",
    "data.train.views_range=[2,4]",
    "data.train.scene.max_people=2",
    "data.batch_size=2",
    "data.eval_sets.anyrig.num_frames=3",
    "data.eval_sets.anyrig.views_range=[2,4]",
    *[o for o in TINY if not o.startswith(("debug=", "data.", "+data."))],
    "model.net.backbone.depth=18",
    "model.net.num_layers=2",
    "model.net.n_points=2",
    "trainer=cpu",
    "pretrain=scratch",
]


def test_a_rig_randomized_run_trains_and_validates_with_varying_views(tmp_path):
    from mvgformer.data import AnyRigDataset
    from mvgformer.tasks.train import train

    cfg = compose_cfg("train", ANYRIG, tmp_path / "run")
    assert cfg.val_set == "anyrig" and cfg.monitor == "val/anyrig/mpjpe"
    train(cfg)
    metrics = read_metrics(tmp_path / "run")
    counts = AnyRigDataset(num_frames=8, views_range=(2, 4)).view_counts()
    assert len(set(counts.tolist())) > 1  # the batches did differ in views
    # 8 frames in batches of 2 of one view count each: ceil(n / 2) batches per count
    assert metrics["train/global_step"] == sum(-(-int(n) // 2) for n in np.unique(counts, return_counts=True)[1])
    # validated and tested on unseen random rigs (an untrained model may match nobody: MPJPE null)
    assert "best/val/anyrig/mpjpe" in metrics and 0.0 <= metrics["test/anyrig/recall500"] <= 1.0
    assert "test/anyrig/ap100" in metrics
    assert run_config(load_checkpoint(tmp_path / "run" / "checkpoints" / "best.ckpt"))["data"]["train"][
        "_target_"
    ].endswith("AnyRigDataset")


@pytest.mark.parametrize("lever", ["ref", "heat_gated", "quality_step", "occlusion_term"])
def test_a_rig_randomized_run_trains_and_validates_with_each_decoder_lever(tmp_path, lever):
    """The decoder ablation's levers (conf/lever/) through real training on random rigs of 2-4 views."""
    from mvgformer.tasks.train import train

    cfg = compose_cfg("train", ANYRIG + [f"lever={lever}", "model.net.num_proposals=4"], tmp_path / "run")
    train(cfg)
    metrics = read_metrics(tmp_path / "run")
    assert np.isfinite(metrics["train/loss"])
    assert "best/val/anyrig/mpjpe" in metrics and 0.0 <= metrics["test/anyrig/recall500"] <= 1.0
    net = run_config(load_checkpoint(tmp_path / "run" / "checkpoints" / "best.ckpt"))["model"]["net"]
    assert net["view_weights"] == ("gated" if lever == "heat_gated" else "product")  # ref: the default decoder
    assert net["query_init"] == "proposals" and net["final_step"] == "peaks" and net["final_step_search"] == "limbs"
    loss = run_config(load_checkpoint(tmp_path / "run" / "checkpoints" / "best.ckpt"))["model"]["loss"]
    assert loss["quality_from"] == ("step" if lever == "quality_step" else "layer")
    assert loss["weights"]["loss_view"] == (20.0 if lever == "occlusion_term" else 0.0)
    if lever == "occlusion_term":  # the term trained: logged by the run's CSV logger, finite
        import csv

        logs = list((tmp_path / "run").rglob("metrics.csv"))
        rows = [r for f in logs for r in csv.DictReader(f.open())]
        terms = [float(r["train/loss_view"]) for r in rows if r.get("train/loss_view")]
        assert terms and all(np.isfinite(terms))
