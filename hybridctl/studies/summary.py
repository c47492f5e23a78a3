"""A study's summary: figures of each metric against each axis, and ``report.md``.

For each axis, one figure ``figures/<axis>.png``: a row per metric, a column per controller
(one panel when the axis is the controller itself); a discrete axis (a list of strings, lists,
or at most :data:`DISCRETE_AT_MOST` numbers) as box plots per value, a continuous one as a
scatter of the trials with their running median. Only trials of status ``ok`` are drawn.
``report.md`` has the counts per status, the median and the worst case of each metric per
controller (worst = largest: every metric is an error, a violation or an effort), the trial of
each worst case, how often each claim held, and the failed trials with their messages.

The figures are drawn on matplotlib's Agg canvas (files only, no pyplot state).
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from hybridctl.studies.exceptions import StudyError
from hybridctl.studies.metrics import METRICS
from hybridctl.studies.results import ResultStore
from hybridctl.validation import is_number

__all__ = ["DISCRETE_AT_MOST", "Summary", "summarize"]

DISCRETE_AT_MOST = 12
"""A numeric grid axis of at most this many values is drawn as box plots."""


class Summary(NamedTuple):
    """The files :func:`summarize` wrote."""

    report: Path
    figures: list[Path]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "axis"


def _format(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return "—" if not math.isfinite(float(value)) else f"{float(value):.3g}"
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(_format(v) for v in value) + "]"
    return str(value)


def _label(value: Any) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return _format(value) if not isinstance(value, str) else value


def _finite(series: pd.Series) -> pd.Series:
    values = pd.to_numeric(series, errors="coerce")
    return values[np.isfinite(values.to_numpy(dtype=float))]


def _is_discrete(values: pd.Series, grid: bool) -> bool:
    sample = values.dropna()
    if not len(sample):
        return True
    if not all(is_number(v) for v in sample):
        return True
    return grid and sample.nunique() <= DISCRETE_AT_MOST


def _axis_figure(
    table: pd.DataFrame,
    column: str,
    described: dict[str, Any],
    metrics: Sequence[str],
    path: Path,
) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    by_controller = column not in ("controller.name", "controller")
    controllers = sorted(table["controller"].astype(str).unique()) if by_controller else ["all"]
    discrete = _is_discrete(table[column], "values" in described)
    logarithmic = described.get("distribution") == "log-uniform"
    every = list(dict.fromkeys(_label(v) for v in table[column].dropna()))
    failed = table["status"] != "ok"
    failed_rows = table[failed]
    table = table[~failed]
    figure = Figure(figsize=(3.4 * len(controllers), 2.1 * len(metrics)), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(len(metrics), len(controllers), squeeze=False, sharex="col")
    for col, controller in enumerate(controllers):
        rows = (
            table if controller == "all" else table[table["controller"].astype(str) == controller]
        )
        for row, metric in enumerate(metrics):
            axis = axes[row][col]
            values = pd.to_numeric(rows[metric], errors="coerce")
            keep = np.isfinite(values.to_numpy(dtype=float))
            x, y = rows[column][keep], values[keep].to_numpy(dtype=float)
            if discrete:
                labels = every
                groups = [
                    y[np.array([_label(v) == label for v in x], dtype=bool)] for label in labels
                ]
                mine = (
                    failed_rows[failed_rows["controller"].astype(str) == controller]
                    if by_controller
                    else failed_rows
                )
                ticks = []
                for label in labels:
                    lost = int(sum(_label(v) == label for v in mine[column]))
                    ticks.append(f"{label}\n({lost} failed)" if lost else label)
                axis.boxplot([g if len(g) else [np.nan] for g in groups], showfliers=True)
                axis.set_xticks(range(1, len(ticks) + 1), ticks)
                axis.tick_params(axis="x", labelrotation=30, labelsize=7)
            else:
                xs = x.to_numpy(dtype=float)
                axis.scatter(xs, y, s=8, alpha=0.6)
                if logarithmic:
                    axis.set_xscale("log")
                if len(xs) >= 4:
                    order = np.argsort(xs)
                    edges = np.quantile(xs, np.linspace(0, 1, min(8, len(xs) // 2) + 1))
                    centres, medians = [], []
                    for low, high in itertools.pairwise(edges):
                        inside = (xs[order] >= low) & (xs[order] <= high)
                        if inside.any():
                            centres.append(float(np.median(xs[order][inside])))
                            medians.append(float(np.median(y[order][inside])))
                    axis.plot(centres, medians, color="C3", linewidth=1.5, label="median")
            if len(y) and (y > 0).all() and y.max() > 100 * y.min():
                axis.set_yscale("log")
            if col == 0:
                axis.set_ylabel(
                    f"{metric}\n[{METRICS[metric].unit}]" if metric in METRICS else metric,
                    fontsize=8,
                )
            if row == 0:
                axis.set_title(controller if by_controller else column, fontsize=9)
            if row == len(metrics) - 1:
                axis.set_xlabel(column, fontsize=8)
            axis.tick_params(labelsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    return path


def _markdown(frame: pd.DataFrame) -> list[str]:
    """A table's Markdown lines, its cells formatted by :func:`_format` (pandas ``to_markdown``)."""
    return frame.map(_format).to_markdown(index=False, disable_numparse=True).splitlines()


