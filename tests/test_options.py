"""The option groups of MVGFormerModule: defaults in one place, unknown keys and bad values refused."""

from __future__ import annotations

import pytest
import torch

from mvgformer.lit import MVGFormerModule
from mvgformer.options import LossOptions, OptimOptions, OptionsError, PostprocessOptions

NET = {
    "_target_": "mvgformer.model.MVGFormer",
    "backbone": {"_target_": "mvgformer.model.PoseResNet", "depth": 18, "width": 8, "deconv_channels": [16, 16, 16]},
    "num_queries": 4,
    "num_layers": 1,
    "d_model": 16,
    "n_heads": 2,
    "n_points": 1,
    "ffn_dim": 16,
}


@pytest.mark.parametrize(
    "group, values, message",
    [
        ("loss", {"weight": {"loss_3d": 1.0}}, r"model.loss: unknown key\(s\) \['weight'\]"),
        ("loss", {"weights": {"loss_3": 1.0}}, r"model.loss.weights: unknown term\(s\) \['loss_3'\]"),
        ("loss", {"ce_target": "soft"}, r"model.loss.ce_target: 'soft' is not one of \['binary', 'quality'\]"),
        ("loss", {"quality_tau": 0}, r"model.loss.quality_tau: expected > 0"),
        ("optim", {"lr_": 1e-3}, r"model.optim: unknown key\(s\) \['lr_'\]"),
        ("optim", {"schedule": "cosine"}, r"model.optim.schedule: 'cosine' is not one of"),
        ("assignment", {"method": "greedy"}, r"model.assignment.method: 'greedy'"),
        ("postprocess", {"score_thresh": 0.2}, r"model.postprocess: unknown key\(s\) \['score_thresh'\]"),
    ],
)
def test_a_misspelled_key_or_bad_value_names_the_group(group, values, message):
    with pytest.raises(OptionsError, match=message):
        MVGFormerModule(net=NET, **{group: values})


def test_adamw_keeps_a_weight_decay_of_zero():
    """AdamW used to turn weight_decay 0 into 1e-4."""
    module = MVGFormerModule(net=NET, optim={"optimizer": "adamw", "weight_decay": 0.0})
    opt = module.configure_optimizers()
    opt = opt["optimizer"]
    assert isinstance(opt, torch.optim.AdamW)
    assert all(g["weight_decay"] == 0.0 for g in opt.param_groups)


def test_the_defaults_are_the_published_settings_and_partial_groups_keep_them():
    module = MVGFormerModule(net=NET, loss={"weights": {"loss_3d": 0.5}})
    assert module.loss_cfg["weights"] == {"loss_3d": 0.5, "loss_2d": 5.0, "loss_ce": 2.0, "loss_view": 0.0}
    assert module.assign_cfg == {"method": "knn", "k": 5}
    assert (module.optim_cfg["optimizer"], module.optim_cfg["lr"], module.optim_cfg["milestones"]) == (
        "adam",
        4e-4,
        [40],
    )
    assert module.post_cfg == PostprocessOptions().as_dict() and module.post_cfg["score_threshold"] == 0.1
    assert LossOptions.parse(None).weights == {"loss_3d": 5.0, "loss_2d": 5.0, "loss_ce": 2.0, "loss_view": 0.0}
    assert OptimOptions.parse({"lr": 1e-3}).lr == 1e-3
