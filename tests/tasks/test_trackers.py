"""The tracker configs (logger=tensorboard | mlflow | wandb | many) on a real tiny training run,
offline: each writes its own files and a logged metric is read back through the tracker's own
reader (TensorBoard's EventAccumulator, MLflow's client on the local store, W&B's offline run
files), equal to the CSV logger's value. Needs the trackers extra (pip install -e '.[trackers]')."""

from __future__ import annotations

import csv
import json

import pytest

from .conftest import TINY, compose_cfg, one_thread


def _train(tmp_path, logger):
    from mvgformer.tasks.train import train

    out = tmp_path / "run"
    cfg = compose_cfg("train", [*TINY, f"logger={logger}", "trainer.log_every_n_steps=1"], out)
    with one_thread():
        train(cfg)
    (csv_file,) = list((out / "csv").glob("version_*/metrics.csv"))
    rows = [r for r in csv.DictReader(csv_file.open()) if r.get("train/loss")]
    return out, [(int(r["step"]), float(r["train/loss"])) for r in rows]


def test_tensorboard_event_files(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out, expected = _train(tmp_path, "tensorboard")
    (events,) = list((out / "tensorboard").glob("version_*"))
    acc = EventAccumulator(str(events))
    acc.Reload()
    got = [(e.step, e.value) for e in acc.Scalars("train/loss")]
    assert [s for s, _ in got] == [s for s, _ in expected]
    assert [v for _, v in got] == pytest.approx([v for _, v in expected], rel=1e-6)


def test_mlflow_local_store(tmp_path):
    pytest.importorskip("mlflow")
    from mlflow.tracking import MlflowClient

    out, expected = _train(tmp_path, "mlflow")
    client = MlflowClient(tracking_uri=f"sqlite:///{out / 'mlflow.db'}")
    (experiment,) = [e for e in client.search_experiments() if e.name == "train"]
    (run,) = client.search_runs([experiment.experiment_id])
    history = client.get_metric_history(run.info.run_id, "train/loss")
    assert [m.value for m in sorted(history, key=lambda m: m.step)] == pytest.approx([v for _, v in expected], rel=1e-6)


def wandb_history(path):
    """The history rows of an offline run's ``run-*.wandb`` file: W&B's LevelDB-style record log
    (a 7-byte header, 32 KiB blocks of records with a 7-byte header: CRC, length, type full /
    first / middle / last), each record a ``wandb_internal_pb2.Record`` (W&B's own schema)."""
    from wandb.proto import wandb_internal_pb2

    data, pos, block, pending = path.read_bytes(), 7, 32768, b""
    rows = []
    while pos + 7 <= len(data):
        left = block - pos % block
        if left < 7:  # the block's tail is padding
            pos += left
            continue
        length, kind = int.from_bytes(data[pos + 4 : pos + 6], "little"), data[pos + 6]
        if length == 0 and kind == 0:
            pos += left
            continue
        chunk = data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind in (2, 3):
            pending = (pending if kind == 3 else b"") + chunk
            continue
        payload = pending + chunk if kind == 4 else chunk
        record = wandb_internal_pb2.Record()
        record.ParseFromString(payload)
        if record.HasField("history"):
            rows.append({(i.key or "/".join(i.nested_key)): json.loads(i.value_json) for i in record.history.item})
    return rows


def test_wandb_offline_run(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    import wandb

    out, expected = _train(tmp_path, "wandb")
    wandb.finish()  # what the end of a process does: the offline run's files are complete
    (run_dir,) = list((out / "wandb").glob("offline-run-*"))
    (log_file,) = list(run_dir.glob("run-*.wandb"))  # the offline history that `wandb sync` uploads
    got = [(int(r["trainer/global_step"]), r["train/loss"]) for r in wandb_history(log_file) if "train/loss" in r]
    assert [v for _, v in got] == pytest.approx([v for _, v in expected], rel=1e-6)


def test_logger_many_composes_every_tracker(tmp_path):
    cfg = compose_cfg("train", ["logger=many"], tmp_path / "run")
    assert set(cfg.logger) == {"csv", "tensorboard", "mlflow", "wandb"}
    assert cfg.logger.wandb.offline is True and str(cfg.logger.mlflow.tracking_uri).startswith("sqlite:///")
