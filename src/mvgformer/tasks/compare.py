"""``mvgformer-compare``: several checkpoints on the same suite, side by side.

A Hydra app on ``conf/compare.yaml``. Checkpoints are ``ckpts=[...]`` paths and / or every
``<job>/checkpoints/best.ckpt`` of a multirun directory (``multirun=DIR``), labelled by the
job's overrides. Each is evaluated like ``mvgformer-eval``; the outputs are
``comparison.md`` / ``comparison.csv`` (rows: set x metric, one column per checkpoint),
``comparison.png`` (a bar chart of ``chart_metric`` per set), ``comparison_views_<metric>.png``
(each of ``views_chart_metrics`` against the number of cameras of ``views_chart_sets``) and
``metrics.json``
(``<label>/test/<set>/<metric>``).

    mvgformer-compare ckpts=[runA/checkpoints/best.ckpt,runB/checkpoints/best.ckpt]
    mvgformer-compare multirun=outputs/train/multiruns/queries/<time> suite=generalization
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from omegaconf import DictConfig

from .config_tools import plain
from .ddp import is_global_zero
from .eval import build_suite_sets, evaluate_checkpoint
from .hydra_app import hydra_app
from .locations import output_dir
from .packaged import PACKAGED_NAME, packaged_model_path, resolve_checkpoint_path
from .reporting import echo, markdown_table, write_csv, write_json
from .sweep_jobs import recorded_overrides

log = logging.getLogger(__name__)


def _overrides(run_dir: Path) -> Dict[str, str]:
    """A run's command-line overrides, key -> value: a sweep job's start record (``job.json``,
    what defines the job), else ``.hydra/overrides.yaml``; ``resume=`` is not one."""
    items = recorded_overrides(run_dir) or []
    pairs = [o.partition("=") for o in items if not o.startswith(("hydra.", "paths.", "resume="))]
    return {k.lstrip("+~"): v for k, _, v in pairs}


def _run_dir(path: Path) -> Path:
    return path.parent.parent if path.parent.name == "checkpoints" else path.parent


def make_labels(paths: Sequence[Path]) -> List[str]:
    """Labels from the overrides that differ between the runs (else the run directory names), unique."""
    overrides = [_overrides(_run_dir(p)) for p in paths]
    keys: List[str] = []
    for o in overrides:
        keys += [k for k in o if k not in keys]
    varying = [k for k in keys if len({o.get(k, "") for o in overrides}) > 1]
    labels = []
    for path, o in zip(paths, overrides):
        if path == packaged_model_path().resolve():
            labels.append(PACKAGED_NAME)
            continue
        run = _run_dir(path)
        short = " ".join(f"{k.rsplit('.', 1)[-1]}={o[k]}" for k in varying if k in o)
        labels.append(f"{run.name}: {short}" if short else (run.name if run.name != "checkpoints" else path.stem))
    seen: Dict[str, int] = {}
    unique = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        unique.append(label if seen[label] == 1 else f"{label} ({seen[label]})")
    return unique


def find_checkpoints(cfg: DictConfig) -> List[Tuple[str, Path]]:
    """(label, path) of every checkpoint to compare, in order: ``ckpts``, then the multirun's jobs."""
    paths = [resolve_checkpoint_path(str(c)).resolve() for c in (plain(cfg.get("ckpts")) or [])]
    if cfg.get("multirun"):
        root = Path(str(cfg.multirun)).expanduser().resolve()
        if not root.is_dir():
            raise FileNotFoundError(f"multirun directory not found: {root}")

        def job_order(p: Path):
            name = p.parent.parent.name
            return (0, int(name), "") if name.isdigit() else (1, 0, name)

        jobs = sorted(root.glob(f"*/checkpoints/{cfg.checkpoint_name}"), key=job_order)
        if not jobs:
            raise FileNotFoundError(f"{root}: no */checkpoints/{cfg.checkpoint_name} (did the jobs finish?)")
        paths += jobs
    if not paths:
        raise ValueError("mvgformer-compare: nothing to compare; give ckpts=[...] and / or multirun=DIR")
    labels = plain(cfg.get("labels"))
    if labels:
        if len(labels) != len(paths):
            raise ValueError(f"labels: {len(labels)} given for {len(paths)} checkpoints")
        labels = [str(l) for l in labels]
    else:
        labels = make_labels(paths)
    return list(zip(labels, paths))