def _medians_table(ok: pd.DataFrame, metrics: Sequence[str]) -> list[str]:
    values = ok[["controller", *metrics]].copy()
    values["controller"] = values["controller"].astype(str)
    for metric in metrics:
        values[metric] = pd.to_numeric(values[metric], errors="coerce").where(
            lambda column: np.isfinite(column.to_numpy(dtype=float))
        )
    statistics = values.groupby("controller")[list(metrics)].agg(["median", "max"])
    frame = pd.DataFrame(
        {
            "metric": list(metrics),
            "unit": [METRICS[m].unit if m in METRICS else "" for m in metrics],
        }
    )
    for controller in statistics.index:
        for statistic, label in (("median", "median"), ("max", "worst")):
            frame[f"{controller} {label}"] = [
                statistics.loc[controller, (m, statistic)] for m in metrics
            ]
    return _markdown(frame)


def _worst_trials(ok: pd.DataFrame, metrics: Sequence[str], columns: Sequence[str]) -> list[str]:
    rows = []
    for metric in metrics:
        values = pd.to_numeric(ok[metric], errors="coerce")
        if not np.isfinite(values.to_numpy(dtype=float)).any():
            continue
        worst = ok.loc[values.idxmax()]
        rows.append(
            {
                "metric": metric,
                "worst": worst[metric],
                "trial": worst["trial_id"],
                "controller": worst["controller"],
                **{column: worst[column] for column in columns},
            }
        )
    header = ["metric", "worst", "trial", "controller", *columns]
    return _markdown(pd.DataFrame(rows, columns=header))


def _claims_table(ok: pd.DataFrame, described: dict[str, dict[str, str]]) -> list[str]:
    judged = [
        c
        for c in ok.columns
        if c.startswith("claim_") and c.endswith("_holds") and ok[c].notna().any()
    ]
    if not judged:
        return []
    verdicts = ok[["controller", *judged]].copy()
    verdicts["controller"] = verdicts["controller"].astype(str)
    grouped = verdicts.groupby("controller")[judged]
    held = grouped.agg(lambda v: int(v.dropna().astype(bool).sum()))
    counted = grouped.count()
    rows = []
    for column in judged:
        key = column.removesuffix("_holds")
        about = described.get(key, {})
        rows.append(
            {
                "claim": about.get("name", key.removeprefix("claim_").replace("_", " ")),
                "claimed": about.get("claimed", ""),
                **{
                    controller: f"{held.loc[controller, column]}/{counted.loc[controller, column]}"
                    if counted.loc[controller, column]
                    else "—"
                    for controller in held.index
                },
            }
        )
    return _markdown(pd.DataFrame(rows))


