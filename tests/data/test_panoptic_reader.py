"""PanopticDataset on a synthetic export: equal to the on-the-fly samples, sampling, visibility, errors."""

import json
import warnings

import numpy as np
import pytest
import torch

from mvgformer.data import DatasetError, PanopticDataset, SyntheticMultiViewDataset
from mvgformer.data.arrangements import ArrangementError
from mvgformer.data.images import IMAGENET_STD
from mvgformer.data.panoptic import TRAIN_SEQUENCES, VALIDATION_SEQUENCES

from .conftest import PANOPTIC_EXPORT, copy_export

CMU0 = ["00_03", "00_06", "00_12", "00_13", "00_23"]
SIZE = PANOPTIC_EXPORT["image_size"]


def reader(root, **kw):
    kw = {"sequences": ["synth"], "interval": 1, "cameras": "CMU0", "input_size": SIZE, **kw}
    return PanopticDataset(root, **kw)


def on_the_fly(cameras=CMU0, input_size=SIZE):
    return SyntheticMultiViewDataset(
        "panoptic",
        cameras=cameras,
        num_frames=PANOPTIC_EXPORT["num_frames"],
        seed=PANOPTIC_EXPORT["seed"],
        input_size=input_size,
        scene=PANOPTIC_EXPORT["scene"],
    )


def body_file(root, frame):
    return root / "synth" / "hdPose3d_stage1_coco19" / f"body3DScene_{frame:08d}.json"


def image_file(root, cam, frame):
    return root / "synth" / "hdImgs" / cam / f"{cam}_{frame:08d}.jpg"


def test_reader_sample_equals_the_on_the_fly_sample(panoptic_export):
    ds, ref = reader(panoptic_export), on_the_fly()
    assert len(ds) == 4 and ds.frame_ids() == [("synth", f) for f in range(4)]
    for i in range(len(ds)):
        a, b = ds[i], ref[i]
        n = int(b["person_valid"].sum())
        # cameras: the exported ones (K' = A K at 320x180), same network cameras A K
        for v, cam in enumerate(ref.render_cameras):
            assert torch.allclose(a["K"][v].double(), torch.tensor(cam.K), rtol=1e-6)
            assert tuple(a["image_size"][v].tolist()) == cam.image_size == SIZE
        for key in ("R", "t", "dist"):
            assert torch.allclose(a[key], b[key], rtol=1e-6, atol=1e-4), key
        # a reader carries the published capture space, the engine the space its people move in
        assert a["space_center"].tolist() == [0.0, -500.0, 800.0] and a["space_size"].tolist() == [
            8000.0,
            8000.0,
            2000.0,
        ]
        assert b["space_center"].tolist() == [0.0, 0.0, 800.0] and b["space_size"].tolist() == [3600.0, 3600.0, 2000.0]
        assert torch.allclose(a["affine"] @ a["K"], b["affine"] @ b["K"], rtol=1e-5)
        # ground truth: the export rounds to 1e-4 cm
        assert a["poses_3d"].shape == (n, 15, 3) and bool(a["person_valid"].all())
        assert torch.allclose(a["poses_3d"], b["poses_3d"][:n], atol=2e-3)
        assert torch.equal(a["joints_vis"], b["joints_vis"][:n])
        assert torch.allclose(a["poses_2d"], b["poses_2d"][:, :n], atol=1e-2)
        assert torch.equal(a["joints_2d_vis"], b["joints_2d_vis"][:, :n])
        # images: both at 320x180, only JPEG error (a few grey levels on average)
        assert a["images"].shape == b["images"].shape == (5, 3, 180, 320)
        mean_error = ((a["images"] - b["images"]).abs() * torch.tensor(IMAGENET_STD).view(3, 1, 1) * 255).mean()
        assert mean_error < 4.0
        assert int(a["frame_index"]) == i and a["frame_index"].dtype == torch.int64
        assert a["meta"] == {
            "dataset": "panoptic",
            "sequence": "synth",
            "frame": i,
            "camera_names": CMU0,
            "arrangement": "CMU0",
            "num_persons": n,
        }


