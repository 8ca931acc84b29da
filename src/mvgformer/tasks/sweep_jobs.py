"""Sweep job directories chosen by what defines a job (its overrides), never by its index.

A multirun directory ``<sweep>/`` holds one directory per job, ``<sweep>/<n>/``. Its
``hydra.sweep.subdir`` (``conf/hydra/default.yaml``) is
``${mvgformer.job_subdir:${hydra.sweep.dir},${hydra.job.num}}``: :func:`job_subdir` maps the
job's overrides (``hydra.overrides.task`` without ``resume=``, compared as a set, see
:func:`job_key`) to

- the directory of the job with the same overrides, where the sweep has one that did not finish
  (interrupted or failed): the job continues there;
- ``.skipped/<n>`` where that job finished (:func:`is_finished`): this launch's Hydra files (its
  ``.hydra/`` and log) go to that scratch directory, the app returns the finished job's result
  without running the task (:func:`begin_job`), and the finished directory is never written again;
- a new directory otherwise: ``<hydra.job.num>`` when that name is free, else the next free
  number, created at once (``os.mkdir``, atomic, so parallel launchers cannot share one) with the
  job's start record ``job.json`` (its overrides), before Hydra writes anything into it.

So a resumed sweep whose job list was reordered, extended or shrunk maps every job to its own
directory and runs only the jobs that did not finish; a job with a new override set (another
learning rate) is a new job in a new directory. Because every job records its overrides when it
starts, an interrupted job (SIGKILL, nothing written at its end) is matched by them too.

:func:`begin_job` checks, before the task runs, that the directory Hydra launched into belongs to
this job (it can be another job's when ``hydra.sweep.subdir`` is set to something else, e.g. the
job index): a directory recorded with other overrides, or an unrecorded one holding results, is
refused with :class:`JobDirectoryConflict`, recorded in ``<sweep>/refused_jobs.jsonl`` and never
in that directory. Sweeps written before the start record existed are read through their
``job_return.json`` (finished jobs) and ``.hydra/overrides.yaml`` (the others).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Set, Tuple

from omegaconf import DictConfig, ListConfig, OmegaConf

log = logging.getLogger(__name__)

RECORD_FILE = "job.json"  # the job's start record: {"overrides": [...], "started": ...}
RETURN_FILE = "job_return.json"  # the job's end record (mvgformer.tasks.summary.SweepSummary)
METRICS_FILE = "metrics.json"
ERROR_FILE = "error.json"
SKIPPED_DIR = ".skipped"  # scratch directories of launches whose job had finished
REFUSED_FILE = "refused_jobs.jsonl"  # one line per refused launch, in the sweep directory

#: override keys that say how a job is run, not what it is
HOW_NOT_WHAT = ("resume",)

# output directories of this process that the SweepSummary callback must not write into
_HANDS_OFF: Set[str] = set()


class JobDirectoryConflict(RuntimeError):
    """A job launched into a directory that belongs to another job (or holds unrecorded results)."""


def override_key(override: str) -> str:
    """The config key of an override string (``+a.b=1`` -> ``a.b``)."""
    return str(override).split("=", 1)[0].lstrip("+~")


def defining_overrides(overrides: Iterable[Any]) -> List[str]:
    """The overrides that define a job, in their order: all but :data:`HOW_NOT_WHAT`."""
    return [str(o) for o in overrides if override_key(str(o)) not in HOW_NOT_WHAT]


def job_key(overrides: Iterable[Any]) -> Tuple[str, ...]:
    """What identifies a job: its defining overrides as a sorted tuple (the order of the
    command line does not matter: ``a=1 b=2`` and ``b=2 a=1`` are one job)."""
    return tuple(sorted(defining_overrides(overrides)))


def _raw_list(node: Any) -> List[str]:
    """A list of override strings as typed (``${...}`` left unresolved)."""
    if isinstance(node, (ListConfig, DictConfig)):
        node = OmegaConf.to_container(node, resolve=False)
    return [str(o) for o in (node or [])]


def _read_json(path: Path) -> Dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable JSON file ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def _overrides_field(path: Path, data: Dict[str, Any]) -> List[str]:
    value = data.get("overrides")
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{path}: field 'overrides' must be a list of strings, got {value!r}")
    return list(value)


def recorded_overrides(job_dir: Path, legacy: bool = True) -> Optional[List[str]]:
    """The overrides a job directory was recorded with: its start record ``job.json``; with
    ``legacy``, for directories written before it existed, ``job_return.json``'s ``overrides``,
    then ``.hydra/overrides.yaml``. None when there is no record.

    Raises:
        ValueError: naming the file and the field of an unreadable record.
    """
    job_dir = Path(job_dir)
    record = job_dir / RECORD_FILE
    if record.is_file():
        return _overrides_field(record, _read_json(record))
    if not legacy:
        return None
    ended = _end_record_overrides(job_dir)
    if ended is not None:
        return ended
    hydra_overrides = job_dir / ".hydra" / "overrides.yaml"
    if hydra_overrides.is_file():
        return _raw_list(OmegaConf.load(hydra_overrides))
    return None


def is_finished(job_dir: Path) -> bool:
    """A job that ended with a result: ``metrics.json`` or a ``COMPLETED`` end record, and no
    ``error.json`` (a failed job is not finished: it runs again)."""
    job_dir = Path(job_dir)
    if (job_dir / ERROR_FILE).is_file():
        return False
    if (job_dir / METRICS_FILE).is_file():
        return True
    ret = job_dir / RETURN_FILE
    return ret.is_file() and _read_json(ret).get("status") == "COMPLETED"


def finished_result(job_dir: Path) -> float:
    """What a finished job returned: ``metrics.json``'s ``objective``, else the end record's
    ``return_value``; NaN when neither holds a number."""
    job_dir = Path(job_dir)
    for name, field in ((METRICS_FILE, "objective"), (RETURN_FILE, "return_value")):
        path = job_dir / name
        if path.is_file():
            data = _read_json(path)
            if field in data:
                value = data[field]
                return math.nan if value is None else float(value)
    return math.nan


def numbered_dirs(sweep_dir: Path) -> List[Path]:
    """The job directories ``<sweep>/<n>/`` of a sweep, by number."""
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        return []
    return sorted((p for p in sweep_dir.iterdir() if p.is_dir() and p.name.isdigit()), key=lambda p: int(p.name))


def find_job(sweep_dir: Path, overrides: Iterable[Any]) -> Optional[Path]:
    """The directory of the sweep's job with these overrides (the lowest number), or None."""
    key = job_key(overrides)
    for job_dir in numbered_dirs(sweep_dir):
        recorded = recorded_overrides(job_dir)
        if recorded is not None and job_key(recorded) == key:
            return job_dir
    return None