def comparison_table(
    results: Mapping[str, Mapping[str, float]], sets: Sequence[str], metrics: Sequence[str]
) -> Tuple[List[str], List[List[Any]]]:
    """Rows: (set, metric); columns: one per checkpoint label."""
    labels = list(results)
    header = ["set", "metric"] + labels
    rows = [[s, m] + [results[l].get(f"test/{s}/{m}") for l in labels] for s in sets for m in metrics]
    return header, rows


def _finish(fig, ax, metric: str, title: str, path: Path) -> Path:
    """The common end of the charts: metric axis (0-1 for ratios), title, legend, PNG."""
    import matplotlib.pyplot as plt

    ax.set_ylabel(metric)
    if metric.startswith(("ap", "recall", "pcp", "map")):
        ax.set_ylim(0, 1)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def group_over_seeds(
    results: Mapping[str, Mapping[str, float]], checkpoints: Sequence[Tuple[str, Path]]
) -> Tuple[Dict[str, Dict[str, float]], Dict[str, Dict[str, float]], Dict[str, int]]:
    """The checkpoints whose runs differ only in ``seed``, merged: (mean, sample std, count)
    per group label (the label without its job number and ``seed=``)."""
    from .summary import aggregate

    members: Dict[str, List[str]] = {}
    for label, _ in checkpoints:
        key = re.sub(r"\s*\bseed=\S+", "", re.sub(r"^\d+: ", "", label)).strip() or "all"
        members.setdefault(key, []).append(label)
    means: Dict[str, Dict[str, float]] = {}
    stds: Dict[str, Dict[str, float]] = {}
    for key, labels in members.items():
        names = sorted({k for l in labels for k in results[l]})
        stats = {k: aggregate([results[l].get(k) for l in labels]) for k in names}
        means[key] = {k: v[0] for k, v in stats.items()}
        stds[key] = {k: v[1] for k, v in stats.items()}
    return means, stds, {k: len(v) for k, v in members.items()}


def bar_chart(
    results: Mapping[str, Mapping[str, float]],
    sets: Sequence[str],
    metric: str,
    path: Path,
    title: str = "",
    errors: Optional[Mapping[str, Mapping[str, float]]] = None,
) -> Path:
    """Grouped bars: one group per set, one bar per checkpoint (error bars: ``errors``, e.g.
    the standard deviation over seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = list(results)
    width = 0.8 / max(1, len(labels))
    x = np.arange(len(sets))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(sets) + 2.5), 4.0), dpi=110)
    for i, label in enumerate(labels):
        values = [results[label].get(f"test/{s}/{metric}") for s in sets]
        values = [np.nan if v is None else v for v in values]
        yerr = None
        if errors is not None:
            yerr = [errors.get(label, {}).get(f"test/{s}/{metric}") for s in sets]
            yerr = [0.0 if e is None else e for e in yerr]
        bars = ax.bar(
            x + (i - (len(labels) - 1) / 2) * width,
            values,
            width,
            label=label[:40],
            yerr=yerr,
            capsize=3 if yerr else 0,
        )
        ax.bar_label(bars, fmt="%.2f", fontsize=6)
    ax.set_xticks(x)
    ax.set_xticklabels(sets, rotation=30 if len(sets) > 4 else 0, ha="right" if len(sets) > 4 else "center")
    ax.grid(axis="y", alpha=0.3)
    return _finish(fig, ax, metric, title or f"{metric} per evaluation set", path)


def views_chart(
    results: Mapping[str, Mapping[str, float]],
    set_views: Sequence[Tuple[str, int]],
    metric: str,
    path: Path,
    title: str = "",
) -> Path:
    """``metric`` against the number of cameras: one line per checkpoint over the given
    (set, number of views) pairs, e.g. CMU0ex3 ... CMU0ex7 of the generalization suite."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    pairs = sorted(set_views, key=lambda sv: sv[1])
    views = [v for _, v in pairs]
    fig, ax = plt.subplots(figsize=(5.0, 3.6), dpi=110)
    for label, m in results.items():
        values = [m.get(f"test/{s}/{metric}") for s, _ in pairs]
        ax.plot(views, [np.nan if v is None else v for v in values], marker="o", label=label[:40])
    ax.set_xticks(views)
    ax.set_xlabel("number of cameras")
    ax.grid(alpha=0.3)
    return _finish(fig, ax, metric, title or f"{metric} against the number of cameras", path)


