"""The heatmap evidence of reported poses (model.net.score_evidence) and the ranking it feeds."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mvgformer.data.contract import CAMERA_KEYS
from mvgformer.model.evidence import pose_evidence
from mvgformer.model.nms import postprocess

from .conftest import make_batch, tiny_model
from .test_peak_snap import _rig

NET = (160, 96)
HM = (24, 40)  # stride 4


def _projections(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(V, L, 2) network pixels of world points X (L, 3) through projection matrices P (V, 3, 4)."""
    proj = np.einsum("vij,lj->vli", P, np.hstack([X, np.ones((len(X), 1))]))
    return proj[..., :2] / proj[..., 2:]


def test_the_evidence_is_the_heatmaps_at_the_joints_projections_re_derived_in_numpy():
    V, J, Q = 4, 3, 2
    cams, P = _rig(V)
    rng = np.random.default_rng(0)
    X = rng.uniform([-600, -600, 400], [600, 600, 1500], size=(Q * J, 3))  # two poses of three joints
    hm = torch.tensor(rng.uniform(0.0, 1.0, size=(1, V, J, *HM))).float()
    hm[0, 2] = 0.01  # view 2 sees nothing: below the step's evidence level everywhere
    got_h = pose_evidence(torch.tensor(X).float().view(1, Q, J, 3), hm, cams, NET, "height")[0]
    got_s = pose_evidence(torch.tensor(X).float().view(1, Q, J, 3), hm, cams, NET, "height_seen")[0]
    uv = _projections(P, X)  # (V, L, 2)
    value = np.zeros((V, Q * J))
    for v in range(V):
        for i in range(Q * J):
            col, row = np.round((uv[v, i] + 0.5) / 4.0 - 0.5).astype(int)
            assert 0 <= col < HM[1] and 0 <= row < HM[0]  # every joint projects into every view
            value[v, i] = hm[0, v, i % J, row, col]
    want_h = value.mean(0).reshape(Q, J).mean(1)
    want_s = want_h * (value >= 0.05).mean(0).reshape(Q, J).mean(1)
    np.testing.assert_allclose(got_h.numpy(), want_h, rtol=1e-5)
    np.testing.assert_allclose(got_s.numpy(), want_s, rtol=1e-5)
    assert (got_s < got_h).all()  # one view in four sees nothing: seen 3/4


def test_a_pose_where_the_heatmaps_show_nobody_has_no_evidence():
    V, J = 4, 3
    cams, P = _rig(V)
    X = np.array([[0.0, 0.0, 900.0], [100.0, 0.0, 1200.0], [0.0, 150.0, 600.0]])
    uv = torch.tensor(_projections(P, X)).float()  # (V, J, 2)
    from mvgformer.model.heatmaps import gaussian_heatmaps

    hm = gaussian_heatmaps(uv[:, None], torch.ones(V, 1, J, dtype=torch.bool), HM, 4.0, 2.0)[None]  # (1, V, J, ...)
    poses = torch.tensor(np.stack([X, X + [2500.0, 0.0, 0.0]])).float()[None]  # the person, and one 2.5 m off
    ev = pose_evidence(poses, hm, cams, NET, "height")[0]
    assert ev[0] > 0.8 and ev[1] < 0.1  # the far pose projects near the person in one view of four at most
    with pytest.raises(ValueError, match="score evidence"):
        pose_evidence(poses, hm, cams, NET, "peaks")


def test_rank_scores_order_the_detections_and_the_threshold_stays_on_the_scores():
    poses = torch.stack([torch.full((15, 3), 1000.0 * q) for q in range(4)])[None]  # (1, 4, J, 3) far apart
    scores = torch.tensor([[0.9, 0.5, 0.3, 0.05]])
    rank = torch.tensor([[0.1, 0.4, 0.3, 0.99]])
    active = torch.ones(1, 4, dtype=torch.bool)
    p, s, v, q = postprocess(poses, scores, active, 0.1, True, rank_scores=rank)
    assert q[0, : int(v.sum())].tolist() == [1, 2, 0]  # query 3 is under the threshold on its score
    torch.testing.assert_close(s[0, :3], torch.tensor([0.4, 0.3, 0.1]))
    # duplicates: NMS keeps the group member with the higher rank score
    body = torch.linspace(0.0, 1700.0, 45).view(15, 3)  # a pose with an extent, and its copy 5 mm off
    dup = torch.stack([body, body + 5.0])[None]
    _, s2, v2, q2 = postprocess(
        dup,
        torch.tensor([[0.9, 0.8]]),
        torch.ones(1, 2, dtype=torch.bool),
        0.1,
        True,
        nms_keep="top",
        rank_scores=torch.tensor([[0.2, 0.7]]),
    )
    assert int(v2.sum()) == 1 and int(q2[0, 0]) == 1


def test_the_network_ranks_by_its_scores_times_the_evidence_at_evaluation_only():
    batch = make_batch()
    plain = tiny_model(num_layers=2, final_step="peaks").eval()
    ranked = tiny_model(num_layers=2, final_step="peaks", score_evidence="height_seen").eval()
    ranked.load_state_dict(plain.state_dict())
    with torch.no_grad():
        a, b = plain(batch).last, ranked(batch).last
        hm = ranked.encode(batch["images"]).heatmaps
    assert a.rank_scores is None
    torch.testing.assert_close(b.poses_3d, a.poses_3d)
    torch.testing.assert_close(b.scores, a.scores)
    H, W = batch["images"].shape[-2:]
    cams = {k: batch[k] for k in CAMERA_KEYS}
    ev = pose_evidence(a.poses_3d, hm, cams, (W, H), "height_seen")
    torch.testing.assert_close(b.rank_scores, a.scores * ev)
    with pytest.raises(ValueError, match="score_evidence"):
        tiny_model(score_evidence="peaks")
