"""Every config composes, and what it describes instantiates (data, model, trainer, callbacks, loggers)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from hydra.utils import instantiate

from mvgformer.lit import MVGFormerModule
from mvgformer.tasks.config_tools import instantiate_group
from mvgformer.tasks.locations import conf_dir

from .conftest import compose_cfg

CONF = conf_dir()


def _names(group: str):
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def _has(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # a parent package (e.g. hydra_plugins) is missing
        return False


def _leaves(node, prefix=""):
    """(dotted key, value) of every leaf of a plain config tree."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, f"{prefix}{k}.")
    else:
        yield prefix[:-1], node


def _assert_file_applied(cfg, group: str, option: str, skip=()):
    """Every leaf written in conf/<group>/<option>.yaml (the file is the reference) is what the
    composed config holds, at the file's package (the group, or the root for _global_ files)."""
    from omegaconf import OmegaConf

    path = CONF / group / f"{option}.yaml"
    text = path.read_text()
    values = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    values.pop("defaults", None)
    package = "" if "@package _global_" in text else f"{group}."
    checked = 0
    for key, value in _leaves(values):
        if isinstance(value, str) and "${" in value or f"{package}{key}" in skip:
            continue
        got = (
            OmegaConf.to_container(OmegaConf.select(cfg, f"{package}{key}", throw_on_missing=False), resolve=True)
            if OmegaConf.is_config(OmegaConf.select(cfg, f"{package}{key}"))
            else OmegaConf.select(cfg, f"{package}{key}")
        )
        assert got == value, (f"{path.name}: {package}{key}", got, value)
        checked += 1
    return checked


def _instantiate_train_parts(cfg):
    datamodule = instantiate(cfg.data)
    assert cfg.val_set in datamodule.eval_set_names
    model = instantiate(cfg.model, eval_sets=datamodule.eval_set_names)
    assert isinstance(model, MVGFormerModule)
    callbacks = instantiate_group(cfg.callbacks, "callbacks")
    loggers = instantiate_group(cfg.logger, "logger")
    return datamodule, model, callbacks, loggers


def test_the_default_train_config_is_the_cpu_main_job(tmp_path):
    cfg = compose_cfg("train", [], tmp_path / "run")
    assert cfg.trainer.accelerator == "cpu" and cfg.trainer.devices == 2  # 2 CPU processes (gloo)
    assert cfg.trainer.strategy.process_group_backend == "gloo"
    assert cfg.data.train._target_.endswith("SyntheticMultiViewDataset") and cfg.data.train.cameras == "CMU0"
    assert cfg.val_set == "CMU0" and cfg.monitor == "val/CMU0/mpjpe" and cfg.optimized_metric == "val/CMU0/mpjpe"
    assert cfg.callbacks.model_checkpoint.monitor == "val/CMU0/mpjpe" and cfg.callbacks.model_checkpoint.mode == "min"
    assert cfg.pretrain.packaged and not cfg.pretrain.weights and cfg.model.net.backbone.frozen  # the packaged backbone
    datamodule, model, callbacks, loggers = _instantiate_train_parts(cfg)
    trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=loggers)
    assert trainer.max_epochs == cfg.trainer.max_epochs
    assert {type(c).__name__ for c in callbacks} >= {"ModelCheckpoint", "TQDMProgressBar"}
    assert "CSVLogger" in {type(l).__name__ for l in loggers}


def test_the_checkpoint_mode_and_sweep_direction_follow_the_monitored_metric(tmp_path):
    paper = compose_cfg("train", ["experiment=paper", "trainer=cpu"], tmp_path / "run")
    assert (paper.monitor, paper.callbacks.model_checkpoint.mode) == ("val/CMU0/ap25", "max")  # published
    for metric, mode in (("map", "max"), ("ap100", "max"), ("recall500", "max"), ("mpjpe", "min")):
        cfg = compose_cfg("train", [f"monitor_metric={metric}"], tmp_path / "run")
        assert cfg.monitor == f"val/CMU0/{metric}" and cfg.callbacks.model_checkpoint.mode == mode, metric
    cfg = compose_cfg("train", ["hydra/sweeper=optuna_ap"], tmp_path / "run")
    assert cfg.hydra.sweeper.direction == "minimize"