def test_resampling_to_another_input_size_keeps_images_and_2d_ground_truth_aligned(panoptic_export):
    ds, ref = reader(panoptic_export, input_size=(160, 96)), on_the_fly(input_size=(160, 96))
    a, b = ds[1], ref[1]
    n = a["poses_3d"].shape[0]
    assert a["images"].shape == (5, 3, 96, 160)
    assert torch.allclose(a["poses_2d"], b["poses_2d"][:, :n], atol=1e-2)
    error = ((a["images"] - b["images"]).abs() * torch.tensor(IMAGENET_STD).view(3, 1, 1) * 255).mean()
    assert error < 8.0  # JPEG + resampling of the 320x180 image vs rendering at 160x96


def test_arrangement_subsetting_gives_the_same_views(panoptic_export):
    full = reader(panoptic_export, cameras=CMU0)[2]
    sub = reader(panoptic_export, cameras="CMU0ex3")[2]
    picked = reader(panoptic_export, cameras=["00_10", "00_03"])[2]
    assert sub["meta"]["camera_names"] == ["00_03", "00_06", "00_12"] and sub["meta"]["arrangement"] == "CMU0ex3"
    for key in ("images", "K", "R", "t", "affine", "poses_2d", "joints_2d_vis"):
        assert torch.equal(sub[key], full[key][:3]), key
    assert torch.equal(picked["images"][1], full["images"][0]) and picked["images"].shape[0] == 2
    assert picked["meta"]["arrangement"] == "custom"
    assert torch.equal(sub["poses_3d"], full["poses_3d"])


def test_arrangement_naming_a_missing_camera_lists_the_cameras_the_dataset_has(panoptic_export):
    with pytest.raises(ArrangementError, match=r"00_30.*its cameras are \['00_03', '00_06', '00_10'"):
        reader(panoptic_export, cameras="CMU2")


def test_an_arrangement_with_fewer_than_two_cameras_is_refused(panoptic_export):
    with pytest.raises(ArrangementError, match="at least 2"):
        reader(panoptic_export, cameras=["00_03"])


def test_sampling_keeps_every_interval_th_file_before_dropping_empty_frames(panoptic_export, tmp_path):
    root = copy_export(panoptic_export, tmp_path)
    assert [f for _, f in reader(root, interval=2).frame_ids()] == [0, 2]
    assert [f for _, f in reader(root, interval=3).frame_ids()] == [0, 3]
    path = body_file(root, 0)
    data = json.loads(path.read_text())
    data["bodies"] = []
    path.write_text(json.dumps(data))
    # frame 0 is sampled then dropped; frame 1 does not move into its place
    assert [f for _, f in reader(root, interval=2).frame_ids()] == [2]


def test_visibility_is_score_above_threshold_and_persons_without_root_are_dropped(panoptic_export, tmp_path):
    root = copy_export(panoptic_export, tmp_path)
    path = body_file(root, 1)
    data = json.loads(path.read_text())
    n = len(data["bodies"])
    assert n >= 2
    first = np.array(data["bodies"][0]["joints19"]).reshape(19, 4)
    first[4, 3], first[5, 3], first[6, 3] = 0.1, 0.11, 0.0  # l-elbow at the threshold: not visible
    data["bodies"][0]["joints19"] = first.ravel().tolist()
    second = np.array(data["bodies"][1]["joints19"]).reshape(19, 4)
    second[2, 3] = 0.05  # mid-hip (root) not visible: person dropped
    data["bodies"][1]["joints19"] = second.ravel().tolist()
    path.write_text(json.dumps(data))
    s = reader(root)[1]
    assert s["poses_3d"].shape[0] == n - 1
    assert s["joints_vis"][0, 4:7].tolist() == [False, True, False]
    assert not s["joints_2d_vis"][:, 0, 4].any()
    expected = first[:15, :3] @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]) * 10  # (x, z, -y) mm
    assert np.allclose(s["poses_3d"][0].numpy(), expected, atol=1e-3)


def test_image_resolution_comes_from_the_calibration_file(panoptic_export, tmp_path):
    root = copy_export(panoptic_export, tmp_path)
    calib = root / "synth" / "calibration_synth.json"
    data = json.loads(calib.read_text())
    data["cameras"][0]["resolution"] = [640, 360]
    calib.write_text(json.dumps(data))
    with pytest.raises(DatasetError, match=r"00_03_00000000\.jpg: image is 320x180 but its calibration says 640x360"):
        reader(root)[0]


