"""Every named controller on the same case and world: one table, two files and one figure.

The table's columns are the comparison metrics of :mod:`hybridctl.studies.metrics`, measured in
the world the plant simulated (:meth:`hybridctl.results.result.SimulationResult.world_metrics`): the
tool-point error on the true surface and the normal-force error of the true contact force, max
and RMS; max |Φ| of a bilateral contact or the penetration of a unilateral one; the time out of
contact (for a bilateral contact, where the surface pulls); torque RMS; chattering as the
torque's power above 50 Hz; and the cost of a step (the run's wall time over its steps). A
controller whose run stops is listed with the reason.
"""

from __future__ import annotations

import contextlib
import json
import logging
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from hybridctl.children import SharedWork, end_child, fork_helper
from hybridctl.exceptions import SimulationDiverged
from hybridctl.results.result import SimulationResult
from hybridctl.scenarios.base import Scenario
from hybridctl.studies.metrics import METRICS, comparison_metrics
from hybridctl.world.spec import World

__all__ = ["COLUMNS", "ComparisonRow", "compare", "write_comparison"]

logger = logging.getLogger(__name__)

COLUMNS: dict[str, tuple[str, str]] = {
    "tool_error_max": ("tool max", "mm"),
    "tool_error_rms": ("tool RMS", "mm"),
    "force_error_max": ("force max", "N"),
    "force_error_rms": ("force RMS", "N"),
    "phi_max": ("|Φ| or penetration max", "m"),
    "out_of_contact": ("out of contact", "s"),
    "torque_rms": ("τ RMS", "N·m"),
    "chattering": ("τ > 50 Hz", "(N·m)²"),
    "step_us": ("cost/step", "µs"),
}
"""The table's columns: (heading, unit) by key."""


class ComparisonRow(NamedTuple):
    """One controller's line of the table."""

    controller: str
    """Its name in :data:`hybridctl.registry.CONTROLLERS`."""
    metrics: dict[str, float]
    """The values of :data:`COLUMNS` (tool errors in mm); empty for a run that stopped."""
    stopped: str | None
    """Why the run stopped (None: it ran to the end)."""
    result: SimulationResult | None
    """The run (None where it stopped)."""


def compare(
    build: Callable[[str], Scenario],
    controllers: Sequence[str],
    *,
    t_from: float,
    world: World | None = None,
    announce: Callable[[str], None] | None = None,
    runs_into: Path | None = None,
) -> list[ComparisonRow]:
    """Run ``build(name)`` for every controller name, in ``world``, and measure each run.

    ``announce`` receives one line as each controller starts (its warm-up, which compiles a law
    met for the first time, is timed apart from the measured run) and one as it ends. With
    ``runs_into`` every run also writes its outputs into ``runs_into/<controller>/``
    (:func:`hybridctl.results.outputs.run_scenario`, without a replay)."""
    say = announce or (lambda line: None)
    rows = []
    with contextlib.ExitStack() as stack:
        drawers = None
        if runs_into is not None:
            from hybridctl.results.outputs import DRAWERS, FigureDrawers

            drawers = stack.enter_context(FigureDrawers.started(DRAWERS))
        locks = stack.enter_context(tempfile.TemporaryDirectory(prefix="hybridctl-compare-"))
        warm_ups = SharedWork(Path(locks), len(controllers))
        helper = fork_helper(
            lambda: warm_ups.help(lambda index: build(controllers[index]).warm_up(world))
        )
        try:
            for index, name in enumerate(controllers):
                label = f"[{index + 1}/{len(controllers)}] {name}"
                folder = None if runs_into is None else runs_into / name
                scenario = build(name)
                say(f"{label}: preparing (a law met for the first time is compiled now)")
                started = time.perf_counter()
                warm_ups.take(index, lambda scenario=scenario: scenario.warm_up(world))
                prepared = time.perf_counter() - started
                run = _Measured(scenario, name, label, folder, drawers, prepared)
                rows.append(_compare_one(run, t_from, world, say))
        finally:
            end_child(helper)
    return rows