@pytest.mark.parametrize("experiment", _names("experiment"))
def test_every_experiment_composes_and_instantiates(tmp_path, experiment):
    cfg = compose_cfg("train", [f"experiment={experiment}", "trainer=cpu"], tmp_path / "run")
    assert _assert_file_applied(cfg, "experiment", experiment) >= 1
    datamodule, model, _, _ = _instantiate_train_parts(cfg)
    if experiment == "paper":
        net = cfg.model.net
        assert (
            net.num_queries,
            net.num_layers,
            net.backbone.depth,
            net.n_heads,
            net.n_points,
            len(net.feature_levels),
        ) == (1024, 4, 50, 8, 8, 3)
        assert list(cfg.data.shared.input_size) == [960, 512] and cfg.trainer.max_epochs == 40
        assert model.net.Q == 1024


@pytest.mark.parametrize(
    "group, option",
    [
        (g, o)
        for g in ("model", "trainer", "callbacks", "logger", "pretrain", "debug", "data", "paths", "lever")
        for o in _names(g)
    ],
)
def test_every_group_option_composes_with_train(tmp_path, group, option):
    overrides = [f"{group}={option}"]
    if group == "data" and option in ("panoptic", "shelf", "campus"):
        overrides.append("data.shared.root=/nonexistent")  # readers are built lazily: composing needs no data
    cfg = compose_cfg("train", overrides, tmp_path / "run")
    _assert_file_applied(cfg, group, option, skip={"data.shared.root"})
    if group in ("model", "debug", "pretrain", "lever"):
        _instantiate_train_parts(cfg)
    elif group in ("callbacks", "logger"):
        instantiate_group(cfg.get(group), group)
    elif group == "trainer":
        if "_target_" in (cfg.trainer.get("strategy") or {}):
            instantiate(cfg.trainer.strategy)
        # every entry is a Trainer argument (built on the CPU here, whatever the accelerator)
        instantiate(cfg.trainer, logger=False, accelerator="cpu", devices=1, strategy="auto", num_nodes=1)


def test_ddp_cpu_is_two_gloo_processes(tmp_path):
    cfg = compose_cfg("train", ["trainer=ddp_cpu"], tmp_path / "run")
    assert cfg.trainer.devices == 2 and cfg.trainer.accelerator == "cpu"
    assert cfg.trainer.strategy.process_group_backend == "gloo"
    strategy = instantiate(cfg.trainer.strategy)
    assert type(strategy).__name__ == "DDPStrategy"


@pytest.mark.parametrize("sweep", _names("sweep"))
def test_every_sweep_is_a_multirun_definition(tmp_path, sweep):
    cfg = compose_cfg("train", [f"sweep={sweep}"], tmp_path / "run")
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    assert cfg.sweep_name == sweep and len(cfg.hydra.sweeper.params) >= 1
    text = (CONF / "sweep" / f"{sweep}.yaml").read_text()
    assert f"mvgformer-train sweep={sweep}" in text  # the command is documented in the file
    for key in cfg.hydra.sweeper.params:
        assert len(str(cfg.hydra.sweeper.params[key]).split(",")) >= 2


def test_the_published_ablation_values_are_swept(tmp_path):
    values = {
        s: str(compose_cfg("train", [f"sweep={s}"], tmp_path / s).hydra.sweeper.params[k])
        for s, k in [
            ("queries", "model.net.num_queries"),
            ("layers", "model.net.num_layers"),
            ("knn", "model.assignment.k"),
            ("fusion", "model.net.fusion"),
            ("embedding", "model.net.embedding"),
        ]
    }
    assert values == {
        "queries": "128,256,512,1024,1280",
        "layers": "1,2,3,4,5",
        "knn": "1,2,3,4,5,6",
        "fusion": "mlp,attention,mean",
        "embedding": "person,joint,human",
    }


