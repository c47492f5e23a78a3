"""Reports of a run: the figures as PNG, the claims table, ``metrics.json``.

Figures (:func:`scenario_figures`, what a run writes): a task-space scenario (its controller
follows a :class:`~hybridctl.references.task_space.TaskSpaceReference`: ``ur5-plane`` …) is shown by
what it is about: the tool point's path on the surface against its reference, in the surface's
own 2-D coordinates (:func:`surface_coordinates`), the tracking error [mm], and the normal force
of the surface on the tool [N] (:func:`plot_tool_path`, :func:`plot_normal_force`); any other run
by the paper's Fig. 2 (joint tracking) and Fig. 3 (contact force). A run whose constraint holds
an orientation (rows whose λ is a torque: a pad held flat) also gets ``fig5_orientation.png``
(:func:`plot_orientation`): each torque row's λ against λ_d [N·m] and each orientation's angle
error θ = 2 atan(|Φ|/2) [rad].

A run in a world (:mod:`hybridctl.world`) is measured in the true world: its claims table gets
the rows of :func:`world_claims` (:meth:`~hybridctl.results.result.SimulationResult.world_metrics`:
the tool point on the true surface, the normal force of the logged contact force, penetration or
|Φ|, time out of contact, impacts, peak torque against its limit; :func:`run_claims`), and its
task-space figures show the true arm's tool point, the reference carried onto the true surface,
the true contact force, and the time out of contact shaded.
"""

from __future__ import annotations

import functools
import io
import json
import logging
import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from constraints import (
    Constraint,
    Cylinder,
    InvalidConstraint,
    Plane,
    Sphere,
    Surface,
    SurfaceConstraint,
    tool_point,
)
from hybridctl.results.result import LearnedCompensation, SimulationResult
from hybridctl.scenarios.base import Claim, Scenario

if TYPE_CHECKING:
    import matplotlib.pyplot as plt

__all__ = [
    "FIGURE_FILES",
    "Curve",
    "Figure",
    "Panel",
    "SurfaceCoordinates",
    "TaskSeries",
    "TimeFigure",
    "claims_table",
    "claims_window",
    "curve",
    "draw_time_figure",
    "force_tracking_figure",
    "joint_tracking_figure",
    "load_pyplot",
    "orientation_figure",
    "plot_force_tracking",
    "plot_joint_tracking",
    "plot_normal_force",
    "plot_orientation",
    "plot_tool_path",
    "rank_loss_spans",
    "run_claims",
    "scenario_figures",
    "surface_coordinates",
    "task_series",
    "world_claims",
    "write_metrics",
]

logger = logging.getLogger(__name__)

FIGURE_FILES = (
    "fig2_joint*_tracking.png",
    "fig2_tool_path.png",
    "fig3_force_tracking.png",
    "fig4_learned_torque.png",
    "fig5_orientation.png",
)
"""Names (glob patterns) of the figures :func:`scenario_figures` may write."""