def write_record(job_dir: Path, overrides: Iterable[Any]) -> Path:
    """Write the start record ``<job_dir>/job.json`` (atomically) with the job's defining overrides."""
    path = Path(job_dir) / RECORD_FILE
    tmp = path.with_name(f".{RECORD_FILE}.{os.getpid()}.tmp")
    record = {"overrides": defining_overrides(overrides), "started": time.strftime("%Y-%m-%dT%H:%M:%S")}
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    os.replace(tmp, path)
    return path


def claim_new_dir(sweep_dir: Path, preferred: int, overrides: Iterable[Any]) -> Path:
    """Create a job directory that did not exist (``<preferred>``, else the next number after
    the highest) and write its start record; ``os.mkdir`` makes the claim atomic."""
    sweep_dir = Path(sweep_dir)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    candidate = int(preferred)
    while True:
        job_dir = sweep_dir / str(candidate)
        try:
            os.mkdir(job_dir)
        except FileExistsError:
            existing = [int(p.name) for p in numbered_dirs(sweep_dir)]
            candidate = max([candidate, *existing]) + 1
            continue
        write_record(job_dir, overrides)
        return job_dir


def _is_multirun_config(root: Any) -> bool:
    mode = OmegaConf.select(root, "hydra.mode", default=None)
    return mode is not None and str(getattr(mode, "name", mode)).endswith("MULTIRUN")


def job_subdir(sweep_dir: str, num: Any, _root_: DictConfig) -> str:
    """The ``mvgformer.job_subdir`` resolver of ``hydra.sweep.subdir``: the job directory (relative
    to the sweep directory) of the job whose overrides are ``hydra.overrides.task`` (module
    docstring). Outside a multirun it only returns ``num`` and touches nothing."""
    if not _is_multirun_config(_root_):
        return str(num)
    overrides = _raw_list(OmegaConf.select(_root_, "hydra.overrides.task", default=[]))
    sweep = Path(str(sweep_dir))
    found = find_job(sweep, overrides)
    if found is not None and is_finished(found):
        return f"{SKIPPED_DIR}/{found.name}"
    if found is not None:
        if recorded_overrides(found, legacy=False) is None:  # an older sweep's unfinished job: record it now
            write_record(found, overrides)
        return found.name
    return claim_new_dir(sweep, int(num), overrides).name