def _failed_trials(failed: pd.DataFrame, columns: Sequence[str]) -> list[str]:
    rows = []
    for _, row in failed.iterrows():
        message = str(row["message"])
        rows.append(
            {
                "trial": row["trial_id"],
                "status": row["status"],
                **{column: row[column] if column in row else "—" for column in columns},
                "message": message if len(message) <= 200 else message[:197] + "…",
            }
        )
    frame = pd.DataFrame(rows, columns=["trial", "status", *columns, "message"])
    frame["message"] = frame["message"].str.replace("|", "\\|", regex=False)
    return _markdown(frame)


def summarize(
    out: str | Path,
    table: pd.DataFrame | None = None,
    metrics: Sequence[str] | None = None,
    figures: bool = True,
) -> Summary:
    """Write ``report.md`` and the figures of a study's output folder.

    Args:
        out: the study's output folder (its ``study.json`` says the axes).
        table: the results table (read from ``out`` when None).
        metrics: the metrics to draw and tabulate (every one of :data:`METRICS` with a value
            by default).
        figures: draw the figures (the report alone otherwise).

    Raises:
        StudyError: the folder holds no study.
    """
    store = ResultStore(out)
    if not store.manifest.is_file():
        raise StudyError(f"{out} holds no study (no study.json)")
    manifest = json.loads(store.manifest.read_text(encoding="utf-8"))
    described = manifest.get("study", {})
    axes: dict[str, dict[str, Any]] = described.get("axes", {})
    columns = [f"{p}:scale" if a.get("scale") else p for p, a in axes.items()]
    table = store.table() if table is None else table
    if not len(table):
        raise StudyError(f"{out} holds no finished trial yet")
    ok = table[table["status"] == "ok"]
    chosen = [m for m in (metrics or list(METRICS)) if m in table.columns and len(_finite(ok[m]))]
    paths: list[Path] = []
    if figures and len(ok) and chosen:
        for column, axis in zip(columns, axes.values(), strict=True):
            if column in ok.columns:
                paths.append(
                    _axis_figure(
                        table,
                        column,
                        axis,
                        chosen,
                        store.out / "figures" / f"{_slug(column)}.png",
                    )
                )
    counts = table["status"].value_counts()
    lines = [
        f"# Study `{described.get('name', '?')}`",
        "",
        described.get("description", "") or "",
        "",
        f"Scenario `{described.get('scenario')}`, {len(table)} trials: "
        + ", ".join(f"{int(counts.get(s, 0))} {s}" for s in ("ok", "diverged", "error"))
        + f"; metrics over t ≥ {_format(manifest.get('t_from'))} s; "
        f"trial wall time {_format(float(table['wall_time_s'].sum()))} s in all.",
        "",
        "## Axes",
        "",
        *_markdown(
            pd.DataFrame(
                [(f"`{p}`", json.dumps(a)) for p, a in axes.items()]
                + [(f"`{p}` (fixed)", json.dumps(v)) for p, v in described.get("set", {}).items()],
                columns=["axis", "values"],
            )
        ),
        "",
    ]
    if len(ok) and chosen:
        lines += [
            "## Medians and worst cases (trials of status ok)",
            "",
            *_medians_table(ok, chosen),
            "",
            "## Worst trial of each metric",
            "",
            *_worst_trials(ok, chosen, [c for c in columns if c in ok.columns]),
            "",
        ]
        claims = _claims_table(ok, store.claims())
        if claims:
            lines += ["## Claims held (trials of status ok)", "", *claims, ""]
    failed = table[table["status"] != "ok"]
    if len(failed):
        lines += ["## Failed trials", "", *_failed_trials(failed, columns), ""]
    if paths:
        lines += ["## Figures", ""]
        lines += [f"![{p.stem}](figures/{p.name})" for p in paths]
        lines.append("")
    report = store.out / "report.md"
    report.write_text("\n".join(lines), encoding="utf-8")
    return Summary(report, paths)
