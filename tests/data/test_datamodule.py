"""MultiViewDataModule and collate: the conf/data configs, named evaluation sets, person padding."""

import warnings

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from mvgformer.data import (
    ArrangementError,
    MultiViewDataModule,
    PanopticDataset,
    SyntheticMultiViewDataset,
    collate_samples,
)
from mvgformer.data.arrangements import conf_dir
from mvgformer.data.panoptic import TRAIN_SEQUENCES, VALIDATION_SEQUENCES

from .conftest import copy_export

SYNTH = {
    "_target_": "mvgformer.data.SyntheticMultiViewDataset",
    "rig": "panoptic",
    "num_frames": 3,
    "input_size": [64, 36],
    "scene": {"max_people": 3},
}


def compose_data(name, *overrides):
    from mvgformer.tasks.config_tools import register_config_store

    register_config_store()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose(overrides=[f"+data={name}", *overrides]).data


def fake_sample(persons, views=2, joints=15):
    return {
        "images": torch.zeros(views, 3, 4, 4),
        "poses_3d": torch.ones(persons, joints, 3),
        "joints_vis": torch.ones(persons, joints, dtype=torch.bool),
        "person_valid": torch.ones(persons, dtype=torch.bool),
        "poses_2d": torch.ones(views, persons, joints, 2),
        "joints_2d_vis": torch.ones(views, persons, joints, dtype=torch.bool),
        "frame_index": torch.tensor(persons),
        "meta": {"frame": persons},
    }


# ----------------------------------------------------------------------------- collate
def test_collate_pads_persons_to_the_largest_in_the_batch():
    batch = collate_samples([fake_sample(1), fake_sample(3)])
    assert batch["poses_3d"].shape == (2, 3, 15, 3) and batch["poses_2d"].shape == (2, 2, 3, 15, 2)
    assert batch["person_valid"].tolist() == [[True, False, False], [True, True, True]]
    assert (batch["poses_3d"][0, 1:] == 0).all() and (batch["poses_2d"][0, :, 1:] == 0).all()
    assert not batch["joints_vis"][0, 1:].any() and not batch["joints_2d_vis"][0, :, 1:].any()
    assert batch["images"].shape == (2, 2, 3, 4, 4) and batch["frame_index"].tolist() == [1, 3]
    assert batch["meta"] == [{"frame": 1}, {"frame": 3}]


def test_collate_pads_to_a_fixed_number_of_people_and_refuses_more():
    batch = collate_samples([fake_sample(2, joints=14), fake_sample(1, joints=14)], max_people=4)
    assert batch["poses_3d"].shape == (2, 4, 14, 3) and batch["person_valid"].sum().item() == 3
    with pytest.raises(ValueError, match="more than max_people=2"):
        collate_samples([fake_sample(3)], max_people=2)


# ----------------------------------------------------------------------------- synthetic
def test_synthetic_config_builds_a_datamodule_with_named_eval_sets():
    cfg = compose_data(
        "synthetic",
        "data.train.num_frames=4",
        "data.eval_sets.CMU0.num_frames=2",
        "data.shared.input_size=[64,36]",
        "data.batch_size=2",
        "+data.eval_sets.CMU3={_target_: mvgformer.data.SyntheticMultiViewDataset, cameras: CMU3, "
        "num_frames: 3, seed: 7}",
    )
    dm = instantiate(cfg)
    assert isinstance(dm, MultiViewDataModule) and dm.eval_set_names == ["CMU0", "CMU3"]
    assert dm.num_workers == (0 if not torch.cuda.is_available() else dm.num_workers)
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    assert batch["images"].shape == (2, 5, 3, 36, 64) and batch["frame_index"].dtype == torch.int64
    # the space its people move in: the 3 x 3 m people area of the dome grown by 0.3 m, 2 m high
    assert batch["space_center"].shape == (2, 3) and torch.equal(
        batch["space_size"][0], torch.tensor([3600.0, 3600.0, 2000.0])
    )
    assert [m["arrangement"] for m in batch["meta"]] == ["CMU0", "CMU0"]
    loaders = dm.val_dataloader()
    assert [len(loader.dataset) for loader in loaders] == [2, 3]
    cmu3 = next(iter(loaders[1]))
    assert cmu3["images"].shape[1] == 4 and cmu3["meta"][0]["arrangement"] == "CMU3"
    assert cmu3["meta"][0]["camera_names"] == ["00_10", "00_12", "00_16", "00_18"]
    assert len(dm.test_dataloader()) == 2


def test_synthetic_sample_carries_the_capture_space_and_frame_index():
    # Campus: people on the lawn x 0..4 m, y 3..7 m -> grown by 0.3 m, centred 0.8 m above the floor
    s = SyntheticMultiViewDataset("campus", num_frames=3, seed=0, input_size=(64, 48))[2]
    assert s["space_center"].dtype == torch.float32 and s["space_center"].tolist() == [2000.0, 5000.0, 800.0]
    assert s["space_size"].tolist() == [4600.0, 4600.0, 2000.0]
    # an explicit space is the sample's space
    space = {"center": [1.0, 2.0, 900.0], "size": [5000.0, 6000.0, 2000.0]}
    t = SyntheticMultiViewDataset("campus", num_frames=3, seed=0, input_size=(64, 48), space=space)[0]
    assert t["space_center"].tolist() == [1.0, 2.0, 900.0] and t["space_size"].tolist() == [5000.0, 6000.0, 2000.0]
    assert s["frame_index"].dtype == torch.int64 and s["frame_index"].shape == () and int(s["frame_index"]) == 2