class _Measured(NamedTuple):
    """One controller's run of :func:`compare`, after its warm-up."""

    scenario: Scenario
    name: str
    label: str
    """How the lines :func:`compare` announces name it (``[2/10] smc``)."""
    folder: Path | None
    """Where its outputs are written (None: nowhere)."""
    drawers: Any
    """The comparison's :class:`~hybridctl.results.outputs.FigureDrawers`, which draw the
    figures of every run it writes (started once, with pyplot loaded once); None where it
    writes none, or where processes cannot be forked."""
    prepared: float
    """How long its warm-up took [s]."""


def _compare_one(
    run: _Measured, t_from: float, world: World | None, say: Callable[[str], None]
) -> ComparisonRow:
    """One controller's row of :func:`compare`, its outputs written into ``run.folder`` where
    one is given."""
    scenario, name, label, folder = run.scenario, run.name, run.label, run.folder
    started = time.perf_counter()
    try:
        if folder is None:
            result = scenario.run(progress=False, world=world)
        else:
            from hybridctl.results.outputs import run_scenario

            outcome = run_scenario(
                scenario, folder, replay=False, progress=False, world=world, drawers=run.drawers
            )
            result = outcome.result
    except SimulationDiverged as error:
        say(f"{label}: the run stopped: {error}")
        return ComparisonRow(name, {}, str(error), None)
    wall = time.perf_counter() - started  # with its outputs, where it writes them
    simulated_in = float(result.metadata.get("wall_time_s", wall))  # the run alone
    say(
        f"{label}: {result.t[-1]:g} s simulated in {simulated_in:.1f} s "
        f"(after {run.prepared:.1f} s of preparation)"
    )
    metrics = comparison_metrics(scenario, result, t_from)
    values = {key: float(metrics[key]) for key in COLUMNS if key in METRICS}
    for key in ("tool_error_max", "tool_error_rms"):
        values[key] *= 1e3
    values["step_us"] = simulated_in / len(result) * 1e6
    return ComparisonRow(name, values, None, result)


def table(rows: Sequence[ComparisonRow]) -> str:
    """The rows as a Markdown table (pandas ``to_markdown``)."""
    import pandas as pd

    headings = ["controller"] + [f"{title} [{unit}]" for title, unit in COLUMNS.values()]
    cells = []
    for row in rows:
        if row.stopped is not None:
            reason = row.stopped.split(":", 1)[0]
            cells.append([row.controller, f"stopped: {reason}"] + [""] * (len(COLUMNS) - 1))
        else:
            cells.append([row.controller] + [f"{row.metrics[key]:.4g}" for key in COLUMNS])
    frame = pd.DataFrame(cells, columns=headings)
    return frame.to_markdown(index=False, disable_numparse=True)


def write_comparison(
    rows: Sequence[ComparisonRow], out: Path, settings: dict[str, Any]
) -> list[Path]:
    """``comparison.json``, ``comparison.md`` and ``comparison_force.png`` (every controller's
    normal push against the commanded one) into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    data = {
        "settings": settings,
        "columns": {key: {"title": title, "unit": unit} for key, (title, unit) in COLUMNS.items()},
        "rows": [
            {"controller": row.controller, "stopped": row.stopped, **row.metrics} for row in rows
        ],
    }
    json_path, md_path, figure_path = (
        out / "comparison.json",
        out / "comparison.md",
        out / "comparison_force.png",
    )
    json_path.write_text(json.dumps(data, indent=2) + "\n")
    md_path.write_text(table(rows) + "\n")
    figure, axes = plt.subplots(figsize=(8, 4))
    reference_drawn = False
    for row in rows:
        if row.result is None:
            continue
        result = row.result
        if not reference_drawn:
            axes.plot(result.t, -result.lam_d[:, 0], "k--", lw=1.2, label="commanded")
            reference_drawn = True
        axes.plot(result.t, -result.lam[:, 0], lw=0.8, label=row.controller)
    axes.set_xlabel("t [s]")
    axes.set_ylabel("−λ [N] (the surface's push where ∇φ points to the tool)")
    axes.set_title("contact force of every controller")
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(figure_path, dpi=120)
    plt.close(figure)
    return [json_path, md_path, figure_path]