def test_each_lever_changes_the_recipe_and_the_ablation_sweeps_run_them_all(tmp_path):
    from omegaconf import OmegaConf

    def plain(overrides, where):
        cfg = OmegaConf.to_container(compose_cfg("train", overrides, tmp_path / where), resolve=False)
        cfg.pop("hydra"), cfg.pop("paths")  # the run directories and the choices differ
        return cfg

    ref = plain(["lever=ref"], "ref")
    assert plain([], "none") == ref
    for lever in _names("lever"):
        values = OmegaConf.to_container(OmegaConf.load(CONF / "lever" / f"{lever}.yaml"))
        changed = [(k, v) for k, v in _leaves(values or {}) if OmegaConf.select(OmegaConf.create(ref), k) != v]
        assert (lever == "ref") == (not changed), (lever, changed)  # ref alone changes nothing
    swept = set()
    for sweep in ("recipe", "decoder"):  # the recipe's and the decoder's ablations
        levers = str(compose_cfg("train", [f"sweep={sweep}"], tmp_path / sweep).hydra.sweeper.params["lever"])
        assert "ref" in levers.split(","), sweep
        swept |= set(levers.split(","))
    assert sorted(swept) == _names("lever")


@pytest.mark.parametrize("app", ["eval", "suite", "compare"])
def test_the_evaluation_apps_compose(tmp_path, app):
    cfg = compose_cfg(app, ["ckpt=x.ckpt"], tmp_path / "run")
    assert cfg.task_name == app and len(cfg.suite.sets) >= 1
    if app == "suite":
        assert set(cfg.suite.sets) == {
            "CMU0",
            "CMU0ex3",
            "CMU0ex4",
            "CMU0ex6",
            "CMU0ex7",
            "CMU1",
            "CMU2",
            "CMU3",
            "CMU4",
            "shelf",
            "campus",
            "user_rig",
        }


@pytest.mark.parametrize("suite", _names("suite"))
def test_every_suite_builds_its_datasets(tmp_path, suite):
    from mvgformer.data.datamodule import build_dataset
    from mvgformer.tasks.eval import build_suite_sets

    cfg = compose_cfg("eval", ["ckpt=x.ckpt", f"suite={suite}", "sources.frames=1"], tmp_path / "run")
    sets = build_suite_sets(cfg.suite, cfg.sources)
    for table in cfg.suite.get("tables") or []:
        assert set(table.sets) <= set(sets)
    for name, spec in sets.items():
        dataset = build_dataset(spec, {"input_size": [64, 36]}, name)
        assert len(dataset) == 1


def test_real_data_roots_switch_a_source_to_its_reader(tmp_path):
    from mvgformer.tasks.eval import build_suite_sets

    cfg = compose_cfg("suite", ["ckpt=x.ckpt", "sources.roots.shelf=/data/Shelf"], tmp_path / "run")
    sets = build_suite_sets(cfg.suite, cfg.sources)
    assert sets["shelf"]["_target_"] == "mvgformer.data.ShelfDataset" and sets["shelf"]["root"] == "/data/Shelf"
    assert sets["campus"]["_target_"].endswith("SyntheticMultiViewDataset")
    assert sets["CMU1"]["cameras"] == "CMU1"


@pytest.mark.skipif(not _has("hydra_plugins.hydra_submitit_launcher"), reason="hydra-submitit-launcher not installed")
def test_the_slurm_launcher_config_composes(tmp_path):
    cfg = compose_cfg("train", ["hydra/launcher=slurm", "trainer=ddp", "trainer.devices=8"], tmp_path / "run")
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher")
    assert cfg.hydra.launcher.tasks_per_node == 8 and cfg.hydra.launcher.gpus_per_node == 8


def test_the_optuna_sweeper_config_composes(tmp_path):
    cfg = compose_cfg("train", ["hydra/sweeper=optuna_ap"], tmp_path / "run")  # our sweeper, always installed
    # the default objective is val MPJPE: minimised
    assert cfg.hydra.sweeper._target_.endswith("OptunaSweeper") and cfg.hydra.sweeper.direction == "minimize"
    assert str(cfg.hydra.sweeper.storage).endswith("/optuna.db")