def run(cfg: DictConfig) -> Dict[str, float]:
    """The Hydra task: evaluate every checkpoint, write the side-by-side table and the chart."""
    out = output_dir(cfg)
    checkpoints = find_checkpoints(cfg)
    results: Dict[str, Dict[str, float]] = {}
    for label, path in checkpoints:
        log.info("evaluating %s: %s", label, path)
        results[label] = evaluate_checkpoint(cfg, str(path), out / "runs" / f"{len(results):02d}")
    if not is_global_zero():
        return {}
    sets = list(build_suite_sets(cfg.suite, cfg.sources))
    metrics = list(plain(cfg.table_metrics))
    header, rows = comparison_table(results, sets, metrics)
    write_csv(out / "comparison.csv", header, rows)
    legend = "\n".join(f"- `{label}`: {path}" for label, path in checkpoints)
    text = (
        f"# Comparison on suite '{cfg.suite.get('name', '')}'\n\n{markdown_table(header, rows)}\n"
        f"Checkpoints:\n{legend}\n"
    )
    (out / "comparison.md").write_text(text)
    bar_chart(results, sets, str(cfg.chart_metric), out / "comparison.png")
    view_sets = [str(v) for v in (cfg.get("views_chart_sets") or []) if str(v) in sets]
    if view_sets:  # the metric against the number of cameras of these sets
        from .eval import _num_views

        specs = cfg.suite.sets
        pairs = [(name, _num_views(plain(specs[name]))) for name in view_sets]
        pairs = [(name, v) for name, v in pairs if v is not None]
        for metric in (plain(cfg.get("views_chart_metrics")) or [str(cfg.chart_metric)]) if pairs else []:
            views_chart(results, pairs, str(metric), out / f"comparison_views_{metric}.png")
    if cfg.get("group_seeds"):  # the runs that differ only in seed: mean +- std, error bars
        means, stds, counts = group_over_seeds(results, checkpoints)
        g_header = ["set", "metric"] + [f"{k} (n={counts[k]})" for k in means]
        g_rows = [
            [s, m]
            + [
                None
                if means[k].get(f"test/{s}/{m}") is None
                else f"{means[k][f'test/{s}/{m}']:.4g}"
                + ("" if stds[k].get(f"test/{s}/{m}") is None else f" +- {stds[k][f'test/{s}/{m}']:.2g}")
                for k in means
            ]
            for s in sets
            for m in metrics
        ]
        write_csv(out / "comparison_seeds.csv", g_header, g_rows)
        seeds_text = f"# Over seeds: mean +- sample std (n - 1)\n\n{markdown_table(g_header, g_rows)}\n"
        (out / "comparison_seeds.md").write_text(seeds_text)
        bar_chart(means, sets, str(cfg.chart_metric), out / "comparison_seeds.png", errors=stds)
        text += "\n" + seeds_text
    flat = {f"{label}/{k}": v for label, m in results.items() for k, v in m.items()}
    write_json(out / "metrics.json", flat)
    echo(text)
    return flat


def main() -> None:
    """Console-script entry point (``mvgformer-compare``)."""
    hydra_app("compare", run)


if __name__ == "__main__":
    main()
