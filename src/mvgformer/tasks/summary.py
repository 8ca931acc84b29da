"""The multirun summary: a Hydra callback writing ``summary.csv`` and ``summary.md``.

One row per job of the sweep directory: its number, status (``ok`` / ``failed`` / ``no
metrics``), one column per override of the job's own record (its start record ``job.json``,
:mod:`.sweep_jobs`; ``resume=`` left out), the objective (the value returned to the sweeper) and
the metrics of its ``metrics.json``. When jobs differ in ``seed``, the jobs that differ only in
``seed`` form a group: ``summary.csv`` gives each job its ``group`` and adds three rows per
group (``mean``, ``std`` (sample standard deviation, n - 1), ``n``) over its ``ok`` jobs, and
``summary.md`` adds a table of mean +- std per group. The tables are rebuilt from the job directories after every
job (so a sweep that dies still leaves a summary) and at the end of the multirun; building
them from the directories also covers launchers that run jobs in other processes (submitit).

Configured in ``conf/hydra/default.yaml``::

    callbacks:
      summary:
        _target_: mvgformer.tasks.summary.SweepSummary
"""

from __future__ import annotations

import json
import logging
import math
import traceback
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from .reporting import markdown_table, read_json, write_csv, write_json
from .sweep_jobs import (
    ERROR_FILE,
    METRICS_FILE,
    RECORD_FILE,
    REFUSED_FILE,
    RETURN_FILE,
    defining_overrides,
    hands_off,
    recorded_overrides,
)

log = logging.getLogger(__name__)


def _is_multirun(config: DictConfig) -> bool:
    try:
        return str(config.hydra.mode) in ("RunMode.MULTIRUN", "MULTIRUN")
    except Exception:  # pragma: no cover
        return False


def _float(value: Any) -> Optional[float]:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value


def job_dirs(sweep_dir: Path) -> List[Path]:
    """Job directories of a sweep (those with a start record ``job.json`` or, in older sweeps,
    ``.hydra/overrides.yaml``), by job number; the scratch directories of skipped launches
    (``.skipped/``) are not jobs."""
    sweep_dir = Path(sweep_dir)
    dirs = {p.parent for p in sweep_dir.glob(f"*/{RECORD_FILE}")}
    dirs |= {p.parent.parent for p in sweep_dir.glob("*/.hydra/overrides.yaml")}
    dirs = [d for d in dirs if not d.name.startswith(".")]

    def order(p: Path):
        return (0, int(p.name), "") if p.name.isdigit() else (1, 0, p.name)

    return sorted(dirs, key=order)


def read_job(job_dir: Path) -> Dict[str, Any]:
    """One row: ``job``, ``status``, ``overrides`` (key -> value), ``objective``, ``metrics``, ``error``."""
    overrides: Dict[str, str] = {}
    for item in defining_overrides(recorded_overrides(job_dir) or []):
        key, _, value = str(item).partition("=")
        overrides[key.lstrip("+~")] = value
    metrics = read_json(job_dir / METRICS_FILE) if (job_dir / METRICS_FILE).is_file() else {}
    ret = read_json(job_dir / RETURN_FILE) if (job_dir / RETURN_FILE).is_file() else {}
    error = read_json(job_dir / ERROR_FILE).get("error") if (job_dir / ERROR_FILE).is_file() else None
    if error:
        status = "failed"
    elif metrics:
        status = "ok"
    elif ret.get("status") == "COMPLETED":
        status = "ok"
    else:
        status = "no metrics"
    objective = _float(metrics.get("objective", ret.get("return_value")))
    return {
        "job": job_dir.name,
        "status": status,
        "overrides": overrides,
        "objective": objective,
        "metrics": {k: v for k, v in metrics.items() if k != "objective"},
        "error": error,
    }


SEED_KEY = "seed"


def seed_groups(rows: Sequence[Dict[str, Any]], keys: Sequence[str]) -> List[List[int]]:
    """Indices of the rows that differ only in ``seed``, in order of first appearance."""
    groups: Dict[tuple, List[int]] = {}
    for i, r in enumerate(rows):
        key = tuple(r["overrides"].get(k, "") for k in keys if k != SEED_KEY)
        groups.setdefault(key, []).append(i)
    return list(groups.values())


def aggregate(values: Sequence[Optional[float]]) -> Tuple[Optional[float], Optional[float], int]:
    """(mean, sample standard deviation (n - 1; None below 2), n) of the finite values."""
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(finite)
    if n == 0:
        return None, None, 0
    mean = sum(finite) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in finite) / (n - 1)) if n > 1 else None
    return mean, std, n


def _group_stats(rows, members, metric_keys):
    ok = [rows[i] for i in members if rows[i]["status"] == "ok"]
    stats = {"objective": aggregate([r["objective"] for r in ok])}
    for k in metric_keys:
        stats[k] = aggregate([_float(r["metrics"].get(k)) for r in ok])
    return stats


