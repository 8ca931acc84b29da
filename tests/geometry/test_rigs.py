import numpy as np
import pytest
import torch

from mvgformer.geometry import CalibrationError, in_image, load_calibration, load_rig

EXPECTED = {"panoptic": (31, (1920, 1080)), "shelf": (5, (1032, 776)), "campus": (3, (360, 288))}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_packaged_rigs_load_and_see_their_capture_space(name):
    rig = load_rig(name)
    count, size = EXPECTED[name]
    assert len(rig.cameras) == count
    assert all(c.image_size == size for c in rig.cameras)
    center = torch.tensor([rig.space.center], dtype=torch.float64)
    for cam in rig.cameras:
        uv, depth = cam.project(center)
        assert bool(in_image(uv, depth, torch.tensor(cam.image_size))[0]), cam.name


def test_panoptic_rig_names_and_dome_geometry():
    rig = load_rig("panoptic")
    assert rig.camera_names == [f"00_{i:02d}" for i in range(31)]
    centers = np.stack([c.center().numpy() for c in rig.cameras])
    # a dome: centres 2.3 to 3.6 m from the capture-space centre (mm), all above the floor (z up)
    distance = np.linalg.norm(centers - np.array(rig.space.center), axis=1)
    assert distance.min() > 2300 and distance.max() < 3600
    assert centers[:, 2].min() > 500 and centers[:, 2].max() < 3600


def test_rig_selection_errors_list_available_cameras():
    rig = load_rig("shelf")
    assert [c.name for c in rig.select(["4", "0"])] == ["4", "0"]
    with pytest.raises(ValueError, match=r"rig 'shelf': unknown camera\(s\) \['7'\]"):
        rig.select(["0", "7"])
    with pytest.raises(KeyError, match="packaged rigs"):
        load_rig("h36m")


def test_user_rig_from_file(tmp_path):
    from mvgformer.geometry import write_shelf_campus_calibration

    path = tmp_path / "my_rig.json"
    write_shelf_campus_calibration(load_rig("campus").cameras, path)
    cams = load_calibration(path, image_size=(360, 288))
    assert [c.name for c in cams] == ["0", "1", "2"]
    with pytest.raises(CalibrationError, match="needs image_size"):
        load_calibration(path)
    with pytest.raises(CalibrationError, match="not found"):
        load_calibration(tmp_path / "nope.json")
