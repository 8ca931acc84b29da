"""The compatible mode equals the official forward, layer by layer, on fixture A.

tests/fixtures/official/A holds what the official MVGFormer code computed for formula weights and
formula images seen by the five real CMU0 cameras (B = 2, Q = 1024; its README says what each
tensor is). The weights and images are rebuilt here (tests/model/official_fixture.py), loaded
through the converter and run through this project's batch contract with the published
switches on (conf/model/mvgformer_official.yaml). Per decoder layer: the selected query set, and
the 3D joints of the selected queries within the official code's own fp32-vs-fp64 spread.
"""

from __future__ import annotations

import json

import pytest
import torch

from mvgformer.model.official import load_official, official_net_config

from .official_fixture import FIXTURE, fixture_batch, formula_weights


@pytest.fixture(scope="module")
def run():
    expected = torch.load(FIXTURE / "expected.pt", weights_only=True)
    keys = json.loads((FIXTURE / "keys.json").read_text())["keys"]
    net = load_official(formula_weights(keys, int(expected["weight_seed"])))
    batch = fixture_batch(FIXTURE, expected)  # also checks the rebuilt images' sha256
    before = torch.get_num_threads()
    torch.set_num_threads(max(1, min(2, before)))
    try:
        with torch.no_grad():
            out = net(batch)
    finally:
        torch.set_num_threads(before)
    return out, expected


def test_the_official_config_switches_the_published_behaviours_on():
    net = official_net_config()
    assert (net["query_flow"], net["triangulation"], net["projection"]) == ("official", "official", "official")
    assert net["offset_scale"] == 1.0 and net["backbone"]["lateral"] is False and net["num_queries"] == 1024


def test_anchors_equal_the_official_ones(run):
    out, expected = run
    assert (out.anchors - expected["anchors"]).abs().max() < 1e-3  # mm (float32 grid + mean pose)


@pytest.mark.parametrize("layer", range(4))
def test_each_layer_selects_the_same_queries_and_triangulates_the_same_poses(run, layer):
    out, expected = run
    ours, ref = out.layers[layer], expected["layers"][layer]
    flips_fp64 = int((ref["fp64_selected"] != ref["selected"]).sum())
    assert int((ours.active != ref["selected"]).sum()) <= max(4, 2 * flips_fp64)
    # unselected queries output exactly 0, as published
    assert bool((ours.poses_3d[~ours.active] == 0).all())
    both = ours.active & ref["selected"]
    diff = (ours.poses_3d.double() - ref["poses_3d"].double()).abs().amax(-1)[both]  # (N, J) mm
    spread = ref["fp64_pose_absdiff"].double()[both]
    assert float(diff.median()) <= max(0.1, 3 * float(spread.median()))
    within = (diff <= torch.maximum(10 * spread, torch.full_like(spread, 0.1))).double().mean()
    assert float(within) >= 0.98, f"layer {layer}: {100 * float(within):.1f} % of joints within tolerance"
    # the class probabilities of every query
    torch.testing.assert_close(ours.scores, ref["prob"][..., 1], atol=5e-3, rtol=0)


def test_the_final_scores_and_candidates_equal_the_official_ones(run):
    out, expected = run
    last = out.last
    assert int((last.active != expected["val_valid"]).sum()) <= 4
    both = last.active & expected["val_valid"]
    assert float((last.scores - expected["val_score"]).abs()[both].median()) < 1e-4


def test_rebuilt_images_one_grey_level_off_in_places_are_accepted_and_others_refused():
    """Another CPU's bicubic resize may round a few pixels differently: within the stated
    tolerance of the stored per-image statistics that is accepted, a different image is not."""
    import numpy as np

    from .official_fixture import FIXTURE, check_images, formula_images

    expected = torch.load(FIXTURE / "expected.pt", weights_only=True)
    B, V = int(expected["batch"]), int(expected["num_views"])
    u8 = formula_images(int(expected["image_seed"]), B, V)
    check_images(u8, expected)  # this machine: the same bytes
    nudged = u8.copy()
    nudged[0, 0, ::97, ::89, 0] = np.clip(nudged[0, 0, ::97, ::89, 0].astype(int) + 1, 0, 255).astype(np.uint8)
    check_images(nudged, expected)
    with pytest.raises(SystemExit, match=r"the rebuilt image \(0, 0\) differs"):
        check_images(formula_images(int(expected["image_seed"]) + 1, B, V), expected)  # other images