def summarize(
    sweep_dir: Path, md_metrics: Sequence[str] = ("ap25", "ap100", "map", "mpjpe"), name: str = "summary"
) -> Optional[Path]:
    """Write ``<sweep_dir>/summary.csv`` (every metric) and ``summary.md`` (the main ones)."""
    sweep_dir = Path(sweep_dir)
    rows = [read_job(d) for d in job_dirs(sweep_dir)]
    if not rows:
        return None
    keys: List[str] = []
    for r in rows:
        keys += [k for k in r["overrides"] if k not in keys]
    metric_keys = sorted({k for r in rows for k in r["metrics"]})
    seeded = len({r["overrides"].get(SEED_KEY, "") for r in rows}) > 1
    groups = seed_groups(rows, keys) if seeded else []
    group_of = {i: g for g, members in enumerate(groups) for i in members}
    header = ["job", "status"] + (["group"] if seeded else []) + keys + ["objective"] + metric_keys + ["error"]
    table = [
        [r["job"], r["status"]]
        + ([group_of[i]] if seeded else [])
        + [r["overrides"].get(k, "") for k in keys]
        + [r["objective"]]
        + [r["metrics"].get(k) for k in metric_keys]
        + [r["error"] or ""]
        for i, r in enumerate(rows)
    ]
    group_stats = [_group_stats(rows, members, metric_keys) for members in groups]  # once, for both tables
    for g, (members, stats) in enumerate(zip(groups, group_stats)):
        first = rows[members[0]]["overrides"]
        for what, pick in (("mean", 0), ("std", 1), ("n", 2)):
            table.append(
                [f"group {g}", what, g]
                + [first.get(k, "") if k != SEED_KEY else "" for k in keys]
                + [stats["objective"][pick]]
                + [stats[k][pick] for k in metric_keys]
                + [""]
            )
    write_csv(sweep_dir / f"{name}.csv", header, table)

    varying = [k for k in keys if len({r["overrides"].get(k, "") for r in rows}) > 1]
    common = [f"{k}={rows[0]['overrides'][k]}" for k in keys if k not in varying and k in rows[0]["overrides"]]
    main = [k for k in metric_keys if k.startswith(("test/", "best/")) and k.rsplit("/", 1)[-1] in md_metrics]
    md_header = ["job", "status"] + varying + ["objective"] + main
    md_rows = [
        [r["job"], r["status"] if not r["error"] else f"failed: {r['error'][:80]}"]
        + [r["overrides"].get(k, "") for k in varying]
        + [r["objective"]]
        + [r["metrics"].get(k) for k in main]
        for r in rows
    ]
    ok = sum(r["status"] == "ok" for r in rows)
    lines = [
        f"# Sweep summary: {sweep_dir}",
        "",
        f"{len(rows)} jobs, {ok} ok, {len(rows) - ok} failed or without metrics.",
        f"Common overrides: {' '.join(common) if common else '(none)'}",
        "",
        "objective = the value returned to the sweeper (the best checkpoint's monitored metric).",
        "",
        markdown_table(md_header, md_rows),
    ]
    refused = sweep_dir / REFUSED_FILE
    if refused.is_file():
        count = sum(1 for line in refused.read_text().splitlines() if line.strip())
        lines[4:4] = ["", f"Refused launches (into a directory of another job): {count}, listed in {REFUSED_FILE}."]
    if groups:
        shown = [k for k in varying if k != SEED_KEY]

        def cell(stat):
            mean, std, _ = stat
            if mean is None:
                return ""
            return f"{mean:.4g}" if std is None else f"{mean:.4g} +- {std:.2g}"

        g_rows = []
        for g, (members, stats) in enumerate(zip(groups, group_stats)):
            first = rows[members[0]]["overrides"]
            g_rows.append(
                [g]
                + [first.get(k, "") for k in shown]
                + [stats["objective"][2], cell(stats["objective"])]
                + [cell(stats[k]) for k in main]
            )
        lines += [
            "",
            "## Over seeds",
            "",
            "The jobs that differ only in seed: mean +- sample standard deviation (n - 1) over the ok jobs.",
            "",
            markdown_table(["group"] + shown + ["n", "objective"] + main, g_rows),
        ]
    (sweep_dir / f"{name}.md").write_text("\n".join(lines))
    return sweep_dir / f"{name}.csv"


class SweepSummary(Callback):
    """Hydra callback: per job, record its status and return value; rebuild the summary tables.

    Args:
        md_metrics: metric names (last path part) shown in ``summary.md`` for every test set.
        name: file stem of the tables.
    """

    def __init__(self, md_metrics: Sequence[str] = ("ap25", "ap100", "map", "mpjpe"), name: str = "summary"):
        self.md_metrics, self.name = tuple(md_metrics), name

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        if not _is_multirun(config):
            return
        try:
            job_dir = Path(str(config.hydra.runtime.output_dir))
            status = getattr(job_return.status, "name", str(job_return.status))
            value = getattr(job_return, "_return_value", None)
            node = OmegaConf.select(config, "hydra.overrides.task", default=None)
            overrides = None if node is None else [str(o) for o in OmegaConf.to_container(node, resolve=False)]
            if hands_off(job_dir, overrides):  # a skipped or refused launch: another job's directory
                summarize(Path(str(config.hydra.sweep.dir)), self.md_metrics, self.name)
                return
            record: Dict[str, Any] = {"status": status}
            if overrides is not None:
                record["overrides"] = overrides
            if isinstance(value, BaseException):
                if not (job_dir / ERROR_FILE).is_file():
                    tb = "".join(traceback.format_exception(type(value), value, value.__traceback__))
                    write_json(job_dir / ERROR_FILE, {"error": f"{type(value).__name__}: {value}", "traceback": tb})
            else:
                number = _float(value)
                record["return_value"] = number if number is None or math.isfinite(number) else None
            (job_dir / RETURN_FILE).write_text(json.dumps(record) + "\n")
            summarize(Path(str(config.hydra.sweep.dir)), self.md_metrics, self.name)
        except Exception:  # a summary problem must not stop the sweep
            log.exception("SweepSummary: could not record the job")

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            path = summarize(Path(str(config.hydra.sweep.dir)), self.md_metrics, self.name)
            if path is not None:
                log.info("sweep summary: %s and %s", path, path.with_suffix(".md"))
        except Exception:
            log.exception("SweepSummary: could not write the summary")
