"""ShelfDataset / CampusDataset on synthetic exports: equal to the on-the-fly samples, frame ranges, errors."""

import numpy as np
import pytest
import scipy.io
import torch

from mvgformer.data import CampusDataset, DatasetError, ShelfDataset, SyntheticMultiViewDataset
from mvgformer.data.arrangements import ArrangementError
from mvgformer.data.shelf_campus import FRAME_RANGES, frame_list, image_path, image_size_of
from mvgformer.geometry import load_rig

from .conftest import CAMPUS_EXPORT, SHELF_EXPORT, SHELF_FROM_PANOPTIC, copy_export

LAYOUTS = {
    "shelf": (ShelfDataset, SHELF_EXPORT, 4, 5),
    "campus": (CampusDataset, CAMPUS_EXPORT, 3, 3),
}


@pytest.fixture(params=sorted(LAYOUTS))
def layout(request, shelf_export, campus_export):
    root = {"shelf": shelf_export, "campus": campus_export}[request.param]
    return (request.param, root) + LAYOUTS[request.param]


def test_reader_sample_equals_the_on_the_fly_sample(layout):
    name, root, cls, export, actors, views = layout
    size = export["image_size"]
    ds = cls(root, frames=[[0, 3]], input_size=size)
    ref = SyntheticMultiViewDataset(
        name, num_frames=4, seed=export["seed"], input_size=size, scene={"max_people": actors}
    )
    assert len(ds) == 4 and ds.frames == [0, 1, 2, 3] and ds.num_actors == actors
    for i in range(4):
        a, b = ds[i], ref[i]
        valid = b["person_valid"]
        assert torch.equal(a["person_valid"], valid) and a["poses_3d"].shape == (actors, 14, 3)
        for v, cam in enumerate(ref.render_cameras):
            assert torch.allclose(a["K"][v].double(), torch.tensor(cam.K), rtol=1e-6)
            assert tuple(a["image_size"][v].tolist()) == cam.image_size == size
        for key in ("R", "dist"):
            assert torch.allclose(a[key], b[key], rtol=1e-6, atol=1e-6), key
        # a reader carries the published capture space (the packaged rig's), the engine its people's
        published = load_rig(name).space
        assert a["space_center"].tolist() == list(published.center) and a["space_size"].tolist() == list(published.size)
        assert b["space_size"][:2].tolist() != list(published.size[:2])
        # the file stores the camera centre T, t = -R T: equal up to R's orthonormality (~1e-3 mm)
        assert torch.allclose(a["t"], b["t"], atol=1e-2)
        assert torch.allclose(a["affine"] @ a["K"], b["affine"] @ b["K"], rtol=1e-5)
        gt3d, gt2d, vis2d = (
            b["poses_3d"][:, SHELF_FROM_PANOPTIC],
            b["poses_2d"][:, :, SHELF_FROM_PANOPTIC],
            b["joints_2d_vis"][:, :, SHELF_FROM_PANOPTIC],
        )
        assert torch.allclose(a["poses_3d"], gt3d, atol=1e-3)  # absent actors are zero on both sides
        assert torch.equal(a["joints_vis"], valid[:, None].expand(-1, 14))
        assert torch.allclose(a["poses_2d"][:, valid], gt2d[:, valid], atol=1e-2)
        assert (a["poses_2d"][:, ~valid] == 0).all() and not a["joints_2d_vis"][:, ~valid].any()
        assert torch.equal(a["joints_2d_vis"], vis2d)
        assert a["images"].shape == (views, 3, size[1], size[0])
        assert torch.allclose(a["images"], b["images"], atol=1e-5)  # PNG: lossless
        assert int(a["frame_index"]) == i
        assert a["meta"]["dataset"] == name and a["meta"]["frame"] == i and a["meta"]["arrangement"] == name


def test_published_frame_ranges():
    assert frame_list("shelf", "eval") == list(range(300, 601))
    assert frame_list("campus", "eval") == list(range(350, 471)) + list(range(650, 751))
    assert len(frame_list("campus", "eval")) == 222
    assert set(frame_list("shelf", "train")).isdisjoint(frame_list("shelf", "eval"))
    assert FRAME_RANGES["campus"]["train"] == ((0, 349), (471, 649), (751, 1899))
    assert frame_list("shelf", [[5, 7], [1, 1]]) == [5, 6, 7, 1]
    with pytest.raises(ValueError, match="first, last"):
        frame_list("shelf", [[7, 5]])
    with pytest.raises(ValueError, match="'eval', 'train'"):
        frame_list("campus", "test")