def test_the_paths_land_in_the_repository_outputs(tmp_path):
    from mvgformer.tasks.locations import repo_root

    register = compose_cfg("train", [], tmp_path / "run")
    assert Path(register.paths.root_dir) == repo_root()


def _frame_identities(dataset):
    """Synthetic frames as (kind, seed, index): a frame is determined by its dataset seed and index."""
    return {(type(dataset).__name__, int(dataset.seed), i) for i in range(len(dataset))}


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["experiment=cpu_long"],
        ["experiment=cpu_sweep"],
        ["experiment=anyrig"],
        ["experiment=paper"],
        ["debug=tiny"],
        ["data.train.cameras=CMU2", "+sweep_job=arrangement"],
    ],
    ids=lambda o: " ".join(o) or "main job",
)
def test_synthetic_validation_and_test_frames_are_disjoint(overrides, tmp_path):
    from hydra.utils import instantiate

    if "+sweep_job=arrangement" in overrides:  # one job of sweep=arrangement, composed as the sweeper does
        cfg = compose_cfg("train", ["sweep=arrangement", "data.train.cameras=CMU2"], tmp_path / "run")
    else:
        cfg = compose_cfg("train", overrides, tmp_path / "run")
    dm = instantiate(cfg.data)
    assert dm.validated_on_test == []
    assert cfg.val_set in dm.eval_set_names
    dm.setup("fit")
    train = _frame_identities(dm.train_set)
    assert [loader.dataset for loader in dm.val_dataloader()] == [dm.val_datasets[n] for n in dm.eval_set_names]
    assert [loader.dataset for loader in dm.test_dataloader()] == [dm.eval_datasets[n] for n in dm.eval_set_names]
    for name in dm.eval_set_names:
        val, test = _frame_identities(dm.val_datasets[name]), _frame_identities(dm.eval_datasets[name])
        assert val and test and not (val & test), name
        assert not (train & test) and not (train & val), name


def test_real_data_validates_on_its_test_frames_and_says_so(tmp_path):
    from hydra.utils import instantiate

    cfg = compose_cfg("train", ["data=panoptic", "data.shared.root=/nowhere"], tmp_path / "run")
    dm = instantiate(cfg.data)
    assert dm.validated_on_test == ["CMU0"]
    with pytest.raises(Exception, match=r"val_sets: \['CMU9'\] are not evaluation sets"):
        instantiate(cfg.data, val_sets={"CMU9": {"seed": 1}})


def test_the_lightning_trainer_config_file_equals_the_trainer_signature():
    import yaml

    from mvgformer.tasks.config_tools import lightning_config_text, lightning_trainer_defaults

    text = (conf_dir() / "trainer" / "lightning.yaml").read_text()
    assert yaml.safe_load(text) == lightning_trainer_defaults()
    assert text == lightning_config_text()  # regenerate: python -m mvgformer.tasks.lightning_config


def test_the_configs_compose_with_hydras_plain_api_and_no_import(tmp_path):
    """A notebook's way: initialize_config_dir + compose, in a fresh interpreter that never
    imports mvgformer; then the mvgformer.* interpolations resolve after `import mvgformer`."""
    import subprocess
    import sys

    code = f"""
import sys
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
with initialize_config_dir({str(conf_dir())!r}, version_base="1.3"):
    cfgs = {{name: compose(name, overrides=["ckpt=x", "input=x", "calibration=x"] if name == "predict"
             else (["ckpt=x"] if name in ("eval", "suite") else [])) for name in ("train", "eval", "suite", "predict")}}
assert "mvgformer" not in sys.modules, "composing imported mvgformer"
assert cfgs["train"].trainer.max_epochs == 1 and cfgs["train"].trainer.accumulate_grad_batches == 1
import mvgformer
assert cfgs["train"].monitor_mode == "min" and cfgs["train"].model.net.num_queries == 100
assert OmegaConf.to_container(cfgs["eval"].suite, resolve=True)["name"] == "in_domain"
print("OK")
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert result.returncode == 0 and "OK" in result.stdout, result.stderr[-3000:]
