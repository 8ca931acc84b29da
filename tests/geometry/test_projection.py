import numpy as np
import pytest
import torch

from mvgformer.geometry import in_image, project_points

from .conftest import cv2_project, random_cameras, random_points


@pytest.mark.parametrize("distortion", [0.0, 1.0])
def test_projection_equals_opencv_project_points(rng, distortion):
    K, R, t, d = random_cameras(rng, 6, distortion)
    X = random_points(rng, 200)
    uv, depth = project_points(
        torch.from_numpy(X)[None].expand(6, -1, -1), *(torch.from_numpy(a) for a in (K, R, t, d))
    )
    for v in range(6):
        ref = cv2_project(X, K[v], R[v], t[v], d[v])
        np.testing.assert_allclose(uv[v].numpy(), ref, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(depth[v].numpy(), (X @ R[v].T + t[v])[:, 2], rtol=1e-12)


def test_projection_without_distortion_is_pinhole(rng):
    K, R, t, _ = random_cameras(rng, 1)
    X = random_points(rng, 10)
    uv, _ = project_points(torch.from_numpy(X), *(torch.from_numpy(a[0]) for a in (K, R, t)), None)
    h = (K[0] @ (X @ R[0].T + t[0]).T).T
    np.testing.assert_allclose(uv.numpy(), h[:, :2] / h[:, 2:], rtol=1e-12)


def test_projection_float32_close_to_float64(rng):
    K, R, t, d = random_cameras(rng, 3, 1.0)
    X = torch.from_numpy(random_points(rng, 50))
    args = [torch.from_numpy(a) for a in (K, R, t, d)]
    uv64, _ = project_points(X.expand(3, -1, -1), *args)
    uv32, _ = project_points(X.float().expand(3, -1, -1), *(a.float() for a in args))
    assert uv32.dtype == torch.float32
    assert (uv32.double() - uv64).abs().max() < 1e-2


def test_points_behind_camera_have_non_positive_depth_and_finite_uv(rng):
    K, R, t, d = random_cameras(rng, 1, 1.0)
    center = -R[0].T @ t[0]
    axis = R[0][2]
    behind = center[None] - axis[None] * np.array([[1.0], [500.0], [1e-9]])  # the last is at the centre
    on_plane = center[None] + R[0][0][None] * 100.0  # z = 0 exactly
    X = torch.from_numpy(np.concatenate([behind, on_plane]))
    for dtype in (torch.float32, torch.float64):
        uv, depth = project_points(X.to(dtype), *(torch.from_numpy(a[0]).to(dtype) for a in (K, R, t, d)))
        assert torch.isfinite(uv).all()
        assert (depth <= 1e-3).all()
        mask = in_image(uv, depth, torch.tensor([1920, 1080]))
        assert not mask.any()


def test_projection_is_differentiable(rng):
    K, R, t, d = random_cameras(rng, 2, 1.0)
    X = torch.from_numpy(random_points(rng, 4)).requires_grad_(True)
    args = [torch.from_numpy(a) for a in (K, R, t, d)]
    assert torch.autograd.gradcheck(lambda x: project_points(x.expand(2, -1, -1), *args)[0], (X,))


def test_projection_rejects_bad_shapes():
    with pytest.raises(ValueError, match="R"):
        project_points(torch.zeros(4, 3), torch.eye(3), torch.eye(2), torch.zeros(3))
    with pytest.raises(ValueError, match="dist"):
        project_points(torch.zeros(4, 3), torch.eye(3), torch.eye(3), torch.zeros(3), torch.zeros(4))
