"""The limb search before the last step (model.net.final_step_search=limbs): limb joints far from
their person re-seeded from their parents' heatmap support, on hand-built cameras."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvgformer.geometry.joints import PANOPTIC15
from mvgformer.model import mean_pose
from mvgformer.model.limb_search import LimbSearchSettings, search_limbs, search_settings, sphere_directions
from mvgformer.model.peak_snap import peak_step
from tests.model.test_mvgformer import tiny_model
from tests.model.test_peak_snap import _heatmaps, _rig

V, NET, MAP = 4, (320, 192), (48, 80)  # network input and heatmaps (stride 4): ~90 mm per heatmap pixel
L_ELBOW, L_WRIST, R_ELBOW, R_WRIST = (PANOPTIC15.index(n) for n in ("l_elbow", "l_wrist", "r_elbow", "r_wrist"))
L_SHOULDER, R_SHOULDER = PANOPTIC15.index("l_shoulder"), PANOPTIC15.index("r_shoulder")


def _person():
    """One standing person (the mean pose, its right arm held out, world mm), the rig, and its
    projections."""
    cams, P = _rig(V, scale=0.5)
    X = mean_pose().double().numpy() + np.array([100.0, -50.0, 900.0])  # (J, 3)
    # the right arm raised 90 degrees sideways about its shoulder (its limbs keep their lengths):
    # the wrists 0.45 m apart, the elbows 0.72 m
    shoulder = X[R_SHOULDER]
    axis = np.cross([0.0, 0.0, 1.0], shoulder - X[L_SHOULDER])
    axis /= np.linalg.norm(axis)
    turn = np.cross(np.eye(3), -axis)  # (3, 3) rotation by -90 degrees about `axis` (Rodrigues)
    turn = np.eye(3) + turn + turn @ turn
    X[[R_ELBOW, R_WRIST]] = shoulder + (X[[R_ELBOW, R_WRIST]] - shoulder) @ turn.T
    proj = np.einsum("vij,lj->vli", P, np.hstack([X, np.ones((len(X), 1))]))
    uv = proj[..., :2] / proj[..., 2:]  # (V, J, 2) network px, an independent pinhole projection
    return cams, X, uv


def _blobs(uv: np.ndarray) -> torch.Tensor:
    """(V, J, 48, 80) Gaussians (std 1.5 heatmap px) at each view's (J, 2) points, zero below 0.01
    as a backbone's heatmaps are away from people."""
    hm = torch.cat([_heatmaps(torch.tensor(uv[v]).float(), size=MAP, sigma=1.5) for v in range(V)], 1)[0]
    return hm * (hm >= 0.01)


def _maps(uv: np.ndarray) -> torch.Tensor:
    """(1, V, J, 48, 80) the heatmaps of one person's joints."""
    return _blobs(uv)[None]


def _refine(pose: torch.Tensor, hm: torch.Tensor, cams, search: bool) -> torch.Tensor:
    """The last step (8 rounds, heatmap weights) of a (J, 3) pose, after the search or not."""
    start = pose[None, None]  # (1, 1, J, 3)
    if search:
        start, _ = search_limbs(start, hm, cams, NET)
    J = pose.shape[0]
    out, _, _ = peak_step(start.view(1, J, 3), torch.full((1, V, J), 1.0 / V), hm, cams, NET, "heatmap", iterations=8)
    return out.view(J, 3)


def test_a_wrist_far_from_its_person_is_found_again_and_the_step_alone_cannot():
    cams, X, uv = _person()
    hm = _maps(uv)
    truth = torch.tensor(X).float()
    wrong = truth.clone()
    wrong[L_WRIST] += torch.tensor([0.0, 0.0, 1000.0])  # 1 m up: ~11 heatmap px in every view
    alone = (_refine(wrong, hm, cams, search=False) - truth).norm(dim=-1)
    searched = (_refine(wrong, hm, cams, search=True) - truth).norm(dim=-1)
    assert alone[L_WRIST] > 500.0, alone  # the step's window does not reach the wrist
    assert searched[L_WRIST] < 30.0, searched  # the search puts it in the step's reach again
    assert searched.max() < 30.0