def test_datasets_are_built_lazily_and_eval_only_setup_leaves_train_alone():
    bad_train = {**SYNTH, "cameras": "CMU9"}  # would fail when built
    dm = MultiViewDataModule(train=bad_train, eval_sets={"a": {**SYNTH, "cameras": "CMU0", "seed": 1}})
    dm.setup("validate")
    assert dm.train_set is None and len(dm.val_dataloader()) == 1
    with pytest.raises(ArrangementError, match="unknown camera arrangement 'CMU9'"):
        dm.setup("fit")


def test_datamodule_accepts_ready_datasets_and_refuses_bad_arrangements():
    ds = SyntheticMultiViewDataset("panoptic", cameras=["00_03", "00_06"], num_frames=2, input_size=(32, 18))
    dm = MultiViewDataModule(train=ds, eval_sets={"x": ds}, num_workers=0)
    dm.setup()
    assert dm.train_set is ds and next(iter(dm.train_dataloader()))["images"].shape[1] == 2
    one = MultiViewDataModule(eval_sets={"one": {**SYNTH, "cameras": ["00_03"]}})
    with pytest.raises(ArrangementError, match="at least 2"):
        one.setup("validate")
    with pytest.raises(ValueError, match="without '/'"):
        MultiViewDataModule(eval_sets={"a/b": SYNTH})


# ----------------------------------------------------------------------------- readers
def test_panoptic_config_holds_the_published_protocol():
    cfg = compose_data("panoptic")
    assert list(cfg.train.sequences) == list(TRAIN_SEQUENCES) and cfg.train.interval == 3
    assert list(cfg.eval_sets.CMU0.sequences) == list(VALIDATION_SEQUENCES) and cfg.eval_sets.CMU0.interval == 12
    assert cfg.train.cameras == "CMU0" and list(cfg.shared.input_size) == [960, 512]
    assert cfg.shared.root == "data/panoptic"  # without a paths config


def test_panoptic_config_on_an_export(panoptic_export):
    cfg = compose_data(
        "panoptic",
        f"data.shared.root={panoptic_export}",
        "data.shared.input_size=[80,45]",
        "data.train.sequences=[synth]",
        "data.train.interval=1",
        "data.eval_sets.CMU0.sequences=[synth]",
        "data.eval_sets.CMU0.interval=2",
        "data.eval_sets.CMU0.cameras=CMU0ex3",
        "data.batch_size=4",
        "+data.shuffle=false",
    )
    dm = instantiate(cfg)
    dm.setup("fit")
    assert isinstance(dm.train_set, PanopticDataset) and len(dm.train_set) == 4
    batch = next(iter(dm.train_dataloader()))
    counts = [m["num_persons"] for m in batch["meta"]]
    assert batch["poses_3d"].shape[:2] == (4, max(counts)) and batch["person_valid"].sum(1).tolist() == counts
    assert batch["frame_index"].tolist() == [0, 1, 2, 3]
    val = dm.val_dataloader()[0].dataset
    assert val.camera_names == ["00_03", "00_06", "00_12"] and val.arrangement == "CMU0ex3" and len(val) == 2


def test_skip_missing_reaches_the_readers(panoptic_export, tmp_path):
    root = copy_export(panoptic_export, tmp_path)
    (root / "synth" / "hdImgs" / "00_06" / "00_06_00000001.jpg").unlink()
    overrides = [
        f"data.shared.root={root}",
        "data.train=null",
        "data.eval_sets.CMU0.sequences=[synth]",
        "data.eval_sets.CMU0.interval=1",
        "data.shared.input_size=[80,45]",
    ]
    with pytest.raises(FileNotFoundError, match=r"00_06_00000001\.jpg"):
        instantiate(compose_data("panoptic", *overrides)).setup("validate")
    dm = instantiate(compose_data("panoptic", *overrides, "data.skip_missing=true"))
    with pytest.warns(UserWarning, match="skipped 1 of 4 frames"):
        dm.setup("validate")
    assert len(dm.eval_datasets["CMU0"]) == 3


@pytest.mark.parametrize("name, actors, views", [("shelf", 4, 5), ("campus", 3, 3)])
def test_shelf_and_campus_configs_on_exports(name, actors, views, shelf_export, campus_export):
    root = {"shelf": shelf_export, "campus": campus_export}[name]
    cfg = compose_data(
        name,
        f"data.shared.root={root}",
        "data.shared.input_size=[96,72]",
        "data.train.frames=[[0,1]]",
        f"data.eval_sets.{name}.frames=[[2,3]]",
        "data.eval_batch_size=2",
    )
    dm = instantiate(cfg)
    assert dm.eval_set_names == [name]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dm.setup("fit")
    batch = next(iter(dm.val_dataloader()[0]))
    assert batch["poses_3d"].shape == (2, actors, 14, 3) and batch["images"].shape == (2, views, 3, 72, 96)
    assert [m["frame"] for m in batch["meta"]] == [2, 3] and batch["meta"][0]["arrangement"] == name
    assert len(dm.train_set) == 2


def test_shelf_and_campus_configs_default_to_the_published_frames():
    shelf, campus = compose_data("shelf"), compose_data("campus")
    assert shelf.eval_sets.shelf.frames == "eval" and campus.eval_sets.campus.frames == "eval"
    assert shelf.train.frames == "train" and list(shelf.shared.input_size) == [800, 608]
    assert list(campus.shared.input_size) == [1000, 800] and shelf.eval_sets.shelf._target_.endswith("ShelfDataset")
