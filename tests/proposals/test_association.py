"""Cross-view association against points projected with OpenCV (the independent reference)."""

import cv2
import numpy as np
import torch

from mvgformer.geometry import PANOPTIC15, load_rig, stack_cameras
from mvgformer.model import mean_pose
from mvgformer.proposals import associate, group_persons, tree_order

CMU0 = ["00_03", "00_06", "00_12", "00_13", "00_23"]
W, H = 320, 192


def _cams():
    cams = load_rig("panoptic").select(CMU0)
    t = stack_cameras(cams)
    s = min(W / 1920, H / 1080)
    A = torch.tensor([[s, 0, W / 2 - s * 960], [0, s, H / 2 - s * 540], [0, 0, 1.0]])
    out = {k: t[k][None].float() for k in ("K", "R", "t", "dist", "image_size")}
    out["affine"] = A.expand(1, len(cams), 3, 3).clone()
    return cams, out, A.numpy()


def _project_cv(cams, A, X):
    """(N, 3) mm -> (V, N, 2) network pixels with cv2.projectPoints."""
    out = []
    for c in cams:
        uv, _ = cv2.projectPoints(
            X.reshape(-1, 1, 3),
            cv2.Rodrigues(np.asarray(c.R))[0],
            np.asarray(c.t, float),
            np.asarray(c.K, float),
            np.asarray(c.dist, float),
        )
        uv = uv.reshape(-1, 2)
        out.append(uv @ A[:2, :2].T + A[:2, 2])
    return np.stack(out)


def _visible_points(cams, A, rng, n):
    """n random points inside every view's original image (rejection sampling)."""
    out = []
    Ainv = np.linalg.inv(np.vstack([A[:2], [0, 0, 1]]))
    while len(out) < n:
        X = rng.uniform([-1500, -1500, 200], [1500, 1500, 1700], (1, 3))
        uv = _project_cv(cams, A, X)[:, 0]  # (V, 2) network pixels
        orig = uv @ Ainv[:2, :2].T + Ainv[:2, 2]
        if all((0 <= o[0] < c.image_size[0]) and (0 <= o[1] < c.image_size[1]) for o, c in zip(orig, cams)):
            out.append(X[0])
    return np.stack(out)


def test_recovers_points_and_ignores_clutter():
    cams, tens, A = _cams()
    rng = np.random.default_rng(0)
    J, M, V = 3, 6, len(cams)
    pts = _visible_points(cams, A, rng, J * 2).reshape(J, 2, 3)  # two persons' points per joint type
    uv = torch.zeros(V, J, M, 2)
    score = torch.zeros(V, J, M)
    valid = torch.zeros(V, J, M, dtype=torch.bool)
    for j in range(J):
        proj = _project_cv(cams, A, pts[j])  # (V, 2, 2)
        uv[:, j, :2] = torch.tensor(proj, dtype=torch.float32)
        valid[:, j, :2] = True
        score[:, j, :2] = 0.8
        # one clutter candidate per view, unrelated across views
        uv[:, j, 2] = torch.tensor(rng.uniform([0, 0], [W, H], (V, 2)), dtype=torch.float32)
        valid[:, j, 2], score[:, j, 2] = True, 0.9
    valid[0, 1, 0] = False  # person 0's joint 1 is missed in view 0: 4 views remain
    out = associate(uv, score, valid, tens, (W, H), max_px=3.0, min_views=3)  # clutter may agree in 2 views
    for j in range(J):
        got = out.xyz[j][out.valid[j]].numpy()
        assert got.shape[0] == 2, (j, got)
        d = np.linalg.norm(got[:, None] - pts[j][None], axis=-1).min(0)
        assert np.all(d < 2.0), d  # mm, from 320 x 192 float32 pixels
    views = {int(v) for v in out.views[1][out.valid[1]]}
    assert views == {4, 5}


def test_single_view_point_is_not_triangulated():
    cams, tens, A = _cams()
    V = len(cams)
    proj = _project_cv(cams, A, np.array([[0.0, 0.0, 1000.0]]))
    uv = torch.zeros(V, 1, 2, 2)
    valid = torch.zeros(V, 1, 2, dtype=torch.bool)
    uv[:, 0, 0] = torch.tensor(proj[:, 0], dtype=torch.float32)
    valid[2, 0, 0] = True  # seen in one view only
    out = associate(uv, valid.float(), valid, tens, (W, H))
    assert not out.valid.any()


def test_group_persons_recovers_two_people_and_fills_missing():
    from mvgformer.proposals.association import JointPoints

    mp = mean_pose().double()
    J = mp.shape[0]
    people = torch.stack([mp + torch.tensor([-800.0, 0, 900]), mp + torch.tensor([700.0, 300, 900])])  # (2, J, 3)
    xyz = people.permute(1, 0, 2).clone()  # (J, K=2, 3), candidates in swapped order for some joints
    xyz[5] = xyz[5].flip(0)
    valid = torch.ones(J, 2, dtype=torch.bool)
    valid[11, 1] = False  # one wrist of person 1 not found
    pts = JointPoints(xyz=xyz, score=torch.full((J, 2), 0.5), views=torch.full((J, 2), 3), valid=valid)
    poses, found, score = group_persons(pts, mp, PANOPTIC15.limbs, PANOPTIC15.root, seed_joint=0)
    assert poses.shape == (2, J, 3)
    order = poses[:, 2, 0].argsort()
    poses, found = poses[order], found[order]
    missing = found.logical_not().nonzero().tolist()
    assert missing == [[1, 11]]
    np.testing.assert_allclose(poses[0].numpy(), people[0].numpy(), atol=1e-6)
    ok = torch.ones(J, dtype=torch.bool)
    ok[11] = False
    np.testing.assert_allclose(poses[1][ok].numpy(), people[1][ok].numpy(), atol=1e-6)
    # the missing wrist: its elbow plus the mean pose's forearm vector
    np.testing.assert_allclose(poses[1, 11].numpy(), (people[1, 10] + mp[11] - mp[10]).numpy(), atol=1e-6)
    np.testing.assert_allclose(score.numpy(), [0.5, 0.5 * 14 / 15], atol=1e-6)


def test_tree_order_covers_the_skeleton():
    order = tree_order(PANOPTIC15.limbs, PANOPTIC15.root, 15)
    assert len(order) == 14 and order[0][0] == PANOPTIC15.root
    seen = {PANOPTIC15.root}
    for p, c in order:
        assert p in seen
        seen.add(c)
