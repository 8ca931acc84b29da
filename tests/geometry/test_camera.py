import numpy as np
import pytest
import torch

from mvgformer.geometry import Camera, CameraError, project_points, select_cameras, stack_cameras

from .conftest import random_cameras


def _camera(rng, **over):
    K, R, t, d = random_cameras(rng, 1, 1.0)
    args = dict(name="c0", K=K[0], R=R[0], t=t[0], dist=d[0], width=1920, height=1080)
    args.update(over)
    return Camera(**args)


def test_projection_matrix_and_center_match_hand_computation(rng):
    cam = _camera(rng)
    P = cam.projection_matrix()
    np.testing.assert_allclose(P.numpy(), cam.K @ np.hstack([cam.R, cam.t[:, None]]))
    C = cam.center().numpy()
    np.testing.assert_allclose(cam.R @ C + cam.t, np.zeros(3), atol=1e-9)
    np.testing.assert_allclose(P.numpy() @ np.append(C, 1.0), np.zeros(3), atol=1e-6)


def test_stack_cameras_gives_batched_tensors(rng):
    cams = [_camera(rng, name=str(i)) for i in range(4)]
    s = stack_cameras(cams, torch.float32)
    assert s["K"].shape == (4, 3, 3) and s["R"].shape == (4, 3, 3) and s["t"].shape == (4, 3)
    assert s["dist"].shape == (4, 5) and s["image_size"].shape == (4, 2) and s["P"].shape == (4, 3, 4)
    assert s["K"].dtype == torch.float32
    X = torch.randn(4, 10, 3, dtype=torch.float64) * 500 + torch.tensor([0, 0, 900.0], dtype=torch.float64)
    uv, _ = project_points(X.float(), s["K"], s["R"], s["t"], s["dist"])
    for i, c in enumerate(cams):
        torch.testing.assert_close(uv[i].double(), c.project(X[i])[0], rtol=1e-4, atol=1e-2)


def test_select_cameras_orders_by_name_and_lists_available_on_error(rng):
    cams = [_camera(rng, name=n) for n in ("a", "b", "c")]
    assert [c.name for c in select_cameras(cams, ["c", "a"])] == ["c", "a"]
    with pytest.raises(CameraError, match=r"unknown camera\(s\) \['z'\].*available: \['a', 'b', 'c'\]"):
        select_cameras(cams, ["a", "z"])


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("K", np.eye(2), "field 'K' must have shape"),
        ("K", np.diag([-100.0, 100.0, 1.0]), "non-positive focal"),
        ("K", np.array([[100.0, 0, 1], [0, 100, 1], [0, 0, 2]]), "last row"),
        ("R", np.diag([1.0, 1.0, 1.1]), "not orthonormal"),
        ("R", np.diag([1.0, 1.0, -1.0]), "det 1"),
        ("t", np.array([0.0, np.nan, 1.0]), "non-finite"),
        ("dist", np.zeros(4), "field 'dist' must have shape"),
        ("width", 0, "image size"),
    ],
)
def test_invalid_camera_raises_clear_error(rng, field, value, message):
    with pytest.raises(CameraError, match=message) as info:
        _camera(rng, **{field: value})
    assert "camera 'c0'" in str(info.value)


def test_camera_arrays_are_read_only(rng):
    cam = _camera(rng)
    with pytest.raises(ValueError):
        cam.K[0, 0] = 1.0