def test_the_true_pose_is_left_alone():
    cams, X, uv = _person()
    truth = torch.tensor(X).float()[None, None]  # (1, 1, J, 3)
    out, moved = search_limbs(truth, _maps(uv), cams, NET)
    assert not moved.any()
    torch.testing.assert_close(out, truth)


def test_a_left_arm_on_the_right_one_moves_back_where_the_left_heatmaps_fire_on_both():
    cams, X, uv = _person()
    hm = _maps(uv)
    # the backbone's confusion of left and right: the left elbow's and wrist's heatmaps also show a
    # weaker blob on the right elbow and wrist
    blobs = _blobs(uv)  # (V, J, H_h, W_h)
    for left, right in ((L_ELBOW, R_ELBOW), (L_WRIST, R_WRIST)):
        hm[0, :, left] = torch.maximum(hm[0, :, left], 0.5 * blobs[:, right])
    truth = torch.tensor(X).float()
    wrong = truth.clone()
    wrong[L_ELBOW], wrong[L_WRIST] = truth[R_ELBOW], truth[R_WRIST]  # the left arm on the right one
    out, moved = search_limbs(wrong[None, None], hm, cams, NET)
    assert moved[0, 0, L_ELBOW] and moved[0, 0, L_WRIST]
    assert not moved[0, 0, R_ELBOW] and not moved[0, 0, R_WRIST]  # the side with the stronger evidence stays
    # without the search the step stays on the right arm (the left heatmaps fire there)
    alone = (_refine(wrong, hm, cams, search=False) - truth).norm(dim=-1)
    searched = (_refine(wrong, hm, cams, search=True) - truth).norm(dim=-1)
    assert alone[L_WRIST] > 150.0, alone
    assert searched[[L_ELBOW, L_WRIST]].max() < 30.0, searched


def test_a_joint_no_view_shows_stays_where_it_is():
    cams, X, uv = _person()
    hm = _maps(uv)
    hm[0, :, L_WRIST] = 0.0  # occluded everywhere
    wrong = torch.tensor(X).float()
    wrong[L_WRIST] += torch.tensor([400.0, 0.0, 0.0])
    out, moved = search_limbs(wrong[None, None], hm, cams, NET)
    assert not moved.any()
    torch.testing.assert_close(out[0, 0], wrong)


def test_the_directions_cover_the_sphere_evenly():
    d = sphere_directions(200).double()
    torch.testing.assert_close(d.norm(dim=-1), torch.ones(200, dtype=torch.float64), atol=1e-6, rtol=0)
    assert d.mean(0).norm() < 0.02  # no side favoured
    cos = d @ d.T - 2 * torch.eye(200, dtype=torch.float64)
    nearest = torch.rad2deg(torch.arccos(cos.max(1).values.clamp(max=1)))
    # 200 directions: ~4 pi / 200 sr each, a spacing of ~14 degrees
    assert nearest.min() > 8.0 and nearest.max() < 20.0, (nearest.min(), nearest.max())


def test_bad_settings_are_named_and_the_model_takes_the_option():
    with pytest.raises(ValueError, match="final_step_search must be one of"):
        search_settings("arms", None, 15)
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['radius'\]"):
        search_settings("limbs", {"radius": 3}, 15)
    with pytest.raises(ValueError, match="panoptic15"):
        search_settings("limbs", None, 14)
    with pytest.raises(ValueError, match="margin"):
        LimbSearchSettings(margin=-0.1)
    with pytest.raises(ValueError, match="radii"):
        LimbSearchSettings(radii=())
    model = tiny_model(
        num_layers=1, final_step="peaks", final_step_search="limbs", final_step_search_settings={"directions": 50}
    )
    assert model.final_step_search_settings.directions == 50
    with pytest.raises(ValueError, match="final_step_search must be one of"):
        tiny_model(final_step_search="arms")