def _hydra_job() -> Tuple[Path, Path, List[str]]:
    from hydra.core.hydra_config import HydraConfig

    hydra_cfg = HydraConfig.get()
    return (
        Path(os.path.abspath(str(hydra_cfg.runtime.output_dir))),
        Path(os.path.abspath(str(hydra_cfg.sweep.dir))),
        _raw_list(hydra_cfg.overrides.task),
    )


def _end_record_overrides(job_dir: Path) -> Optional[List[str]]:
    """The overrides in an older sweep's end record ``job_return.json``, if it has them."""
    path = Path(job_dir) / RETURN_FILE
    if not path.is_file():
        return None
    data = _read_json(path)
    return _overrides_field(path, data) if "overrides" in data else None


def _holds_results(job_dir: Path) -> bool:
    """Whether a directory holds more than what Hydra writes at launch (``.hydra/``, the log)."""
    return any(p.name != ".hydra" and p.suffix != ".log" for p in Path(job_dir).iterdir())


def refuse(sweep_dir: Path, job_dir: Path, overrides: Sequence[str], reason: str) -> JobDirectoryConflict:
    """Record a refused launch in ``<sweep>/refused_jobs.jsonl`` (never in ``job_dir``); the
    error to raise."""
    _HANDS_OFF.add(str(job_dir))
    message = f"{job_dir}: {reason}; this job ({' '.join(defining_overrides(overrides))}) was not run"
    line = {
        "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "job_dir": str(job_dir),
        "overrides": list(overrides),
        "reason": reason,
    }
    try:
        with (Path(sweep_dir) / REFUSED_FILE).open("a") as f:
            f.write(json.dumps(line) + "\n")
    except OSError:  # pragma: no cover - the sweep directory itself is broken
        log.exception("could not write %s", Path(sweep_dir) / REFUSED_FILE)
    log.error("refused: %s", message)
    return JobDirectoryConflict(message)


def begin_job() -> Optional[float]:
    """Before a multirun job's task runs: the finished job's result when this job finished
    before (the task is not run), else None after checking that the directory Hydra launched into
    is this job's, and recording the job's overrides there when it has no start record yet.

    Raises:
        JobDirectoryConflict: the directory belongs to another job or holds unrecorded results.
    """
    out, sweep, overrides = _hydra_job()
    if out.parent.name == SKIPPED_DIR and out.parent.parent == sweep:
        _HANDS_OFF.add(str(out))
        done = find_job(sweep, overrides)
        if done is None or not is_finished(done):
            raise JobDirectoryConflict(f"{out}: no finished job of {sweep} has this job's overrides any more")
        value = finished_result(done)
        log.info("resume: job %s finished before (objective %s); skipped, its directory untouched", done.name, value)
        return value
    recorded = recorded_overrides(out, legacy=False)
    if recorded is None:  # no start record: a directory Hydra just made, or an older sweep's job
        ended = _end_record_overrides(out)
        if ended is not None and job_key(ended) != job_key(overrides):
            raise refuse(sweep, out, overrides, f"this job directory ran other overrides ({' '.join(ended)})")
        if ended is None and _holds_results(out):
            raise refuse(sweep, out, overrides, "this job directory holds results but no record of its overrides")
    elif job_key(recorded) != job_key(overrides):
        raise refuse(sweep, out, overrides, f"this job directory belongs to the job {' '.join(recorded)}")
    if is_finished(out):  # reached only when hydra.sweep.subdir does not map jobs by their overrides
        _HANDS_OFF.add(str(out))
        value = finished_result(out)
        log.info("resume: job %s finished before (objective %s); skipped", out.name, value)
        return value
    if recorded is None:
        write_record(out, overrides)
    return None


def hands_off(job_dir: Path, overrides: Optional[Iterable[Any]]) -> bool:
    """Whether the end-of-job callback must not write into ``job_dir``: a skipped or refused
    launch of this process, a scratch directory, or a directory recorded with other overrides."""
    job_dir = Path(os.path.abspath(str(job_dir)))
    if str(job_dir) in _HANDS_OFF or job_dir.parent.name == SKIPPED_DIR:
        return True
    try:
        recorded = recorded_overrides(job_dir, legacy=False)
    except ValueError:
        return True
    return recorded is not None and overrides is not None and job_key(recorded) != job_key(overrides)
