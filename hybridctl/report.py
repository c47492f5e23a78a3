"""Reports of a run: the paper's figures as PNG, the claims table, ``metrics.json``."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hybridctl.result import SimulationResult
from hybridctl.scenarios.base import Claim

if TYPE_CHECKING:
    import matplotlib.pyplot as plt

__all__ = [
    "claims_table",
    "comparison_table",
    "load_pyplot",
    "plot_force_tracking",
    "plot_joint_tracking",
    "write_metrics",
]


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


def _plot(axis: plt.Axes, t: np.ndarray, y: np.ndarray, style: str, **kwargs: Any) -> None:
    axis.plot(*_envelope(t, y), style, **kwargs)


def _shade_rank_loss(axis: plt.Axes, result: SimulationResult, threshold: float | None) -> None:
    if threshold is None:
        return
    low = result.sigma_min < threshold
    if not low.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], low.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=False):
        axis.axvspan(result.t[start], result.t[stop - 1], color="0.85", lw=0, zorder=0)


def load_pyplot() -> Any:
    """matplotlib's pyplot on the file-only Agg backend, imported on first use (it is slow to
    import, and only figure-drawing code needs it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def _two_panels() -> tuple[Any, Any, Any]:
    """A figure with two stacked panels sharing the time axis."""
    figure, (top, bottom) = load_pyplot().subplots(
        2, 1, figsize=(8, 6), sharex=True, constrained_layout=True
    )
    return figure, top, bottom


def _finish(
    figure: Any,
    axes: Sequence[Any],
    result: SimulationResult,
    window: float | None,
    path: str | Path,
) -> Path:
    """Shade the rank-loss windows, add grids and legends, save as PNG and close the figure."""
    for axis in axes:
        _shade_rank_loss(axis, result, window)
        axis.grid(alpha=0.3)
        axis.legend(loc="upper right")
    path = Path(path)
    figure.savefig(path, dpi=120)
    load_pyplot().close(figure)
    return path


def plot_joint_tracking(
    result: SimulationResult,
    path: str | Path,
    *,
    joint: int = 0,
    rank_loss_window: float | None = None,
) -> Path:
    """Fig. 2 of the paper: joint angle and angular velocity against their references."""
    figure, angle, rate = _two_panels()
    t = result.t
    q, q_d = result.q, result.q_d
    if q.shape[1] != result.v.shape[1]:  # continuous joints: their angles, not (cos, sin)
        robot = result.rebuild_robot()
        q = robot.unwrapped_coordinates(q)
        q_d = (
            robot.unwrapped_coordinates(q_d) if np.isfinite(q_d).all() else np.full(q.shape, np.nan)
        )
    _plot(angle, t, q_d[:, joint], "r--", lw=1.5, label=f"$q_{{d{joint + 1}}}$")
    _plot(angle, t, q[:, joint], "b", lw=1.0, label=f"$q_{joint + 1}$")
    angle.set_ylabel("angle [rad]")
    angle.set_title(f"Joint {joint + 1}: angle tracking")
    _plot(rate, t, result.v_d[:, joint], "r--", lw=1.5, label=rf"$\dot q_{{d{joint + 1}}}$")
    _plot(rate, t, result.v[:, joint], "b", lw=1.0, label=rf"$\dot q_{joint + 1}$")
    rate.set_ylabel("angular velocity [rad/s]")
    rate.set_xlabel("t [s]")
    rate.set_title(f"Joint {joint + 1}: angular-velocity tracking")
    return _finish(figure, (angle, rate), result, rank_loss_window, path)


def plot_force_tracking(
    result: SimulationResult, path: str | Path, *, rank_loss_window: float | None = None
) -> Path:
    """Fig. 3 of the paper: contact force λ against λ_d, and the force error.

    The force axis is limited to the range the force takes outside the shaded rank-loss windows
    (where λ grows like 1/σ_min); the full range is in the result files.
    """
    figure, force, error = _two_panels()
    t = result.t
    _plot(force, t, result.lam_d[:, 0], "r--", lw=1.5, label=r"$\lambda_d$")
    _plot(force, t, result.lam[:, 0], "b", lw=0.8, label=r"$\lambda$")
    force.set_ylabel("contact force [N]")
    force.set_title("Contact force tracking")
    e = result.lam[:, 0] - result.lam_d[:, 0]
    _plot(error, t, e, "k", lw=0.8, label=r"$e_\lambda = \lambda - \lambda_d$")
    error.set_ylabel("force error [N]")
    error.set_xlabel("t [s]")
    error.set_title("Contact force tracking error")
    if rank_loss_window is not None:
        regular = result.sigma_min >= rank_loss_window
        if regular.any():
            span = np.abs(result.lam[regular, 0]).max() * 1.2 + 1.0
            force.set_ylim(-span, span)
            limit = np.abs(e[regular]).max() * 1.2 + 1e-3
            error.set_ylim(-limit, limit)
    return _finish(figure, (force, error), result, rank_loss_window, path)


def _format(value: float) -> str:
    if not np.isfinite(value):
        return str(value)
    if value == int(value) and abs(value) < 1e6:
        return f"{int(value)}"
    return f"{value:.3g}" if abs(value) >= 1e-3 and abs(value) < 1e4 else f"{value:.3e}"


def claims_table(claims: Sequence[Claim]) -> str:
    """The claims as a plain-text table: claim, what the run measured, whether it holds."""
    rows = [("quantity", "claimed", "measured", "holds", "how")]
    for claim in claims:
        verdict = "—" if claim.holds is None else ("yes" if claim.holds else "NO")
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
    lines = []
    for index, row in enumerate(rows):
        cells = "  ".join(cell.ljust(w) for cell, w in zip(row[:4], widths, strict=True))
        lines.append(cells + "  " + row[4])
        if index == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 3)
    return "\n".join(lines)


def comparison_table(claims_by_controller: Mapping[str, Sequence[Claim]]) -> str:
    """One row per claim, one column per controller (measured values, ✗ where a claim fails)."""
    names = list(claims_by_controller)
    first = next(iter(claims_by_controller.values()))
    rows = [("quantity", "claimed", *names)]
    for index, claim in enumerate(first):
        cells = []
        for name in names:
            other = claims_by_controller[name][index]
            mark = "" if other.holds is None else (" ✓" if other.holds else " ✗")
            cells.append(f"{_format(other.measured)} {other.unit}{mark}")
        rows.append((claim.name, claim.claimed, *cells))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)) for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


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
