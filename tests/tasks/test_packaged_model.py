"""The packaged pre-trained MVGFormer: one small file that loads by name with weights_only in
eval, suite, compare and predict, complete metadata, a clear error for a model it does not fit,
and float16 storage that reproduces the float32 weights to float16 precision."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from mvgformer.locations import conf_dir
from mvgformer.tasks.checkpoint import CheckpointMismatchError, build_module, load_checkpoint
from mvgformer.tasks.packaged import (
    packaged_metadata,
    packaged_model_path,
    resolve_checkpoint_path,
    restore_precision,
    slim_checkpoint,
)

from .conftest import EVAL_TINY, compose_cfg, one_thread
from .test_predict import FRAMES, SEQ, footage  # noqa: F401 (the footage fixture)

SUITE_SETS = set(OmegaConf.load(conf_dir() / "suite" / "generalization.yaml").sets)  # CMU0 ... user_rig


def test_the_packaged_file_is_small_and_loads_by_name_with_weights_only():
    path = packaged_model_path()
    assert path.is_file() and path.stat().st_size <= 5 * 1024 * 1024
    raw = torch.load(path, map_location="cpu", weights_only=True)
    assert raw["mvgformer"]["storage_dtype"] == "float16"
    assert all(v.dtype != torch.float32 for v in raw["state_dict"].values())
    assert "optimizer_states" not in raw and "loops" not in raw
    ckpt = load_checkpoint("packaged")
    assert resolve_checkpoint_path("packaged") == path
    assert all(v.dtype == torch.float32 for v in ckpt["state_dict"].values() if v.is_floating_point())
    # the decoder was trained on random rigs, none of a packaged rig
    assert ckpt["mvgformer"]["run_config"]["data"]["train"]["_target_"] == "mvgformer.data.AnyRigDataset"


def test_the_metadata_is_complete():
    meta = packaged_metadata()
    assert meta["file"] == packaged_model_path().name
    assert re.fullmatch(r"[0-9a-f]{40}", meta["commit"])
    assert meta["command"].startswith("mvgformer-train ") and "experiment=anyrig" in meta["command"]
    assert meta["frames"] == meta["config"]["data"]["train"]["num_frames"] > 0
    assert meta["fit_wall_s"] > 0 and meta["frames_seen"] > 0 and meta["cpu"]
    metrics = meta["suite"]["metrics"]
    assert set(metrics) == SUITE_SETS and meta["suite"]["frames_per_set"] >= 50
    for name, row in metrics.items():
        assert {"ap25", "ap100", "ap150", "map", "mpjpe", "recall500"} <= set(row), name
        assert 0.0 <= row["ap100"] <= 1.0
    assert "pcp" in metrics["shelf"] and "pcp" in metrics["campus"]
    assert meta["config"] == load_checkpoint("packaged")["mvgformer"]["run_config"]


def test_float16_storage_keeps_the_weights_to_float16_precision(trained_run, tmp_path):
    ckpt = load_checkpoint(trained_run / "checkpoints" / "best.ckpt")
    slim = slim_checkpoint(ckpt)
    torch.save(slim, tmp_path / "slim.ckpt")
    back = load_checkpoint(tmp_path / "slim.ckpt")
    for key, value in ckpt["state_dict"].items():
        if value.is_floating_point():
            assert back["state_dict"][key].dtype == value.dtype
            # float16 has an 11-bit significand: relative error <= 2^-11 (plus subnormals near 0)
            assert torch.allclose(back["state_dict"][key], value, rtol=2**-11, atol=1e-7), key
    assert restore_precision(dict(ckpt))["state_dict"] is ckpt["state_dict"]  # float32: untouched


def test_eval_and_suite_take_ckpt_packaged(tmp_path):
    from mvgformer.tasks import eval as eval_task

    cfg = compose_cfg("eval", ["ckpt=packaged", *EVAL_TINY, "sources.frames=2"], tmp_path / "eval")
    with one_thread():
        metrics = eval_task.run(cfg)
    assert 0.0 <= metrics["test/CMU0/recall500"] <= 1.0
    assert "packaged" in (tmp_path / "eval" / "results.md").read_text()


def test_compare_labels_the_packaged_model(tmp_path):
    from mvgformer.tasks.compare import find_checkpoints

    cfg = compose_cfg("compare", ["ckpts=[packaged]"], tmp_path / "compare")
    assert find_checkpoints(cfg) == [("packaged", packaged_model_path().resolve())]


def test_predict_takes_ckpt_packaged(footage, tmp_path):  # noqa: F811
    from mvgformer.tasks import predict as task

    seq = footage / SEQ
    cfg = compose_cfg(
        "predict",
        [
            "ckpt=packaged",
            "progress_bar=false",
            f"input={seq / 'hdImgs'}",
            f"calibration={seq / f'calibration_{SEQ}.json'}",
        ],
        tmp_path / "predict",
    )
    with one_thread():
        task.run(cfg)
    npz = np.load(tmp_path / "predict" / "poses.npz")
    assert npz["poses"].shape[0] == FRAMES and npz["poses"].shape[2:] == (15, 4)
    written = json.loads((tmp_path / "predict" / "poses.json").read_text())
    assert written["checkpoint"] == "packaged"


def test_ckpt_packaged_with_a_model_config_it_does_not_fit_is_a_clear_error():
    ckpt = load_checkpoint("packaged")
    net = dict(ckpt["hyper_parameters"]["net"], d_model=32)
    with pytest.raises(CheckpointMismatchError, match="does not fit the requested model config") as err:
        build_module(ckpt, ["x"], net=net, where="packaged")
    assert str(err.value).startswith("packaged:") and "keys with another shape" in str(err.value)
