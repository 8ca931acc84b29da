import torch

from mvgformer.model import assign, nearby_joints_nms, postprocess
from mvgformer.model.queries import mean_pose


def _pose(x, y):
    return mean_pose() + torch.tensor([x, y, 900.0])


def test_nms_removes_near_duplicates_and_keeps_distinct_people():
    poses = torch.stack([_pose(0, 0), _pose(10, 0), _pose(1000, 0), _pose(1005, 5)])
    scores = torch.tensor([0.6, 0.9, 0.5, 0.4])
    keep = nearby_joints_nms(poses, scores)
    assert sorted(keep.tolist()) == [1, 2]


def test_nms_edge_cases():
    assert nearby_joints_nms(torch.zeros(0, 15, 3), torch.zeros(0)).numel() == 0
    identical = torch.stack([_pose(0, 0)] * 3)
    assert nearby_joints_nms(identical, torch.tensor([0.2, 0.7, 0.1])).tolist() == [1]
    # zero-extent poses (all joints at one point) crash the published code; here they are kept once
    degenerate = torch.zeros(2, 15, 3)
    keep = nearby_joints_nms(degenerate, torch.tensor([0.3, 0.4]))
    assert 1 <= keep.numel() <= 2 and 1 in keep.tolist()


def test_postprocess_thresholds_sorts_and_pads():
    poses = torch.stack([_pose(0, 0), _pose(2000, 0), _pose(-2000, 0), _pose(5, 0)])[None]
    scores = torch.tensor([[0.5, 0.05, 0.8, 0.45]])
    active = torch.tensor([[True, True, True, True]])
    p, s, v, q = postprocess(poses, scores, active, 0.1, nms=True, max_detections=3)
    assert v.tolist() == [[True, True, False]]
    assert q.tolist() == [[2, 0, -1]]  # the query of each detection (query 3 is NMS-ed into 0; 1 is below 0.1)
    assert s[0, :2].tolist() == [0.800000011920929, 0.5]
    torch.testing.assert_close(p[0, 0], poses[0, 2])
    p, s, v, q = postprocess(poses, scores, torch.zeros(1, 4, dtype=torch.bool), 0.1)
    assert not v.any() and (q == -1).all()


def test_knn_assignment_picks_nearest_anchors_per_person():
    anchors = torch.stack([_pose(x, 0) for x in (0, 100, 200, 3000, 3100)])[None]  # (1, 5, 15, 3)
    gt = torch.stack([_pose(90, 0), _pose(3050, 0), _pose(0, 0)])[None]
    valid = torch.tensor([[True, True, False]])
    ((q, p),) = assign(anchors, gt, valid, "knn", 2)
    assert p.tolist() == [0, 0, 1, 1]
    assert sorted(q[:2].tolist()) == [0, 1] and sorted(q[2:].tolist()) == [3, 4]
    ((q, p),) = assign(anchors, gt, valid, "hungarian")
    assert dict(zip(p.tolist(), q.tolist())) == {0: 1, 1: 3} or dict(zip(p.tolist(), q.tolist())) == {0: 1, 1: 4}
    ((q, p),) = assign(anchors, gt, torch.zeros(1, 3, dtype=torch.bool))
    assert q.numel() == 0


def _group():
    """Four duplicates of one person at x = 0, 40, 60, 300 mm (the last one the top-scoring) and a
    distinct person 3 m away: every duplicate is within the NMS distance of the top pose."""
    poses = torch.stack([_pose(0, 0), _pose(40, 0), _pose(60, 0), _pose(300, 0), _pose(3000, 0)])
    scores = torch.tensor([0.5, 0.6, 0.55, 0.9, 0.7])
    return poses[None], scores[None], torch.ones(1, 5, dtype=torch.bool)


def test_nms_keep_top_reports_the_top_scoring_pose():
    poses, scores, active = _group()
    p, s, v, q = postprocess(poses, scores, active, 0.1, nms_keep="top")
    assert q[0, :2].tolist() == [3, 4] and v[0].sum() == 2
    torch.testing.assert_close(p[0, 0], poses[0, 3])


def test_nms_keep_medoid_reports_the_member_the_group_agrees_on():
    poses, scores, active = _group()
    p, s, v, q = postprocess(poses, scores, active, 0.1, nms_keep="medoid")
    # hand-computed: every joint of member m is x_m in x, so the mean joint distance is |x_m - x_n|;
    # the score-weighted cost sum_n s_n |x_m - x_n| of x = 0, 40, 60, 300 with s = 0.5, 0.6, 0.55, 0.9:
    # 0: 24 + 33 + 270 = 327; 40: 20 + 11 + 234 = 265; 60: 30 + 12 + 216 = 258; 300: 150 + 156 + 132 = 438
    assert q[0, :2].tolist() == [2, 4]
    torch.testing.assert_close(p[0, 0], poses[0, 2])
    assert s[0, 0].item() == scores[0, 3].item()  # the group keeps its confidence (the top score)
    # a group of two reports its top-scoring member (its cost is the other's score times the distance)
    pair = torch.stack([_pose(0, 0), _pose(50, 0)])[None]
    _, _, _, q = postprocess(
        pair, torch.tensor([[0.4, 0.8]]), torch.ones(1, 2, dtype=torch.bool), 0.1, nms_keep="medoid"
    )
    assert q[0, 0].item() == 1


def test_nms_keep_mean_reports_the_score_weighted_mean_pose():
    poses, scores, active = _group()
    p, s, v, q = postprocess(poses, scores, active, 0.1, nms_keep="mean")
    x = (0.5 * 0 + 0.6 * 40 + 0.55 * 60 + 0.9 * 300) / (0.5 + 0.6 + 0.55 + 0.9)  # 128.2 mm, by hand
    torch.testing.assert_close(p[0, 0], _pose(x, 0), atol=1e-3, rtol=0)
    assert q[0, :2].tolist() == [3, 4]
    torch.testing.assert_close(p[0, 1], poses[0, 4])  # a group of one is itself


def test_nms_keep_members_are_not_claimed_twice():
    """A pose that an earlier, higher-scoring group suppressed is no member of a later group."""
    poses = torch.stack([_pose(0, 0), _pose(400, 0), _pose(800, 0)])[None]  # close within 474 mm (0.3 x diagonal)
    scores = torch.tensor([[0.9, 0.3, 0.8]])
    from mvgformer.model.nms import nearby, nms_groups

    close = nearby(poses[0], poses[0])
    assert close[0, 1] and close[2, 1] and not close[0, 2]  # the middle pose is close to both
    assert nms_groups(poses[0], scores[0]) == [(0, [0, 1]), (2, [2])]
    p, _, _, q = postprocess(poses, scores, torch.ones(1, 3, dtype=torch.bool), 0.1, nms_keep="mean")
    torch.testing.assert_close(p[0, 1], poses[0, 2])


def test_nms_keep_bad_value_names_its_group():
    import pytest

    from mvgformer.options import OptionsError, PostprocessOptions

    with pytest.raises(OptionsError, match=r"model\.postprocess\.nms_keep: 'best' is not one of"):
        PostprocessOptions.parse({"nms_keep": "best"})