def test_missing_image_is_an_error_naming_the_file(panoptic_export, tmp_path):
    root = copy_export(panoptic_export, tmp_path)
    image_file(root, "00_12", 2).unlink()
    with pytest.raises(FileNotFoundError, match=r"00_12_00000002\.jpg.*skip_missing"):
        reader(root)


def test_missing_image_with_skip_missing_skips_the_frame_with_a_counting_warning(panoptic_export, tmp_path):
    root = copy_export(panoptic_export, tmp_path)
    image_file(root, "00_12", 2).unlink()
    image_file(root, "00_03", 3).unlink()
    with pytest.warns(UserWarning, match=r"skipped 2 of 4 frames"):
        ds = reader(root, skip_missing=True)
    assert [f for _, f in ds.frame_ids()] == [0, 1] and ds.skipped == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(reader(root, cameras=["00_06", "00_13"], skip_missing=True)) == 4  # those views are complete


def test_image_deleted_after_indexing_is_an_error_naming_the_file(panoptic_export, tmp_path):
    root = copy_export(panoptic_export, tmp_path)
    ds = reader(root)
    image_file(root, "00_23", 1).unlink()
    with pytest.raises(FileNotFoundError, match=r"00_23_00000001\.jpg"):
        ds[1]


@pytest.mark.parametrize(
    "content, message",
    [("", "empty"), ('{"bodies": [', "not valid JSON"), ('{"bodies": [{"joints19": [1, 2]}]}', "19 x 4")],
)
def test_empty_or_corrupt_annotation_file_is_an_error_naming_it(panoptic_export, tmp_path, content, message):
    root = copy_export(panoptic_export, tmp_path)
    body_file(root, 2).write_text(content)
    with pytest.raises(DatasetError, match=rf"body3DScene_00000002\.json.*{message}"):
        reader(root)


def test_corrupt_calibration_is_an_error_naming_it(panoptic_export, tmp_path):
    root = copy_export(panoptic_export, tmp_path)
    (root / "synth" / "calibration_synth.json").write_text("")
    with pytest.raises(ValueError, match=r"calibration_synth\.json.*empty"):
        reader(root)


def test_the_configs_use_the_readers_published_sequence_lists():
    """The published lists are written once, in the reader; the configs take them through a resolver."""
    from omegaconf import OmegaConf

    import mvgformer.tasks.config_tools  # noqa: F401  (the resolvers)
    from mvgformer.tasks.locations import conf_dir

    data = OmegaConf.load(conf_dir() / "data" / "panoptic.yaml")
    sources = OmegaConf.load(conf_dir() / "sources" / "default.yaml")
    assert tuple(data.train.sequences) == TRAIN_SEQUENCES and len(TRAIN_SEQUENCES) == 9
    assert tuple(data.eval_sets.CMU0.sequences) == VALIDATION_SEQUENCES
    assert tuple(sources.real.panoptic.sequences) == VALIDATION_SEQUENCES
    import inspect

    assert inspect.signature(PanopticDataset).parameters["sequences"].default == VALIDATION_SEQUENCES


def test_augmentation_is_off_by_default_and_keeps_the_2d_ground_truth_on_the_affine(panoptic_export):
    from mvgformer.data import affine_points
    from mvgformer.geometry import project_points

    plain = reader(panoptic_export)
    assert plain.augment is None and reader(panoptic_export, augment={"scale": 0.0}).augment is None
    ds = reader(panoptic_export, augment={"scale": 0.2, "shift": 0.1, "brightness": 0.1, "contrast": 0.1})
    a, b = ds[0], plain[0]
    assert not torch.allclose(a["affine"], b["affine"])
    assert torch.equal(a["K"], b["K"]) and torch.equal(a["poses_3d"], b["poses_3d"])
    uv, _ = project_points(
        a["poses_3d"].double().reshape(1, -1, 3), a["K"].double(), a["R"].double(), a["t"].double(), a["dist"].double()
    )
    expected = affine_points(uv, a["affine"].double()).view(a["poses_2d"].shape)
    assert torch.allclose(a["poses_2d"].double(), expected, atol=1e-2)
    assert torch.equal(a["joints_2d_vis"], b["joints_2d_vis"])  # visibility is about the original image
    with pytest.raises(ValueError, match="unknown option"):
        reader(panoptic_export, augment={"rotate": 10})