def _envelope(t: np.ndarray, y: np.ndarray, bins: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """Min/max envelope of y over ``bins`` time bins: what a plot of every sample shows
    (chattering bands included) with 2·bins points instead of len(t)."""
    if len(t) <= 2 * bins:
        return t, y
    edges = np.linspace(0, len(t), bins + 1).astype(int)
    low = np.minimum.reduceat(y, edges[:-1])
    high = np.maximum.reduceat(y, edges[:-1])
    times = np.repeat(t[edges[:-1]], 2)
    values = np.empty(2 * bins)
    values[0::2], values[1::2] = low, high
    return times, values


class Curve(NamedTuple):
    """One line of a time-series panel: its min/max envelope (:func:`_envelope`, at most
    6000 points whatever the run's length) and its style."""

    t: np.ndarray
    y: np.ndarray
    style: str
    width: float
    label: str


def curve(t: np.ndarray, y: np.ndarray, style: str, width: float, label: str) -> Curve:
    """The :class:`Curve` of y (N,) over t (N,) [s]."""
    return Curve(*_envelope(t, y), style, width, label)


class Panel(NamedTuple):
    """A panel of a time-series figure."""

    curves: tuple[Curve, ...]
    ylabel: str
    title: str
    ylim: tuple[float, float] | None = None


class TimeFigure(NamedTuple):
    """A figure of two stacked panels over time, as the run computes it and a drawer draws it
    (:func:`draw_time_figure`): a few thousand points, whatever the run's length, so that it
    pickles to a drawing process in a fraction of a millisecond (a 10 s paper run's log is
    21 MB)."""

    top: Panel
    bottom: Panel
    shaded: tuple[tuple[float, float], ...] = ()
    """The spans [s] shaded grey in both panels (the rank-loss windows)."""
    shaded_label: str = ""


def rank_loss_spans(
    result: SimulationResult, threshold: float | None
) -> tuple[tuple[tuple[float, float], ...], str]:
    """The spans [s] where σ_min(J_b) < ``threshold`` (the crossings the force metrics leave
    out) and their legend label; none where ``threshold`` is None."""
    if threshold is None:
        return (), ""
    spans = _spans(result.t, result.sigma_min < threshold)
    return spans, f"rank loss, σ_min(J_b) < {threshold:g}: left out of the force metrics"


def _spans(t: np.ndarray, mask: np.ndarray) -> tuple[tuple[float, float], ...]:
    """The spans (first and last time [s]) of ``t`` (N,) where ``mask`` (N,) holds."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return tuple(
        (float(t[start]), float(t[stop - 1]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True)
    )


def draw_time_figure(figure: TimeFigure, path: str | Path) -> Path:
    """Draw ``figure`` as a PNG at ``path``: each panel's curves, the shaded spans labelled once
    per panel, grids and legends."""
    drawn, top, bottom = _two_panels()
    for axis, panel in ((top, figure.top), (bottom, figure.bottom)):
        for line in panel.curves:
            axis.plot(line.t, line.y, line.style, lw=line.width, label=line.label)
        _shade(axis, figure.shaded, figure.shaded_label, color="0.85")
        axis.set_ylabel(panel.ylabel)
        axis.set_title(panel.title)
        if panel.ylim is not None:
            axis.set_ylim(*panel.ylim)
        axis.grid(alpha=0.3)
        axis.legend(loc="upper right")
    bottom.set_xlabel("t [s]")
    return _save(drawn, path)


def _plot(axis: plt.Axes, t: np.ndarray, y: np.ndarray, style: str, **kwargs: Any) -> None:
    axis.plot(*_envelope(t, y), style, **kwargs)


def _shade(axis: Any, spans: Sequence[tuple[float, float]], label: str, **style: Any) -> None:
    """Shade each span [s], ``label`` on the first one only (one legend entry)."""
    for number, (start, stop) in enumerate(spans):
        axis.axvspan(start, stop, lw=0, zorder=0, label=label if number == 0 else None, **style)


def load_pyplot() -> Any:
    """matplotlib's pyplot on the file-only Agg backend, imported on first use (it is slow to
    import, and only figure-drawing code needs it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def warm_up_drawing() -> None:
    """Draw and discard a small two-panel figure like the run's (mathtext legend, grid, shaded
    span, PNG): the first figure a process draws also loads matplotlib's fonts, its mathtext
    parser and its text-layout caches, which a figure drawer
    (:class:`hybridctl.results.outputs.FigureDrawers`) does while the run sets up and
    simulates."""
    figure, top, bottom = _two_panels()
    for axis in (top, bottom):
        axis.plot([0.0, 1.0], [0.0, 1.0], "r--", lw=1.5, label=r"$\dot q_{d1}$")
        axis.axvspan(0.2, 0.3, color="0.85", lw=0, zorder=0)
        axis.set_title("warm-up")
        axis.set_ylabel("angle [rad]")
        axis.grid(alpha=0.3)
        axis.legend(loc="upper right")
    bottom.set_xlabel("t [s]")
    figure.savefig(io.BytesIO(), format="png", dpi=120)
    load_pyplot().close(figure)


def _two_panels() -> tuple[Any, Any, Any]:
    """A figure with two stacked panels sharing the time axis."""
    figure, (top, bottom) = load_pyplot().subplots(
        2, 1, figsize=(8, 6), sharex=True, constrained_layout=True
    )
    return figure, top, bottom


def joint_tracking_figure(
    result: SimulationResult, *, joint: int = 0, rank_loss_window: float | None = None
) -> TimeFigure:
    """Fig. 2 of the paper: joint ``joint``'s angle and angular velocity against their
    references, the rank-loss windows below ``rank_loss_window`` shaded."""
    t = result.t
    q, q_d = result.q, result.q_d
    if q.shape[1] != result.v.shape[1]:  # continuous joints: their angles, not (cos, sin)
        robot = result.rebuild_robot()
        q = robot.unwrapped_coordinates(q)
        q_d = (
            robot.unwrapped_coordinates(q_d) if np.isfinite(q_d).all() else np.full(q.shape, np.nan)
        )
    n = joint + 1
    angle = Panel(
        (
            curve(t, q_d[:, joint], "r--", 1.5, f"$q_{{d{n}}}$"),
            curve(t, q[:, joint], "b", 1.0, f"$q_{n}$"),
        ),
        "angle [rad]",
        f"Joint {n}: angle tracking",
    )
    rate = Panel(
        (
            curve(t, result.v_d[:, joint], "r--", 1.5, rf"$\dot q_{{d{n}}}$"),
            curve(t, result.v[:, joint], "b", 1.0, rf"$\dot q_{n}$"),
        ),
        "angular velocity [rad/s]",
        f"Joint {n}: angular-velocity tracking",
    )
    return TimeFigure(angle, rate, *rank_loss_spans(result, rank_loss_window))


def plot_joint_tracking(
    result: SimulationResult,
    path: str | Path,
    *,
    joint: int = 0,
    rank_loss_window: float | None = None,
) -> Path:
    """Fig. 2 of the paper (:func:`joint_tracking_figure`) as a PNG at ``path``."""
    figure = joint_tracking_figure(result, joint=joint, rank_loss_window=rank_loss_window)
    return draw_time_figure(figure, path)


def force_tracking_figure(
    result: SimulationResult, *, rank_loss_window: float | None = None
) -> TimeFigure:
    """Fig. 3 of the paper: contact force λ against λ_d, and the force error.

    The force axis is limited to the range the force takes outside the shaded rank-loss windows
    (where λ grows like 1/σ_min); the full range is in the result files.
    """
    t = result.t
    e = result.lam[:, 0] - result.lam_d[:, 0]
    force_limits = error_limits = None
    if rank_loss_window is not None:
        regular = result.sigma_min >= rank_loss_window
        if regular.any():
            span = np.abs(result.lam[regular, 0]).max() * 1.2 + 1.0
            limit = np.abs(e[regular]).max() * 1.2 + 1e-3
            force_limits, error_limits = (-span, span), (-limit, limit)
    force = Panel(
        (
            curve(t, result.lam_d[:, 0], "r--", 1.5, r"$\lambda_d$"),
            curve(t, result.lam[:, 0], "b", 0.8, r"$\lambda$"),
        ),
        "contact force [N]",
        "Contact force tracking",
        force_limits,
    )
    error = Panel(
        (curve(t, e, "k", 0.8, r"$e_\lambda = \lambda - \lambda_d$"),),
        "force error [N]",
        "Contact force tracking error",
        error_limits,
    )
    return TimeFigure(force, error, *rank_loss_spans(result, rank_loss_window))


def plot_force_tracking(
    result: SimulationResult, path: str | Path, *, rank_loss_window: float | None = None
) -> Path:
    """Fig. 3 of the paper (:func:`force_tracking_figure`) as a PNG at ``path``."""
    return draw_time_figure(force_tracking_figure(result, rank_loss_window=rank_loss_window), path)


def _format(value: float) -> str:
    if not np.isfinite(value):
        return str(value)
    if value == int(value) and abs(value) < 1e6:
        return f"{int(value)}"
    return f"{value:.3g}" if abs(value) >= 1e-3 and abs(value) < 1e4 else f"{value:.3e}"


TABLE_WIDTH = 100
"""The width [characters] the claims table fits in."""

_HOW_WIDTH = 30
"""The narrowest "how" column kept beside the cells; narrower, it goes under each row."""


def claims_table(claims: Sequence[Claim]) -> str:
    """The claims as a plain-text table of :data:`TABLE_WIDTH` columns: claim, what the run
    measured, whether it holds, and how it was measured (beside the row, or under it)."""
    rows = [("quantity", "claimed", "measured", "holds", "how")]
    for claim in claims:
        verdict = claim.verdict or (
            "—" if claim.holds is None else ("yes" if claim.holds else "NO")
        )
        rows.append(
            (
                claim.name,
                claim.claimed,
                f"{_format(claim.measured)} {claim.unit}",
                verdict,
                claim.note,
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    offset = sum(widths) + 2 * len(widths)
    beside = TABLE_WIDTH - offset >= _HOW_WIDTH  # "how" beside the cells, or under them
    lines = []
    for index, row in enumerate(rows):
        cells = "  ".join(cell.ljust(w) for cell, w in zip(row[:4], widths, strict=True))
        if beside:
            how = textwrap.wrap(row[4], TABLE_WIDTH - offset) or [""]
            lines.append((cells + "  " + how[0]).rstrip())
            lines.extend(" " * offset + line for line in how[1:])
        else:
            lines.append(cells.rstrip())
            if index > 0 and row[4]:
                lines.extend(textwrap.wrap(row[4], TABLE_WIDTH, initial_indent="    ",
                                           subsequent_indent="    "))  # fmt: skip
        if index == 0:
            rule = "  ".join("-" * w for w in widths)
            lines.append(rule + "  " + "-" * 3 if beside else rule)
    return "\n".join(lines)


def claims_window(scenario: Scenario, result: SimulationResult) -> float:
    """Where a scenario's claims are measured from [s]: a scenario file's ``[claims] t_from``
    (1 s by default; 0 when the run ends before it, as the file's own claims do), the paper's
    0.2 s otherwise."""
    spec = scenario.settings.get("spec")
    if not isinstance(spec, Mapping):
        return 0.2
    t_from = float((spec.get("claims") or {}).get("t_from", 1.0))
    return t_from if t_from < float(result.t[-1]) else 0.0


def world_claims(
    result: SimulationResult,
    t_from: float,
    *,
    sigma_at_least: float = 0.0,
    constraint: Constraint | None = None,
    bounds: Mapping[str, Any] | None = None,
) -> list[Claim]:
    """The rows a run in a world adds to its claims table, measured in the true world
    (:meth:`~hybridctl.results.result.SimulationResult.world_metrics`); none for a run without one.

    Args:
        result: the run.
        t_from: start of the window [s].
        sigma_at_least: σ_min(J_b) below which the force error leaves samples out.
        constraint: the plant's constraint (true arm and surfaces); rebuilt when None.
        bounds: a scenario file's ``[claims]`` (``position_mm``, ``force_N``): the bounds its
            tool and force claims hold the true world to.
    """
    if not result.had_world:
        return []
    metrics = result.world_metrics(t_from, sigma_at_least, constraint=constraint)
    note = f"t ≥ {t_from:g} s"
    unilateral = not result.two_sided
    ratio = metrics.peak_torque_ratio
    saturated = bool(np.isfinite(ratio) and ratio >= 1.0 - 1e-9)  # clamped: at the limit
    bounds = bounds or {}

    def bound(key: str, value: float, unit: str) -> tuple[str, bool | None]:
        if bounds.get(key) is None:
            return "—", None
        return f"≤ {bounds[key]} {unit}", bool(value <= float(bounds[key]))

    tool_claimed, tool_holds = bound("position_mm", metrics.tool_error_max * 1e3, "mm")
    force_claimed, force_holds = bound("force_N", metrics.force_error_max, "N")
    orientation = []
    if np.isfinite(metrics.orientation_error_max):
        degrees = np.degrees(metrics.orientation_error_max)
        claimed, holds = bound("orientation_deg", degrees, "deg")
        orientation = [
            Claim(
                "orientation error on the true surface",
                claimed,
                degrees,
                "deg",
                holds,
                "max θ, the held axis to the true surface's normal (or the rotation to its "
                f"target), θ = 2 arctan(‖Φ‖/2), {note}",
                kind="orientation",
            ),
            Claim(
                "orientation RMS error on the true surface",
                "—",
                np.degrees(metrics.orientation_error_rms),
                "deg",
                None,
                note,
            ),
        ]
    return [
        Claim(
            "tool-point error on the true surface",
            tool_claimed,
            metrics.tool_error_max * 1e3,
            "mm",
            tool_holds,
            f"max ‖Π(x(q)) − Π(x_nom(q_d))‖, the reference carried onto the true surface, {note}",
            kind="tool",
        ),
        Claim(
            "tool-point RMS error on the true surface",
            "—",
            metrics.tool_error_rms * 1e3,
            "mm",
            None,
            note,
        ),
        Claim(
            "normal force error (true contact force)",
            force_claimed,
            metrics.force_error_max,
            "N",
            force_holds,
            f"max |F_n − F_d|, F_n the contact force along the true outward normal, {note}",
            kind="force",
        ),
        Claim(
            "normal force RMS error (true contact force)",
            "—",
            metrics.force_error_rms,
            "N",
            None,
            note,
        ),
        *orientation,
        Claim(
            "penetration" if unilateral else "|Φ| on the true surface",
            "—",
            metrics.violation,
            "m",
            None,
            ("max max(0, −s φ), " if unilateral else "max |Φ(q)|, ") + note,
        ),
        Claim(
            "time out of contact" if unilateral else "time pulling",
            "—",
            metrics.time_out_of_contact if unilateral else metrics.time_pulling,
            "s",
            None,
            ("the tool off the surface, " if unilateral else "the bilateral surface pulling, ")
            + note,
            kind="contact" if unilateral else "",
        ),
        Claim(
            "impacts",
            "—",
            float(metrics.impacts),
            "",
            None,
            "entries into contact after a free phase, " + note,
        ),
        Claim(
            "peak torque / limit",
            "≤ 1" if np.isfinite(ratio) else "—",
            ratio,
            "",
            bool(ratio < 1.0 - 1e-9) if np.isfinite(ratio) and not saturated else None,
            "max over joints of max |τ_i| / τ_max,i, the whole run"
            + (" (the actuators clamped the command)" if saturated else "")
            if np.isfinite(ratio)
            else "no torque limits",
            "at the limit" if saturated else "",
            kind="torque",
        ),
    ]


def run_claims(scenario: Scenario, result: SimulationResult) -> list[Claim]:
    """A run's claims table: for a run in a world first the rows of :func:`world_claims` over
    :func:`claims_window` (the true world, held to a scenario file's bounds), then the
    scenario's claims (which a scenario file's task-space claims label as measured on the
    nominal surface there), and for a law with an FNN the rows of :func:`learned_claims`."""
    window = claims_window(scenario, result)
    spec = scenario.settings.get("spec")
    bounds = (spec.get("claims") or {}) if isinstance(spec, Mapping) else {}
    claims = world_claims(
        result, window, sigma_at_least=scenario.rank_loss_window or 0.0, bounds=bounds
    )
    claims += scenario.claims(result)
    return claims + learned_claims(scenario, result, window)


def _has_learned_output(scenario: Scenario, result: SimulationResult) -> bool:
    """Whether the run logged a learned output and its constraint has a tangent basis (what
    :meth:`~hybridctl.results.result.SimulationResult.learned_compensation` needs)."""
    return bool(result.learned.shape[1]) and hasattr(scenario.constraint, "nullspace")


def _learned_compensation(
    scenario: Scenario, result: SimulationResult, t_from: float
) -> tuple[LearnedCompensation, float]:
    """The learned compensation over t ≥ t_from (from 0 where the run ends before t_from),
    rank-loss samples left out, and the window's start [s] it used."""
    t_from = t_from if t_from < float(result.t[-1]) else 0.0
    sigma = scenario.rank_loss_window or 0.0
    return result.learned_compensation(scenario.constraint, t_from, sigma_at_least=sigma), t_from


def learned_claims(scenario: Scenario, result: SimulationResult, t_from: float) -> list[Claim]:
    """What the FNN learned against the reduced torque the controller's model misses
    (:meth:`~hybridctl.results.result.SimulationResult.learned_compensation`, the nominal arm
    against the logged torques and contact force): the least-squares gain and the correlation, where
    the run logged a learned output and its constraint has a tangent basis."""
    if not _has_learned_output(scenario, result):
        return []
    learned, t_from = _learned_compensation(scenario, result, t_from)
    note = (
        f"Δ = L̂ᵀ(τ + J_xᵀF − τ_model), RMS {learned.unmodelled_rms:.3g} N·m, the FNN's "
        f"RMS {learned.learned_rms:.3g} N·m; t ≥ {t_from:g} s in contact"
    )
    undefined = (
        "undefined (NaN): no sample in contact in the window"
        if learned.t.size == 0
        else "undefined (NaN): Δ or the FNN's output is zero or constant over the window"
    )
    gain_note = "least-squares gain Σ y·Δ / Σ Δ·Δ (1: all of it), " + note
    correlation_note = "Pearson, the reduced coordinates stacked"
    return [
        Claim("FNN share of the unmodelled reduced torque", "—", learned.gain, "", None,
              gain_note if np.isfinite(learned.gain) else f"{undefined}; {gain_note}"),
        Claim("FNN correlation with the unmodelled torque", "—", learned.correlation, "", None,
              correlation_note if np.isfinite(learned.correlation)
              else f"{undefined}; {correlation_note}"),
    ]  # fmt: skip


def plot_learned_torque(
    learned: LearnedCompensation, names: Sequence[str], path: str | Path
) -> Path:
    """The reduced torque the model misses (Δ) and what the FNN added, per reduced coordinate
    (one panel each, named by its joint in ``names``), over time
    (:meth:`~hybridctl.results.result.SimulationResult.learned_compensation`)."""
    plt = load_pyplot()
    k = learned.unmodelled.shape[1]
    figure, axes = plt.subplots(k, 1, figsize=(8, 1.6 * k + 1), sharex=True, squeeze=False)
    for i, axis in enumerate(axes[:, 0]):
        axis.plot(learned.t, learned.unmodelled[:, i], "k", lw=0.8, label="unmodelled Δ")
        axis.plot(learned.t, learned.learned[:, i], "C1", lw=0.8, label="what the FNN added")
        axis.set_ylabel(f"{names[i]}\n[N·m]", fontsize=8)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(
        f"What the FNN learned: gain {learned.gain:.2f}, correlation {learned.correlation:.2f} "
        "(reduced torque the model misses vs the FNN's output)",
        fontsize=9,
    )
    axes[-1, 0].set_xlabel("t [s]")
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def write_metrics(result: SimulationResult, claims: Sequence[Claim], path: str | Path) -> Path:
    """``metrics.json``: the claims, the run's settings and its wall time."""
    payload = {
        "scenario": result.metadata.get("scenario"),
        "settings": result.metadata.get("settings", {}),
        "controller": result.metadata.get("controller", {}).get("name"),
        "dt": result.dt,
        "t_end": result.metadata.get("t_end"),
        "steps": len(result),
        "rank_loss_steps": int(result.rank_deficient.sum()),
        "wall_time_s": result.metadata.get("wall_time_s"),
        "claims": [
            {
                **asdict(c),
                "measured": float(c.measured),
                "holds": None if c.holds is None else bool(c.holds),
            }
            for c in claims
        ],
    }
    path = Path(path)
    path.write_text(json.dumps(payload, indent=2, ensure_ascii=False))
    return path


# ------------------------------------------------------------------------ task-space figures
def orientation_figure(result: SimulationResult) -> TimeFigure:
    r"""The orientation rows of a run: the constraint torques and the angle errors.

    Top, each torque row's λ_i against λ_d,i [N·m] (the torque −λ_i R a_i of the constraint on
    the tool, a_i the frame axis of
    :meth:`~hybridctl.results.result.SimulationResult.constraint_rows`; N·m to first order); bottom,
    each orientation part's angle θ = 2 atan(|Φ_part|/2) [rad] between the held and the target axis
    (or rotation), exact for both measures of :mod:`constraints.orientation`.

    Raises:
        InvalidParameterError: the run has no torque rows.
    """
    from hybridctl.exceptions import InvalidParameterError

    rows = result.constraint_rows()
    torques = [i for i, row in enumerate(rows) if row["quantity"] == "torque"]
    if not torques:
        raise InvalidParameterError(
            "the run's constraint has no orientation rows (no λ is a torque): nothing to draw"
        )
    t = result.t
    torque_curves = []
    for colour, i in enumerate(torques):
        style = f"C{colour % 10}"
        label = rows[i]["label"]
        torque_curves.append(
            curve(t, result.lam_d[:, i], f"{style}--", 1.2, rf"$\lambda_{{d{i + 1}}}$")
        )
        torque_curves.append(curve(t, result.lam[:, i], style, 0.9, rf"$\lambda_{i + 1}$: {label}"))
    parts: dict[int, list[int]] = {}
    for i in torques:
        parts.setdefault(int(rows[i]["part"]), []).append(i)
    angle_curves = []
    for colour, (part, columns) in enumerate(parts.items()):
        theta = 2.0 * np.arctan(0.5 * np.linalg.norm(result.phi[:, columns], axis=1))
        kind = rows[columns[0]]["kind"]
        angle_curves.append(curve(t, theta, f"C{colour % 10}", 1.0, f"part {part + 1} ({kind})"))
    return TimeFigure(
        Panel(
            tuple(torque_curves),
            "constraint torque [N·m]",
            "Constraint torques about the held axes",
        ),
        Panel(
            tuple(angle_curves),
            "angle error θ [rad]",
            r"Orientation error $\theta = 2\,\mathrm{atan}(|\Phi|/2)$",
        ),
    )


def plot_orientation(result: SimulationResult, path: str | Path) -> Path:
    """The orientation figure (:func:`orientation_figure`) as a PNG at ``path``.

    Raises:
        InvalidParameterError: the run has no torque rows.
    """
    return draw_time_figure(orientation_figure(result), path)


def _has_torque_rows(result: SimulationResult) -> bool:
    """Whether the run's constraint has torque rows (a run saved before rows were described:
    only a constraint that is not of surfaces alone is rebuilt to find out)."""
    if result.metadata.get("constraint_rows") is None and (
        (result.metadata.get("constraint") or {}).get("kind") in ("surface", "joint-space", None)
    ):
        return False
    try:
        return bool(len(result.torque_rows()))
    except Exception as error:  # an implicit surface is code: not in the metadata
        logger.warning("no orientation figure: the constraint's rows are not known (%s)", error)
        return False


class Figure(NamedTuple):
    """One figure of a run: its file name and how to draw it."""

    name: str
    """File name (``fig2_tool_path.png`` …)."""
    draw: Callable[[Path], Path]
    """``draw(path)`` writes the PNG to path and returns it: a plotting function of this module
    with what it shows bound (:func:`functools.partial`), so that it pickles to a drawing
    process forked before the run (:class:`hybridctl.results.outputs.FigureDrawers`)."""
    panels: int = 2
    """How many panels it has: what drawing it costs grows with them (their ticks and labels),
    so the drawers take the figures with the most first."""


def scenario_figures(scenario: Scenario, result: SimulationResult) -> list[Figure]:
    """The figures of a run of ``scenario``, what each shows computed here.

    A task-space run (the controller's reference is a
    :class:`~hybridctl.references.task_space.TaskSpaceReference` on a surface constraint) gets
    ``fig2_tool_path.png`` (:func:`plot_tool_path`) and ``fig3_force_tracking.png``
    (:func:`plot_normal_force`); any other the paper's ``fig2_joint<i>_tracking.png`` (the first
    independent joint, :func:`plot_joint_tracking`) and ``fig3_force_tracking.png``
    (:func:`plot_force_tracking`). A run whose controller logged a learned output gets
    ``fig4_learned_torque.png`` (:func:`plot_learned_torque`), and one whose constraint has
    torque rows (an orientation) ``fig5_orientation.png`` (:func:`plot_orientation`).
    """
    from hybridctl.references.task_space import TaskSpaceReference

    constraint = scenario.constraint
    reference = getattr(scenario.controller, "reference", None)
    window = scenario.rank_loss_window
    extra = []
    if _has_learned_output(scenario, result):
        learned, _ = _learned_compensation(scenario, result, claims_window(scenario, result))
        names = [constraint.robot.velocity_joint_names[i] for i in constraint.independent_indices]
        draw = functools.partial(plot_learned_torque, learned, names)
        extra = [Figure("fig4_learned_torque.png", draw, len(names))]
    if _has_torque_rows(result):
        drawn = functools.partial(draw_time_figure, orientation_figure(result))
        extra.append(Figure("fig5_orientation.png", drawn))
    point = _tool_point(constraint)
    if isinstance(reference, TaskSpaceReference) and point is not None:
        series = task_series(
            result, point, reference, _posture(scenario), true=_true_constraint(result)
        )
        return [
            Figure("fig2_tool_path.png", functools.partial(plot_tool_path, series)),
            Figure("fig3_force_tracking.png", functools.partial(plot_normal_force, series)),
            *extra,
        ]
    joint = int(constraint.independent_indices[0])
    tracking = joint_tracking_figure(result, joint=joint, rank_loss_window=window)
    force = force_tracking_figure(result, rank_loss_window=window)
    return [
        Figure(
            f"fig2_joint{joint + 1}_tracking.png", functools.partial(draw_time_figure, tracking)
        ),
        Figure("fig3_force_tracking.png", functools.partial(draw_time_figure, force)),
        *extra,
    ]


def _true_constraint(result: SimulationResult) -> SurfaceConstraint | None:
    """The plant's constraint of a run in a world (true arm and surfaces, rebuilt from the
    metadata), None without a world, or where it cannot be rebuilt (a user's implicit
    surface: the figures then show the nominal world, and a warning says so)."""
    if not result.had_world:
        return None
    try:
        constraint = result.rebuild_constraint()
    except Exception as error:  # an implicit surface is code: not in the metadata
        logger.warning("the figures show the nominal surfaces: %s", error)
        return None
    return _tool_point(constraint)


def _tool_point(constraint: Constraint) -> SurfaceConstraint | None:
    """The surfaces of a constraint's tool point (:func:`~constraints.tool_point`), None
    where it has none."""
    try:
        return tool_point(constraint)[0]
    except InvalidConstraint:
        return None


def _posture(scenario: Scenario) -> np.ndarray | None:
    """The posture of a scenario described as data (the side of the surfaces the tool is on)."""
    posture = scenario.settings.get("spec", {}).get("reference", {}).get("posture")
    return None if posture is None else np.asarray(posture, dtype=float)


class SurfaceCoordinates(NamedTuple):
    """Points (N, 3) of a surface in its own 2-D coordinates."""

    u: np.ndarray
    """First coordinate (N,): in-plane [mm] (plane), azimuth [deg] (sphere), axial position
    [mm] (cylinder)."""
    v: np.ndarray
    """Second coordinate (N,): in-plane [mm], elevation [deg], angle about the axis [deg]."""
    u_label: str
    """Axis label of u, with its unit."""
    v_label: str
    """Axis label of v, with its unit."""
    equal: bool
    """True when u and v have one unit (the plot keeps the aspect ratio 1)."""


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x)


def _across(normal: np.ndarray, preferred: np.ndarray | None = None) -> np.ndarray:
    """A unit vector ⊥ normal: ``preferred`` (or the world axis least along the normal)
    projected off it."""
    candidates = [preferred] if preferred is not None else []
    candidates += [np.eye(3)[i] for i in np.argsort(np.abs(normal))]
    for candidate in candidates:
        along = candidate - float(candidate @ normal) * normal
        if np.linalg.norm(along) > 1e-6:
            return _unit(along)
    raise ValueError("no direction across the normal")  # pragma: no cover - normal ≠ 0


@functools.singledispatch
def surface_coordinates(
    surface: Surface, points: np.ndarray, anchor: np.ndarray
) -> SurfaceCoordinates:
    r"""The surface's own 2-D coordinates of points on it, about an anchor point.

    * Plane (point p, normal n): x − a on two orthonormal axes of the plane, e₁ along the world
      axis least aligned with n (projected onto the plane), e₂ = n × e₁ [mm], a the anchor
      projected onto the plane.
    * Sphere (centre c): azimuth and elevation [deg] of x − c in the frame whose forward axis
      f points from c to the anchor, with up the world z (or x) across f: azimuth =
      atan2((x − c)·s, (x − c)·f), elevation = asin((x − c)·u / ‖x − c‖), s = u × f; the anchor
      is at (0, 0), where they are locally a map of the surface.
    * Cylinder (point p, axis a): the position along the axis from the anchor's [mm] and the
      angle about the axis [deg] from the anchor's radial direction.
    * Any other surface (this default): the points on the two principal directions of their
      spread about the anchor [mm] (the best-fit plane).

    One implementation per surface type (register one for a new type).

    Args:
        surface: the surface.
        points: (N, 3) [m].
        anchor: (3,) [m], e.g. the centroid of the reference path.
    """
    points, anchor = _points_and_anchor(points, anchor)
    d = points - anchor
    _, _, vt = np.linalg.svd(d - d.mean(axis=0), full_matrices=True)
    return SurfaceCoordinates(
        d @ vt[0] * 1e3,
        d @ vt[1] * 1e3,
        "first principal direction [mm]",
        "second principal direction [mm]",
        True,
    )


def _points_and_anchor(points: np.ndarray, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.atleast_2d(np.asarray(points, dtype=float)), np.asarray(anchor, dtype=float)


@surface_coordinates.register
def _(surface: Plane, points: np.ndarray, anchor: np.ndarray) -> SurfaceCoordinates:
    points, anchor = _points_and_anchor(points, anchor)
    n = surface.normal
    e1 = _across(n)
    e2 = np.cross(n, e1)
    origin = anchor - float((anchor - surface.point) @ n) * n
    d = (points - origin) * 1e3
    return SurfaceCoordinates(
        d @ e1, d @ e2, f"along {_name(e1)} [mm]", f"along {_name(e2)} [mm]", True
    )


@surface_coordinates.register
def _(surface: Sphere, points: np.ndarray, anchor: np.ndarray) -> SurfaceCoordinates:
    points, anchor = _points_and_anchor(points, anchor)
    f = _unit(anchor - surface.center)
    up = _across(f, np.array([0.0, 0.0, 1.0]))
    side = np.cross(up, f)
    d = points - surface.center
    azimuth = np.degrees(np.arctan2(d @ side, d @ f))
    elevation = np.degrees(np.arcsin(np.clip((d @ up) / np.linalg.norm(d, axis=1), -1, 1)))
    return SurfaceCoordinates(
        azimuth, elevation, "azimuth [deg] (0: the path's centre)", "elevation [deg]", True
    )


@surface_coordinates.register
def _(surface: Cylinder, points: np.ndarray, anchor: np.ndarray) -> SurfaceCoordinates:
    points, anchor = _points_and_anchor(points, anchor)
    a = surface.axis
    radial = anchor - surface.point
    f = (
        _unit(radial - float(radial @ a) * a)
        if np.linalg.norm(radial - float(radial @ a) * a) > 1e-9
        else _across(a)
    )
    g = np.cross(a, f)
    d = points - surface.point
    axial = (d - anchor + surface.point) @ a * 1e3
    angle = np.degrees(np.arctan2(d @ g, d @ f))
    return SurfaceCoordinates(
        axial,
        angle,
        f"along the axis {_name(a)} [mm]",
        "angle about the axis [deg] (0: the path's centre)",
        False,
    )


def _name(direction: np.ndarray) -> str:
    """'+x' for a world axis, else the rounded vector."""
    for i, axis in enumerate("xyz"):
        if abs(abs(direction[i]) - 1.0) < 1e-9:
            return ("+" if direction[i] > 0 else "−") + axis
    return str(np.round(direction, 2).tolist())


class TaskSeries(NamedTuple):
    """What the task-space figures show, computed once from a run."""

    t: np.ndarray
    """Times (N,) [s] (every sample, or evenly spaced ones of a long run)."""
    path: SurfaceCoordinates
    """The tool point x(q) on the surface."""
    target: SurfaceCoordinates
    """Its reference x_d(t), in the same coordinates."""
    error_mm: np.ndarray
    """‖x(q) − x_d‖ (N,) [mm]."""
    push: np.ndarray
    """The surfaces' push on the tool F = −s λ (N, m) [N] (> 0 pushes it out of the surface)."""
    push_d: np.ndarray
    """The commanded push −s λ_d (N, m) [N]."""
    surfaces: tuple[str, ...]
    """The surfaces' kinds, for labels."""
    out_of_contact: np.ndarray | None = None
    """Where the surfaces do not push the tool (N,) bool
    (:meth:`~hybridctl.results.result.SimulationResult.out_of_contact`); None for a run without a
    world."""
    true_world: bool = False
    """True when the series is measured in the run's true world (true arm, surfaces and
    contact force)."""


MAX_SAMPLES = 20_000
"""The most samples a task-space figure evaluates (longer runs are sampled evenly)."""


def task_series(
    result: SimulationResult,
    constraint: SurfaceConstraint,
    reference: Any,
    posture: np.ndarray | None = None,
    *,
    true: SurfaceConstraint | None = None,
) -> TaskSeries:
    """The tool path, its reference, the tracking error and the normal force of a run.

    Args:
        result: the run.
        constraint: its surface constraint (x(q) = ``constraint.point(q)``), the controller's.
        reference: the task-space reference (x_d(t) = ``reference.point(t)``), or None for
            x(q_d).
        posture: a configuration on the tool's side of the surfaces (the scenario's posture),
            which gives the sides s = sign φ(x(posture)) of
            :func:`hybridctl.world.sign.tool_sides`; without it s = −sign λ_d (a push).
        true: the plant's constraint of a run in a world (true arm and surfaces): the series is
            then measured in the true world, as its claims are
            (:meth:`~hybridctl.results.result.SimulationResult.world_metrics`): x is the true arm's
            tool point and x_d the reference carried onto the true surface (both projected
            onto it, :meth:`~hybridctl.results.result.SimulationResult.tool_point_errors`), on the
            true surface's coordinates; F the logged contact force along the true outward normal,
            F_d = −s λ_d; and the samples out of contact are marked.
    """
    from hybridctl.world.sign import multiplier_to_push, tool_sides

    stride = max(1, int(np.ceil(len(result.t) / MAX_SAMPLES)))
    index = np.arange(0, len(result.t), stride)
    if index[-1] != len(result.t) - 1:
        index = np.append(index, len(result.t) - 1)
    t = result.t[index]
    if true is not None:
        return _true_world_series(result, constraint, true, index)
    x = np.array([constraint.point(q) for q in result.q[index]])
    if reference is not None and hasattr(reference, "point"):
        x_d = np.asarray(reference.point(t), dtype=float).reshape(-1, 3)
    else:
        x_d = np.array([constraint.point(q) for q in result.q_d[index]])
    surface = constraint.surfaces[0]
    anchor = path_middle(surface, x_d if np.isfinite(x_d).all() else x)
    columns = result.force_columns()  # the surfaces' rows: an orientation's torques left out
    lam, lam_d = result.lam[index][:, columns], result.lam_d[index][:, columns]
    if posture is not None:
        sides = tool_sides(constraint, posture)
    else:
        last = lam_d[-1] if len(lam_d) else np.zeros(constraint.m)
        sides = np.where(last != 0.0, -np.sign(last), 1.0)
    sides = np.where(sides == 0.0, 1.0, sides)
    path, target = (
        surface_coordinates(surface, x, anchor),
        surface_coordinates(surface, x_d, anchor),
    )
    u0, v0 = (_midrange(values) for values in (target.u, target.v))  # the path's centre at 0
    return TaskSeries(
        t,
        path._replace(u=path.u - u0, v=path.v - v0),
        target._replace(u=target.u - u0, v=target.v - v0),
        np.linalg.norm(x - x_d, axis=1) * 1e3,
        multiplier_to_push(lam, sides),
        multiplier_to_push(lam_d, sides),
        tuple(type(s).__name__.lower() for s in constraint.surfaces),
    )


def _true_world_series(
    result: SimulationResult,
    nominal: SurfaceConstraint,
    true: SurfaceConstraint,
    index: np.ndarray,
) -> TaskSeries:
    """:func:`task_series` of a run in a world, at the samples ``index`` (its ``true``)."""
    from hybridctl.results.result import carried_onto

    robot, frame, offset = true.robot, true.frame, true.offset
    known = np.isfinite(result.q_d[index]).all(axis=1)
    x = np.array([carried_onto(true.surfaces, robot.frame_position(q, frame, offset))
                  for q in result.q[index]])  # fmt: skip
    x_d = np.full_like(x, np.nan)
    x_d[known] = [
        carried_onto(true.surfaces, nominal.robot.frame_position(q, frame, offset))
        for q in result.q_d[index[known]]
    ]
    surface = true.surfaces[0]
    anchor = path_middle(surface, x_d if known.any() else x)
    path, target = (
        surface_coordinates(surface, x, anchor),
        surface_coordinates(surface, x_d, anchor),
    )
    u0, v0 = (_midrange(values) for values in (target.u, target.v))
    return TaskSeries(
        result.t[index],
        path._replace(u=path.u - u0, v=path.v - v0),
        target._replace(u=target.u - u0, v=target.v - v0),
        np.linalg.norm(x - x_d, axis=1) * 1e3,
        result.normal_push(true, index),
        result.commanded_push()[index][:, result.force_columns()],
        tuple(type(s).__name__.lower() for s in true.surfaces),
        result.out_of_contact()[index],
        True,
    )


def _midrange(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return 0.5 * float(finite.min() + finite.max()) if finite.size else 0.0


@functools.singledispatch
def path_middle(surface: Surface, points: np.ndarray) -> np.ndarray:
    """The middle of a path on a surface (3,) [m]: its centroid (this default), or on a sphere
    (cylinder) the point at the path's mean distance in the mean direction from the centre (the
    axis). One implementation per surface type."""
    return _finite(points).mean(axis=0)


def _finite(points: np.ndarray) -> np.ndarray:
    return points[np.isfinite(points).all(axis=1)]


@path_middle.register
def _(surface: Sphere, points: np.ndarray) -> np.ndarray:
    d = _finite(points) - surface.center
    if np.linalg.norm(d.mean(axis=0)) > 1e-9:
        return surface.center + _unit(d.mean(axis=0)) * float(np.linalg.norm(d, axis=1).mean())
    return _finite(points).mean(axis=0)


@path_middle.register
def _(surface: Cylinder, points: np.ndarray) -> np.ndarray:
    a = surface.axis
    d = _finite(points) - surface.point
    radial = d - np.outer(d @ a, a)
    if np.linalg.norm(radial.mean(axis=0)) > 1e-9:
        distance = float(np.linalg.norm(radial, axis=1).mean())
        return surface.point + float((d @ a).mean()) * a + _unit(radial.mean(axis=0)) * distance
    return _finite(points).mean(axis=0)


def plot_tool_path(series: TaskSeries, path: str | Path) -> Path:
    """The tool point's path on the surface against its reference (left), in the surface's
    coordinates (:func:`surface_coordinates`), and the tracking error ‖x − x_d‖ [mm] (right)."""
    figure, (where, error) = load_pyplot().subplots(
        1, 2, figsize=(12, 5), constrained_layout=True, width_ratios=(1, 1.3)
    )
    target, actual = series.target, series.path
    where.plot(target.u, target.v, "r--", lw=1.5, label=r"reference $x_d$")
    where.plot(actual.u, actual.v, "b", lw=1.0, label=r"tool point $x(q)$")
    where.plot(actual.u[:1], actual.v[:1], "ko", ms=4, label="start")
    if actual.equal:
        where.set_aspect("equal", adjustable="datalim")
    where.set_xlabel(actual.u_label)
    where.set_ylabel(actual.v_label)
    where.set_title(f"Tool point on the {'true ' if series.true_world else ''}{series.surfaces[0]}")
    _plot(error, series.t, series.error_mm, "k", lw=0.8, label=r"$\|x(q) - x_d\|$")
    _shade_out_of_contact(error, series)
    error.set_xlabel("t [s]")
    error.set_ylabel("tracking error [mm]")
    error.set_title(
        "Tool-point tracking error on the true surface (the reference carried onto it)"
        if series.true_world
        else "Tool-point tracking error on the surface"
    )
    for axis in (where, error):
        axis.grid(alpha=0.3)
        axis.legend(loc="best")
    return _save(figure, path)


def plot_normal_force(series: TaskSeries, path: str | Path) -> Path:
    """The normal force of each surface on the tool, F = −s λ [N] (> 0: a push), against the
    commanded one, and the force error."""
    figure, force, error = _two_panels()
    for i, kind in enumerate(series.surfaces):
        tag = f" ({kind} {i + 1})" if len(series.surfaces) > 1 else ""
        _plot(force, series.t, series.push_d[:, i], "r--", lw=1.5, label=r"commanded $F_d$" + tag)
        measured = r"contact force $F_n$" if series.true_world else r"$F = -s\,\lambda$"
        _plot(force, series.t, series.push[:, i], "b", lw=0.8, label=measured + tag)
        e = series.push[:, i] - series.push_d[:, i]
        _plot(error, series.t, e, "k", lw=0.8, label=r"$F - F_d$" + tag)
    for axis in (force, error):
        _shade_out_of_contact(axis, series)
    if series.true_world:
        force.set_title("Contact force of the true surface on the tool, along its normal")
    force.set_ylabel("normal force on the tool [N]")
    if not series.true_world:
        force.set_title("Normal force of the surface on the tool (> 0: a push)")
    error.set_ylabel("force error [N]")
    error.set_xlabel("t [s]")
    error.set_title("Normal force tracking error")
    for axis in (force, error):
        axis.grid(alpha=0.3)
        axis.legend(loc="upper right")
    return _save(figure, path)


def _shade_out_of_contact(axis: Any, series: TaskSeries) -> None:
    """Shade, in light orange, the spans where the surfaces do not push the tool (a run in a
    world: out of contact, or a bilateral surface pulling)."""
    if series.out_of_contact is not None:
        spans = _spans(series.t, series.out_of_contact)
        _shade(axis, spans, "out of contact", color="#f5c08a", alpha=0.5)


def _save(figure: Any, path: str | Path) -> Path:
    path = Path(path)
    figure.savefig(path, dpi=120)
    load_pyplot().close(figure)
    return path