def test_only_the_active_queries_are_searched():
    cams, X, uv = _person()
    hm = _maps(uv)
    wrong = torch.tensor(X).float()
    wrong[L_WRIST] += torch.tensor([0.0, 0.0, 1000.0])
    poses = wrong.expand(1, 3, -1, -1).clone()  # (1, 3, J, 3): three queries with the same pose
    every, _ = search_limbs(poses, hm, cams, NET)
    out, moved = search_limbs(poses, hm, cams, NET, active=torch.tensor([[True, False, True]]))
    assert moved[0, 0, L_WRIST] and moved[0, 2, L_WRIST] and not moved[0, 1].any()
    torch.testing.assert_close(out[0, [0, 2]], every[0, [0, 2]])
    torch.testing.assert_close(out[0, 1], wrong)


def test_a_batch_searches_each_sample_as_alone():
    cams, X, uv = _person()
    hm = _maps(uv)
    truth = torch.tensor(X).float()
    wrong = truth.clone()
    wrong[L_WRIST] += torch.tensor([0.0, 0.0, 1000.0])
    wrong[R_ELBOW] += torch.tensor([0.0, 0.0, 900.0])
    pair = {k: torch.cat([v, v]) for k, v in cams.items()}  # two samples of the same rig
    poses = torch.stack([wrong, truth])[:, None]  # (2, 1, J, 3): one needs the search, one does not
    out, moved = search_limbs(poses, torch.cat([hm, hm]), pair, NET)
    alone, _ = search_limbs(wrong[None, None], hm, cams, NET)
    torch.testing.assert_close(out[0], alone[0])
    assert moved[0, 0, L_WRIST] and moved[0, 0, R_ELBOW] and not moved[1].any()
    torch.testing.assert_close(out[1, 0], truth)


def _project(X: np.ndarray) -> np.ndarray:
    """(V, J, 2) network px of (J, 3) world points through :func:`_person`'s rig (numpy pinhole)."""
    _, P = _rig(V, scale=0.5)
    proj = np.einsum("vij,lj->vli", P, np.hstack([X, np.ones((len(X), 1))]))
    return proj[..., :2] / proj[..., 2:]


def test_a_wrist_on_a_neighbours_wrist_comes_back_when_its_forearm_outgrows_the_other():
    cams, _, _ = _person()
    # the mean pose, arms down: its left and right limbs differ in length by < 60 mm (by hand)
    X = mean_pose().double().numpy() + np.array([100.0, -50.0, 900.0])  # (J, 3)
    Y = X + np.array([-800.0, 300.0, 0.0])  # a second person 0.85 m away, the same pose
    hm = torch.maximum(_blobs(_project(X)), _blobs(_project(Y)))[None]  # (1, V, J, H_h, W_h) both people
    truth = torch.tensor(X).float()
    wrong = truth.clone()
    wrong[L_WRIST] = torch.tensor(Y[L_WRIST]).float()  # the left wrist on the neighbour's: full support there
    forearm = (wrong[L_WRIST] - wrong[L_ELBOW]).norm()
    other = (truth[R_WRIST] - truth[R_ELBOW]).norm()
    assert forearm > other + 500.0, (forearm, other)  # by hand: the mirror's forearm is the true length
    off, _ = search_limbs(wrong[None, None], hm, cams, NET, LimbSearchSettings(stretch=0.0))  # supported there
    torch.testing.assert_close(off[0, 0], wrong)
    settings = LimbSearchSettings()  # stretch 150 mm
    assert settings.stretch == 150.0
    out, moved = search_limbs(wrong[None, None], hm, cams, NET, settings)
    assert moved[0, 0].nonzero().flatten().tolist() == [L_WRIST]
    step = peak_step(out.view(1, -1, 3), torch.full((1, V, 15), 1.0 / V), hm, cams, NET, "heatmap", iterations=8)[0]
    assert (step.view(-1, 3) - truth).norm(dim=-1).max() < 30.0  # back on its own wrist after the step
    # both people's true poses: equal forearms, nothing moves
    same, moved = search_limbs(torch.stack([truth, torch.tensor(Y).float()])[None], hm, cams, NET, settings)
    assert not moved.any()
    with pytest.raises(ValueError, match="stretch"):
        LimbSearchSettings(stretch=-1.0)
