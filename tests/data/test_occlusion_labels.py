"""Occlusion labels of synthetic frames: which views see a joint on its own person's pixels."""

import numpy as np
import pytest
import torch

from mvgformer.data import AnyRigDataset, SyntheticMultiViewDataset
from mvgformer.data.collate import collate_samples
from mvgformer.data.synthetic.occlusion import joints_seen

CMU0 = ["00_03", "00_06", "00_12", "00_13", "00_23"]


def test_joints_seen_reads_the_label_under_each_joint_by_hand():
    labels = np.zeros((2, 4, 5), np.uint8)  # (V, H, W)
    labels[0, 1, 2] = 1  # view 0: person 0 at pixel (x 2, y 1)
    labels[0, 3, 4] = 2  # view 0: person 1 at (4, 3)
    labels[1, 1, 2] = 2  # view 1: person 1 in front of person 0's joint
    poses = torch.tensor(
        [  # (V, P, J, 2) with J = 1
            [[[2.4, 0.6]], [[3.6, 3.4]]],  # rounds to (2, 1) and (4, 3)
            [[[2.0, 1.0]], [[0.0, 0.0]]],
        ]
    )
    vis = torch.tensor([[[True], [True]], [[True], [False]]])
    seen = joints_seen(labels, poses, vis)
    assert seen[..., 0].tolist() == [[True, True], [False, False]]  # occluded; outside the view
    # a joint off the image is clamped to the border pixel but stays unseen when not in the view
    far = torch.tensor([[[[40.0, -3.0]]], [[[2.0, 1.0]]]])  # (V=2, P=1, J=1, 2)
    assert joints_seen(labels, far, torch.tensor([[[False]], [[False]]])).sum() == 0


def test_joints_seen_checks_its_shapes():
    with pytest.raises(ValueError, match="disagree"):
        joints_seen(np.zeros((3, 4, 5)), torch.zeros(2, 1, 1, 2), torch.ones(2, 1, 1, dtype=torch.bool))


@pytest.fixture(scope="module")
def crowded():
    kw = dict(rig="panoptic", cameras=CMU0, num_frames=3, seed=4, input_size=(320, 192), scene={"max_people": 5})
    return SyntheticMultiViewDataset(**kw, occlusion_labels=True), SyntheticMultiViewDataset(**kw)


def test_labelled_samples_match_their_label_maps_joint_by_joint(crowded):
    labelled, plain = crowded
    for i in range(len(labelled)):
        s, p = labelled[i], plain[i]
        assert "joints_2d_seen" not in p
        assert torch.equal(s["images"], p["images"])  # rendering the labels changes no image
        seen, vis, uv = s["joints_2d_seen"], s["joints_2d_vis"], s["poses_2d"]
        assert seen.shape == vis.shape and seen.dtype == torch.bool
        _, label_maps, _ = labelled.render(i, labels=True)
        H, W = label_maps.shape[1:]
        for v, q, j in np.ndindex(*vis.shape):  # a loop over every (view, person, joint)
            x, y = (int(np.floor(float(c) + 0.5)) for c in uv[v, q, j])
            want = bool(vis[v, q, j]) and label_maps[v, min(max(y, 0), H - 1), min(max(x, 0), W - 1)] == q + 1
            assert bool(seen[v, q, j]) == want, (i, v, q, j)
    # on crowded frames some joints inside a view are hidden there, and most are not
    all_vis = torch.stack([labelled[i]["joints_2d_vis"].flatten() for i in range(3)])
    all_seen = torch.stack([labelled[i]["joints_2d_seen"].flatten() for i in range(3)])
    hidden = float((all_vis & ~all_seen).sum()) / float(all_vis.sum())
    assert 0.02 < hidden < 0.5, hidden


def test_any_rig_frames_carry_the_labels_and_collate_pads_them():
    ds = AnyRigDataset(num_frames=2, seed=3, views_range=(4, 4), space_range=(3000.0, 6000.0), occlusion_labels=True)
    samples = [ds[0], ds[1]]
    for s in samples:
        assert s["joints_2d_seen"].shape == s["joints_2d_vis"].shape
        assert not bool((s["joints_2d_seen"] & ~s["joints_2d_vis"]).any())
    batch = collate_samples(samples, max_people=7)
    assert batch["joints_2d_seen"].shape[:3] == (2, 4, 7)
    P = samples[0]["joints_2d_seen"].shape[1]
    assert not bool(batch["joints_2d_seen"][0, :, P:].any())  # padded persons are seen nowhere
