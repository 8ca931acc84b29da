"""What keeps a long ``mvgformer-predict`` run's work: its record, its per-frame journal, and the
run directory that the same command continues in.

In the run directory:

- ``predict_run.json``, written when the run starts, before any frame: the command (its
  overrides, without the options that do not change a pose, and its working directory) and
  what defines the result (``defines``): the checkpoint, calibration and input by absolute path
  and content (SHA-256 of the checkpoint and calibration files; of the input, every selected
  frame's files with their sizes), and every other option of ``conf/predict.yaml`` except
  :data:`NOT_DEFINING`;
- ``frames.jsonl``: one JSON line per rig frame done, in frame order, appended and fsynced after
  each batch: ``frame``, ``frame_id``, ``files`` and either ``poses`` (P, J, 3) mm and
  ``scores`` (P,), or ``skipped``: one ``{camera, file, reason}`` per view that could not be
  read. ``poses.npz`` / ``poses.json`` are merged from it at the end, so a continued run and an
  uninterrupted one write the same outputs;
- ``.predict.lock``: held (``flock``) by the process writing the directory.

A run started in a directory that already holds ``predict_run.json`` continues it when its
``defines`` are equal: the frames in the journal are not predicted again (a line cut off by a
kill is dropped), and the rest is appended. Anything else is a :class:`ResumeError` that
names what differs and leaves the directory as it is. ``hydra.run.dir`` of ``conf/predict.yaml``
is :func:`predict_run_dir`: the newest unfinished run of the same command, else a new one.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Dict, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np

MARKER = "INCOMPLETE"
RUN_FILE = "predict_run.json"
JOURNAL = "frames.jsonl"
LOCK = ".predict.lock"
#: options that change how fast a run goes or what it does with a bad frame, not its poses: a
#: run may continue with other values
NOT_DEFINING = ("progress_bar", "batch_size", "device", "on_bad_frame")
#: config nodes that are not options of the prediction (``ckpt``, ``calibration`` and ``input``
#: are recorded with their contents)
NOT_OPTIONS = ("paths", "hydra", "task_name", "ckpt", "calibration", "input")
POSE_DECIMALS = 4  # mm: 0.1 um, finer than float32 at a few metres
SCORE_DECIMALS = 7


class ResumeError(ValueError):
    """A run directory that holds other work, or a journal that cannot be continued."""


# ----------------------------------------------------------------------------- the command
def command_key(overrides: Iterable[str]) -> List[str]:
    """The overrides that define a command, sorted (``a=1 b=2`` is ``b=2 a=1``), without the
    options of :data:`NOT_DEFINING`."""
    kept = []
    for item in overrides:
        key = str(item).split("=", 1)[0].lstrip("+~")
        if key not in NOT_DEFINING:
            kept.append(str(item))
    return sorted(kept)


def predict_run_dir(runs: str, stamp: str, overrides: Any = ()) -> str:
    """``hydra.run.dir`` of ``mvgformer-predict``: the newest ``<runs>/*`` that holds an
    unfinished run (``INCOMPLETE``) of the same command (:func:`command_key` of ``overrides``,
    from the same working directory), else ``<runs>/<stamp>``."""
    wanted = {"overrides": command_key(list(overrides or ())), "cwd": os.getcwd()}
    root = Path(str(runs))
    if root.is_dir():
        for run in sorted((p for p in root.iterdir() if p.is_dir()), reverse=True):
            if not (run / MARKER).is_file() or not (run / RUN_FILE).is_file():
                continue
            try:
                command = json.loads((run / RUN_FILE).read_text()).get("command")
            except (OSError, ValueError):
                continue
            if command == wanted:
                return str(run)
    return f"{runs}/{stamp}"


def task_overrides(cfg: Any) -> List[str]:
    """This run's command-line overrides (``hydra.overrides.task``); none outside Hydra."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return [str(o) for o in HydraConfig.get().overrides.task]
    except Exception:  # pragma: no cover - Hydra internals
        pass
    return []


# ----------------------------------------------------------------------------- what defines a run
def file_digest(path: Path) -> Dict[str, Any]:
    """``path`` (absolute), its size and SHA-256; for a folder (a calibration of several files)
    over its files' names and contents."""
    path = Path(path).resolve()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    sha = hashlib.sha256()
    for file in files:
        if path.is_dir():
            sha.update(str(file.relative_to(path)).encode() + b"\0")
        with open(file, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                sha.update(block)
    return {"path": str(path), "bytes": sum(f.stat().st_size for f in files), "sha256": sha.hexdigest()}


def footage_digest(footage: Any, frames: Sequence[int]) -> Dict[str, Any]:
    """The input folder and a SHA-256 over the selected rig frames' files (each camera's file or
    video frame, and the size of each file)."""
    sha = hashlib.sha256()
    for f in frames:
        files = footage.files(f)
        sizes = []
        for source, positions in zip(footage.sources, footage.positions):
            path = source.files[positions[f]] if hasattr(source, "files") else source.path
            sizes.append(os.stat(path).st_size)
        sha.update(json.dumps([f, footage.frame_ids[f], files, sizes], sort_keys=True).encode())
    return {"frames": len(frames), "sha256": sha.hexdigest()}


def run_definition(
    options: Mapping[str, Any], ckpt_file: Path, calibration: Path, input_dir: Path, footage: Any, frames: Sequence[int]
) -> Dict[str, Any]:
    """``defines`` of ``predict_run.json``: ``options`` is the plain config of the run."""
    return {
        "ckpt": file_digest(Path(ckpt_file)),
        "calibration": file_digest(Path(calibration)),
        "input": {"path": str(Path(input_dir).resolve()), **footage_digest(footage, frames)},
        "options": {k: v for k, v in sorted(options.items()) if k not in NOT_DEFINING + NOT_OPTIONS},
    }


def differences(recorded: Mapping[str, Any], now: Mapping[str, Any]) -> List[str]:
    """What differs between two ``defines``, one phrase each (``ckpt: /a -> /b``)."""
    out = []
    for key in ("ckpt", "calibration", "input"):
        a, b = recorded.get(key) or {}, now.get(key) or {}
        if a.get("path") != b.get("path"):
            out.append(f"{key}: {a.get('path')} -> {b.get('path')}")
        elif a != b:
            out.append(f"{key}: the contents of {b.get('path')} changed")
    a, b = recorded.get("options") or {}, now.get("options") or {}
    for key in sorted(set(a) | set(b)):
        if a.get(key) != b.get(key):
            out.append(f"{key}: {a.get(key)!r} -> {b.get(key)!r}")
    return out


# ----------------------------------------------------------------------------- the journal lines
def pose_line(frame: int, frame_id: int, files: Mapping[str, str], poses: np.ndarray, scores: np.ndarray) -> Dict:
    """A predicted frame: ``poses`` (P, J, 3) mm in the calibration's frame, ``scores`` (P,)."""
    return {
        "frame": int(frame),
        "frame_id": int(frame_id),
        "files": dict(files),
        "poses": np.round(np.asarray(poses, np.float64), POSE_DECIMALS).tolist(),
        "scores": np.round(np.asarray(scores, np.float64), SCORE_DECIMALS).tolist(),
    }


def skipped_line(frame: int, frame_id: int, files: Mapping[str, str], views: Sequence[Mapping[str, str]]) -> Dict:
    """A frame that was not predicted: one ``{camera, file, reason}`` per view it could not read."""
    return {"frame": int(frame), "frame_id": int(frame_id), "files": dict(files), "skipped": [dict(v) for v in views]}


def as_record(line: Mapping[str, Any], num_joints: int) -> Dict[str, Any]:
    """A journal line with ``poses`` (P, J, 3) and ``scores`` (P,) as float64 arrays."""
    record = dict(line)
    if "skipped" not in record:
        record["poses"] = np.asarray(record["poses"], np.float64).reshape(-1, num_joints, 3)
        record["scores"] = np.asarray(record["scores"], np.float64).reshape(-1)
    return record


# ----------------------------------------------------------------------------- the journal
def _scan_journal(path: Path) -> Tuple[List[int], int, int]:
    """The frames of the complete lines of ``path``, how many of them were skipped, and the
    byte length those lines take (a last line cut off by a kill is not counted)."""
    frames: List[int] = []
    skipped, end = 0, 0
    if not path.is_file():
        return frames, skipped, end
    with open(path, "rb") as fh:
        for number, raw in enumerate(fh, 1):
            try:
                line = json.loads(raw) if raw.endswith(b"\n") else None
            except ValueError:
                line = None
            if line is None:
                if fh.read(1):
                    raise ResumeError(f"{path}: line {number} is not JSON; the journal is damaged")
                break  # the last line, cut off
            frames.append(int(line["frame"]))
            skipped += "skipped" in line
            end += len(raw)
    return frames, skipped, end


def _lock(path: Path):
    """An exclusive lock on ``path`` held while the returned file is open; None where the
    platform has no ``flock``."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        return None
    handle = open(path, "a")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise ResumeError(f"{path.parent}: another mvgformer-predict is writing this run directory") from None
    return handle


class Journal:
    """The frames a run has done (``done``, in order; ``skipped`` of them skipped) and the file
    it appends them to (the lines themselves stay on disk: :meth:`lines`)."""

    def __init__(self, out: Path, done: List[int], skipped: int, lock: Any) -> None:
        self.out, self.path, self.done, self.skipped, self._lock = out, out / JOURNAL, done, skipped, lock
        self.continued_after = len(done)
        self._file = open(self.path, "ab")

    @classmethod
    def open(cls, out: Path, command: Mapping[str, Any], defines: Mapping[str, Any]) -> "Journal":
        """Start (write ``predict_run.json``) or continue the run in ``out``.

        Raises:
            ResumeError: ``out`` holds a run of other ``defines`` (the message lists what
                differs), outputs without a run record, a damaged journal, or another process.
        """
        lock = _lock(out / LOCK)
        try:
            record_path = out / RUN_FILE
            if record_path.is_file():
                recorded = json.loads(record_path.read_text())
                diff = differences(recorded.get("defines") or {}, defines)
                if diff:
                    raise ResumeError(
                        f"{out} holds a prediction of another command ({'; '.join(diff)}); it is left as it is. "
                        "To start afresh give another hydra.run.dir=DIR (or remove that directory)"
                    )
            else:
                leftovers = [n for n in ("poses.npz", "poses.json", "summary.json", JOURNAL) if (out / n).exists()]
                if leftovers:
                    raise ResumeError(
                        f"{out} holds {', '.join(leftovers)} of a run without {RUN_FILE}; it is left as it is. "
                        "Give another hydra.run.dir=DIR"
                    )
                tmp = out / f".{RUN_FILE}.partial"
                tmp.write_text(json.dumps({"command": dict(command), "defines": dict(defines)}, indent=1))
                os.replace(tmp, record_path)
            path = out / JOURNAL
            done, skipped, end = _scan_journal(path)
            if path.is_file() and end < path.stat().st_size:
                with open(path, "r+b") as fh:  # drop the line a kill cut off
                    fh.truncate(end)
            return cls(out, done, skipped, lock)
        except BaseException:
            if lock is not None:
                lock.close()
            raise

    def todo(self, frames: Sequence[int]) -> List[int]:
        """The frames of ``frames`` still to do: those after the journal's, which must be the
        first ``len(done)`` of ``frames`` (each frame is written once)."""
        if self.done != list(frames[: len(self.done)]):
            raise ResumeError(
                f"{self.path}: its frames {self.done[:5]}... are not the first frames of this run's selection; "
                "the journal does not belong to this command"
            )
        return list(frames[len(self.done) :])

    def append(self, lines: Sequence[Mapping[str, Any]]) -> None:
        """Append ``lines`` (one per frame, in order) and make them durable (fsync)."""
        if not lines:
            return
        self._file.write(b"".join(json.dumps(line, separators=(",", ":")).encode() + b"\n" for line in lines))
        self._file.flush()
        os.fsync(self._file.fileno())
        self.done.extend(int(line["frame"]) for line in lines)
        self.skipped += sum("skipped" in line for line in lines)

    def lines(self) -> Iterator[Dict[str, Any]]:
        """The journal's lines, in order, read back from the file."""
        self._file.flush()
        with open(self.path, "rb") as fh:
            for raw in fh:
                yield json.loads(raw)

    def close(self) -> None:
        self._file.close()
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def previous_summary(self) -> Optional[Dict[str, Any]]:
        """The summary of a run that already finished here (no ``INCOMPLETE``), else None."""
        summary = self.out / "summary.json"
        if not (self.out / MARKER).exists() and summary.is_file():
            return json.loads(summary.read_text())
        return None
