import numpy as np
import torch

from mvgformer.model import QueryEmbedding, grid_anchors, mean_pose


def test_grid_matches_the_published_panoptic_grid():
    anchors = grid_anchors(1024, torch.tensor([0.0, -500.0, 800.0]), torch.tensor([8000.0, 8000.0, 2000.0]))
    assert anchors.shape == (1024, 15, 3)
    roots = anchors[:, 2].numpy()  # mid-hip = root, offset (0, 0, 0)
    assert np.allclose(roots[:, 2], 800.0)
    assert np.isclose(roots[:, 0].min(), -4000) and np.isclose(roots[:, 0].max(), 4000)
    assert np.isclose(roots[:, 1].min(), -4500) and np.isclose(roots[:, 1].max(), 3500)
    # query q: x from q // 32, y from q % 32, step 8000 / 31
    q = 33
    assert np.allclose(roots[q, :2], [-4000 + 8000 / 31, -4500 + 8000 / 31], atol=1e-3)
    assert np.allclose(anchors[5, 0].numpy() - roots[5], [-8.072, -32.552, 571.168], atol=1e-3)


def test_grid_for_non_square_query_counts_takes_the_first_rows():
    a = grid_anchors(10, torch.zeros(3), torch.full((3,), 1000.0))
    assert a.shape == (10, 15, 3)  # N = 4 per side, first 10 of 16
    assert np.allclose(a[4, 2, :2].numpy(), [-500 + 1000 / 3, -500])


def test_mean_pose_is_the_published_constant():
    p = mean_pose()
    assert p.shape == (15, 3) and torch.equal(p[2], torch.zeros(3))
    assert torch.allclose(p[14], torch.tensor([177.202, -227.375, -712.763]))


def test_person_embedding_is_joint_plus_instance():
    emb = QueryEmbedding("person", 3, 15, 8)
    pos, tgt = emb()
    assert pos.shape == (45, 8) and tgt.shape == (45, 8)
    full = emb.joint_embedding.weight[4] + emb.instance_embedding.weight[2]
    torch.testing.assert_close(torch.cat([pos[2 * 15 + 4], tgt[2 * 15 + 4]]), full)
    pos_h, _ = QueryEmbedding("human", 3, 15, 8)()
    assert torch.equal(pos_h[0], pos_h[14])


def test_the_grid_fills_any_given_space():
    """For any centre and size (batched), the roots lie in the box, reach its edges on x and y,
    and are evenly spread (hand rule: N = ceil(sqrt(Q)) points per side, step size / (N - 1))."""
    gen = torch.Generator().manual_seed(0)
    centre = torch.cat([torch.rand(6, 2, generator=gen) * 20000 - 10000, torch.full((6, 1), 800.0)], 1)
    size = torch.cat([torch.rand(6, 2, generator=gen) * 9000 + 3000, torch.full((6, 1), 2000.0)], 1)
    roots = grid_anchors(100, centre, size)[:, :, 2]  # (6, Q, 3) mid-hips
    lo, hi = (centre - size / 2)[:, None], (centre + size / 2)[:, None]
    assert bool(((roots[..., :2] >= lo[..., :2] - 1e-2) & (roots[..., :2] <= hi[..., :2] + 1e-2)).all())
    assert torch.allclose(roots[..., :2].amin(1), lo[:, 0, :2], atol=1e-2)
    assert torch.allclose(roots[..., :2].amax(1), hi[:, 0, :2], atol=1e-2)
    assert torch.allclose(roots[..., 2], centre[:, None, 2].expand(-1, 100))
    for b in range(6):
        xs = torch.unique(roots[b, :, 0].round())
        assert len(xs) == 10 and torch.allclose(xs.diff(), size[b, 0] / 9, atol=1.5)