def test_training_ranges_are_configurable_and_empty_frames_can_be_dropped(shelf_export, tmp_path):
    root = copy_export(shelf_export, tmp_path)
    data = scipy.io.loadmat(str(root / "actorsGT.mat"))
    for a in range(4):
        data["actor3D"][0, a][1, 0] = np.zeros((1, 0))  # no actor in frame 1
    scipy.io.savemat(str(root / "actorsGT.mat"), {"actor3D": data["actor3D"]})
    assert ShelfDataset(root, frames=[[1, 3]]).frames == [1, 2, 3]
    assert ShelfDataset(root, frames=[[0, 3]], drop_empty=True).frames == [0, 2, 3]
    s = ShelfDataset(root, frames=[[1, 1]], input_size=(129, 97))[0]
    assert not s["person_valid"].any() and s["person_valid"].shape == (4,)


def test_frames_beyond_the_ground_truth_are_dropped_with_a_warning(campus_export):
    with pytest.warns(UserWarning, match="2 requested frames are beyond the 4 frames"):
        assert CampusDataset(campus_export, frames=[[2, 5]]).frames == [2, 3]
    with pytest.warns(UserWarning), pytest.raises(DatasetError, match="no usable frame"):
        CampusDataset(campus_export, frames="eval")  # 350-470: not in a 4-frame export


def test_arrangement_subsetting(shelf_export):
    full = ShelfDataset(shelf_export, frames=[[0, 1]], input_size=(258, 194))[1]
    sub = ShelfDataset(shelf_export, frames=[[0, 1]], input_size=(258, 194), cameras=["3", "1"])[1]
    assert sub["meta"]["camera_names"] == ["3", "1"]
    for key in ("images", "K", "R", "t", "poses_2d", "joints_2d_vis"):
        assert torch.equal(sub[key], full[key][[3, 1]]), key
    named = ShelfDataset(shelf_export, frames=[[0, 1]], cameras="shelf")
    assert named.camera_names == ["0", "1", "2", "3", "4"] and named.arrangement == "shelf"


def test_arrangement_errors(shelf_export, campus_export):
    with pytest.raises(ArrangementError, match=r"\['00_03'.*its cameras are \['0', '1', '2'\]"):
        CampusDataset(campus_export, frames=[[0, 1]], cameras="CMU0")
    with pytest.raises(ArrangementError, match="at least 2"):
        ShelfDataset(shelf_export, frames=[[0, 1]], cameras=["2"])


def test_image_size_is_read_from_the_images(shelf_export):
    path = image_path(shelf_export, "shelf", "0", 0)
    assert path.name == "img_000000.png" and image_size_of(path) == (258, 194)
    assert image_path(shelf_export, "campus", "2", 7).name == "campus4-c2-00007.png"
    ds = ShelfDataset(shelf_export, frames=[[0, 0]], image_size=(1032, 776))
    with pytest.raises(DatasetError, match=r"img_000000\.png: image is 258x194 but its calibration says 1032x776"):
        ds[0]


@pytest.mark.parametrize("content, message", [(b"", "empty"), (b"MATLAB garbage" * 20, "cannot read the .mat")])
def test_empty_or_corrupt_mat_file_is_an_error_naming_it(shelf_export, tmp_path, content, message):
    root = copy_export(shelf_export, tmp_path)
    (root / "actorsGT.mat").write_bytes(content)
    with pytest.raises(DatasetError, match=rf"actorsGT\.mat.*{message}"):
        ShelfDataset(root, frames=[[0, 3]])


def test_mat_file_without_actor3d_is_an_error_naming_it(campus_export, tmp_path):
    root = copy_export(campus_export, tmp_path)
    scipy.io.savemat(str(root / "actorsGT.mat"), {"other": np.zeros(3)})
    with pytest.raises(DatasetError, match=r"actorsGT\.mat: no variable 'actor3D'"):
        CampusDataset(root, frames=[[0, 3]])


def test_missing_image_is_an_error_or_skipped_with_a_warning(campus_export, tmp_path):
    root = copy_export(campus_export, tmp_path)
    image_path(root, "campus", "1", 2).unlink()
    with pytest.raises(FileNotFoundError, match=r"campus4-c1-00002\.png"):
        CampusDataset(root, frames=[[0, 3]])
    with pytest.warns(UserWarning, match="skipped 1 of 4 frames"):
        ds = CampusDataset(root, frames=[[0, 3]], skip_missing=True)
    assert ds.frames == [0, 1, 3] and [int(ds[i]["frame_index"]) for i in range(3)] == [0, 1, 2]


def test_missing_calibration_in_the_root_falls_back_to_the_packaged_rig(shelf_export, tmp_path):
    root = copy_export(shelf_export, tmp_path)
    (root / "calibration_shelf.json").unlink()
    ds = ShelfDataset(root, frames=[[0, 0]], image_size=(1032, 776))
    assert ds.camera_names == ["0", "1", "2", "3", "4"]
    assert abs(ds.cameras[0].K[0, 0] - 1063.51) < 0.1
