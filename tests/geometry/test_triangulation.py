import cv2
import numpy as np
import pytest
import torch

from mvgformer.geometry import triangulate

from .conftest import random_cameras, random_points


def _projections(rng, V, N, noise=0.0):
    K, R, t, _ = random_cameras(rng, V)
    P = np.einsum("vij,vjk->vik", K, np.concatenate([R, t[:, :, None]], axis=2))  # (V, 3, 4)
    X = random_points(rng, N)
    h = np.einsum("vij,nj->vni", P, np.concatenate([X, np.ones((N, 1))], axis=1))
    uv = h[..., :2] / h[..., 2:] + rng.normal(scale=noise, size=(V, N, 2))
    return torch.from_numpy(uv), torch.from_numpy(P), X


@pytest.mark.parametrize("V", range(2, 11))
def test_triangulation_recovers_points_from_noise_free_views(rng, V):
    uv, P, X = _projections(rng, V, 50)
    X_hat, valid = triangulate(uv, P)
    assert valid.all()
    np.testing.assert_allclose(X_hat.numpy(), X, atol=1e-6)
    X32, valid32 = triangulate(uv.float(), P.float())
    assert valid32.all() and X32.dtype == torch.float32
    assert np.abs(X32.double().numpy() - X).max() < 0.5  # mm


def test_triangulation_equals_opencv_for_two_views(rng):
    uv, P, _ = _projections(rng, 2, 40, noise=2.0)
    ref = cv2.triangulatePoints(P[0].numpy(), P[1].numpy(), uv[0].numpy().T, uv[1].numpy().T)
    ref = (ref[:3] / ref[3]).T
    plain, valid = triangulate(uv, P, normalize=False)
    assert valid.all()
    np.testing.assert_allclose(plain.numpy(), ref, rtol=1e-6, atol=1e-6)
    # normalised DLT weighs the two views differently, but stays within noise of OpenCV
    normed, _ = triangulate(uv, P)
    assert np.abs(normed.numpy() - ref).max() < 50.0


def test_zero_weight_view_has_no_influence(rng):
    uv, P, X = _projections(rng, 5, 30, noise=0.5)
    w = torch.ones(5, 30, dtype=torch.float64)
    w[2] = 0
    bad_uv = uv.clone()
    bad_uv[2] = torch.from_numpy(rng.uniform(-5000, 5000, size=(30, 2)))
    bad_P = P.clone()
    bad_P[2] = P[2] @ torch.diag(torch.tensor([1.0, -1.0, 3.0, 1.0], dtype=torch.float64)) + 7.0
    X_ref, _ = triangulate(uv[[0, 1, 3, 4]], P[[0, 1, 3, 4]])
    X_w, valid = triangulate(bad_uv, bad_P, w)
    assert valid.all()
    torch.testing.assert_close(X_w, X_ref, rtol=1e-10, atol=1e-8)
    assert np.abs(X_w.numpy() - X).max() < 20.0
    # the wrong view's 2D points get exactly zero gradient
    bad_uv.requires_grad_(True)
    triangulate(bad_uv, P, w)[0].sum().backward()
    assert (bad_uv.grad[2] == 0).all() and bad_uv.grad[0].abs().sum() > 0


def test_weights_pull_towards_confident_views(rng):
    uv, P, X = _projections(rng, 4, 20)
    noisy = uv.clone()
    noisy[0] += 40.0
    w_uniform = torch.ones(4, 20, dtype=torch.float64)
    w_low = w_uniform.clone()
    w_low[0] = 0.05
    err_uniform = np.abs(triangulate(noisy, P, w_uniform)[0].numpy() - X).mean()
    err_low = np.abs(triangulate(noisy, P, w_low)[0].numpy() - X).mean()
    assert err_low < 0.2 * err_uniform


def test_batched_equals_one_at_a_time(rng):
    uvs, Ps = [], []
    for _ in range(3):
        uv, P, _ = _projections(rng, 4, 7, noise=1.0)
        uvs.append(uv)
        Ps.append(P)
    uv_b, P_b = torch.stack(uvs), torch.stack(Ps)  # (3, 4, 7, 2), (3, 4, 3, 4)
    w = torch.rand(3, 4, 7, dtype=torch.float64) + 0.1
    X_b, _ = triangulate(uv_b, P_b, w)
    for i in range(3):
        torch.testing.assert_close(X_b[i], triangulate(uvs[i], Ps[i], w[i])[0])


def test_triangulation_gradcheck(rng):
    uv, P, _ = _projections(rng, 3, 4, noise=1.0)
    w = torch.rand(3, 4, dtype=torch.float64) + 0.5
    uv.requires_grad_(True)
    w.requires_grad_(True)
    P.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a, b, c: triangulate(a, b, c)[0], (uv, P, w))


def test_degenerate_inputs_are_invalid_without_nan(rng):
    uv, P, _ = _projections(rng, 3, 4)
    w = torch.ones(3, 4, dtype=torch.float64)
    w[:, 0] = 0  # point 0: no view
    w[1:, 1] = 0  # point 1: one view
    uv = uv.clone().requires_grad_(True)
    X, valid = triangulate(uv, P, w)
    assert valid.tolist() == [False, False, True, True]
    assert (X[:2] == 0).all()
    X.sum().backward()
    assert torch.isfinite(uv.grad).all()
    # a single view given twice: parallel (identical) rays
    uv1, P1, _ = _projections(rng, 1, 5)
    uv2 = torch.cat([uv1, uv1]).requires_grad_(True)
    X, valid = triangulate(uv2, torch.cat([P1, P1]))
    assert not valid.any() and torch.isfinite(X).all()
    X.sum().backward()
    assert torch.isfinite(uv2.grad).all()
    # all weights zero
    X, valid = triangulate(uv.detach(), P, torch.zeros(3, 4, dtype=torch.float64))
    assert not valid.any() and (X == 0).all()


def test_points_behind_the_cameras_are_triangulated_consistently(rng):
    # DLT is projective: a point behind every camera still satisfies the equations exactly.
    K, R, t, _ = random_cameras(rng, 3)
    P = torch.from_numpy(np.einsum("vij,vjk->vik", K, np.concatenate([R, t[:, :, None]], axis=2)))
    centers = np.einsum("vji,vj->vi", R, -t)
    X = centers[0] - 1500.0 * R[0][2]  # 1.5 m behind camera 0
    h = np.einsum("vij,j->vi", P.numpy(), np.append(X, 1.0))
    assert (h[:, 2] < 0).any()
    uv = torch.from_numpy(h[:, None, :2] / h[:, None, 2:])
    X_hat, valid = triangulate(uv, P)
    assert valid.all() and np.allclose(X_hat[0].numpy(), X, atol=1e-5)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="P"):
        triangulate(torch.zeros(3, 4, 2), torch.zeros(2, 3, 4))
    with pytest.raises(ValueError, match="weights"):
        triangulate(torch.zeros(3, 4, 2), torch.zeros(3, 3, 4), torch.ones(3, 5))
    with pytest.raises(ValueError, match="non-negative"):
        triangulate(torch.zeros(3, 4, 2), torch.zeros(3, 3, 4), -torch.ones(3, 4))
