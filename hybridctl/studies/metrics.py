r"""What a trial measures: comparison metrics of a run, and its claims table as columns.

Every metric is computed over t ≥ t_from (the study's window) unless said otherwise:

============================  ========  ===========================================================
``tool_error_max``/``_rms``   m         the constrained point against the reference x_d = x(q_d)
                                        carried onto the true surface
                                        (``SimulationResult.tool_point_errors``;
                                        at most :data:`TOOL_SAMPLES` instants, evenly spread)
``joint_error_max``/``_rms``  rad       q ⊖ q_d over joints and samples (differenced on the
                                        manifold)
``force_error_max``/``_rms``  N         F_n − F_d, the true contact force along the true outward
                                        normal against the commanded push (−s (λ − λ_d) without a
                                        world), leaving out the scenario's rank-loss window
``phi_max``                   m         max \|Φ(q)\| (a bilateral contact) or the penetration (a
                                        unilateral one) over the whole run
``penetration``               m         max of max(0, −s φ), how far the tool went into a surface
``out_of_contact``            s         time the tool is off a one-sided surface (0 on a
                                        bilateral contact)
``pulling``                   s         time a bilateral surface pulls the tool (0 on a one-sided
                                        contact)
``impacts``                   -         entries into contact after a free phase
``torque_rms``                N·m       τ over joints and samples
``chattering``                (N·m)²    power of τ above :data:`CHATTER_CUTOFF` (its mean square
                                        above the cutoff, one-sided spectrum, summed over joints)
============================  ========  ===========================================================

A claim of the scenario's table (:class:`~hybridctl.scenarios.Claim`) becomes the columns
``claim_<slug>`` (what the run measured) and ``claim_<slug>_holds`` (True, False or None).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any, NamedTuple

import numpy as np

from hybridctl.results.result import SimulationResult
from hybridctl.scenarios.base import Claim, Scenario

__all__ = [
    "CHATTER_CUTOFF",
    "METRICS",
    "TOOL_SAMPLES",
    "Metric",
    "claim_column",
    "claim_columns",
    "claim_descriptions",
    "comparison_metrics",
    "torque_power_above",
]

CHATTER_CUTOFF = 50.0
"""Frequency above which the torque's power counts as chattering [Hz]."""

TOOL_SAMPLES = 2_000
"""At most this many instants are used for the tool-point error (the forward kinematics of
each costs a few µs)."""


class Metric(NamedTuple):
    """A column of the results table."""

    unit: str
    """Unit of the value."""
    description: str
    """What is measured."""


METRICS: dict[str, Metric] = {
    "tool_error_max": Metric("m", "max ‖x(q) − x_d‖ of the constrained point, on the true surface"),
    "tool_error_rms": Metric(
        "m", "RMS of ‖x(q) − x_d‖ of the constrained point, on the true surface"
    ),
    "joint_error_max": Metric("rad", "max over joints and samples of |q ⊖ q_d|"),
    "joint_error_rms": Metric("rad", "RMS over joints and samples of q ⊖ q_d"),
    "force_error_max": Metric(
        "N", "max |F_n − F_d| of the true contact force (out of the rank-loss window)"
    ),
    "force_error_rms": Metric(
        "N", "RMS of F_n − F_d of the true contact force (out of the rank-loss window)"
    ),
    "phi_max": Metric("m", "max |Φ(q)| (bilateral) or penetration (unilateral) over the whole run"),
    "penetration": Metric("m", "max of max(0, −s φ) on the true surfaces"),
    "out_of_contact": Metric("s", "time the tool is off a one-sided surface"),
    "pulling": Metric("s", "time a bilateral surface pulls the tool"),
    "impacts": Metric("-", "entries into contact after a free phase"),
    "torque_rms": Metric("N·m", "RMS of τ over joints and samples"),
    "chattering": Metric("(N·m)²", f"power of τ above {CHATTER_CUTOFF:g} Hz, summed over joints"),
}
"""The comparison metrics, by column name."""


def _max(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.max(finite)) if finite.size else float("nan")


def _rms(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(finite**2))) if finite.size else float("nan")


def torque_power_above(tau: np.ndarray, dt: float, cutoff: float = CHATTER_CUTOFF) -> float:
    r"""Mean square of the part of τ above ``cutoff`` [(N·m)²], summed over joints.

    With X_k the DFT of a joint's torque over N samples, the mean square of its content at
    frequencies f_k > cutoff is :math:`\sum_{f_k > f_c} w_k |X_k|^2 / N^2` (w_k = 2 but at the
    Nyquist bin: the one-sided spectrum; Parseval). NaN when the signal is shorter than four
    samples or the sampling rate cannot show the cutoff (1/(2 dt) ≤ cutoff).

    Args:
        tau: torque samples (N, nv) [N·m], one every ``dt``.
        dt: sampling step [s].
        cutoff: frequency [Hz].
    """
    tau = np.asarray(tau, dtype=float)
    if tau.ndim == 1:
        tau = tau[:, None]
    n = tau.shape[0]
    if n < 4 or 0.5 / dt <= cutoff or not np.isfinite(tau).all():
        return float("nan")
    spectrum = np.fft.rfft(tau - tau.mean(axis=0), axis=0)
    frequencies = np.fft.rfftfreq(n, dt)
    weights = np.full(frequencies.shape, 2.0)
    if n % 2 == 0:
        weights[-1] = 1.0
    above = frequencies > cutoff
    power = (weights[above, None] * np.abs(spectrum[above]) ** 2).sum() / n**2
    return float(power)


def comparison_metrics(
    scenario: Scenario, result: SimulationResult, t_from: float
) -> dict[str, float]:
    """The comparison metrics of :data:`METRICS` for a finished run (NaN where a window is
    empty or the run logged no reference), measured in the world the plant simulated
    (:meth:`~hybridctl.results.result.SimulationResult.world_metrics`: the tool point, the contact
    force and the surfaces are the true ones; the reference is the controller's)."""
    late = np.flatnonzero(result.t >= t_from)
    robot = scenario.constraint.robot
    q, q_d = result.q[late], result.q_d[late]
    known = np.isfinite(q_d).all(axis=1)
    if known.any():
        if q.shape[1] == result.v.shape[1]:
            differences = q[known] - q_d[known]
        else:
            differences = robot.coordinate_differences(q_d[known], q[known])
        joint_max, joint_rms = _max(np.abs(differences)), _rms(differences)
    else:
        joint_max = joint_rms = float("nan")
    # without a world the plant's constraint is the scenario's (no model to load again)
    world = result.world_metrics(
        t_from,
        scenario.rank_loss_window or 0.0,
        constraint=None if result.had_world else scenario.constraint,
        nominal=robot,
        tool_samples=TOOL_SAMPLES,
    )
    tau = result.tau[late]
    return {
        "tool_error_max": world.tool_error_max,
        "tool_error_rms": world.tool_error_rms,
        "joint_error_max": joint_max,
        "joint_error_rms": joint_rms,
        "force_error_max": world.force_error_max,
        "force_error_rms": world.force_error_rms,
        "phi_max": result.contact_violation(0.0),
        "penetration": result.penetration(t_from),
        "out_of_contact": world.time_out_of_contact,
        "pulling": world.time_pulling,
        "impacts": float(world.impacts),
        "torque_rms": _rms(tau.ravel()),
        "chattering": torque_power_above(tau, result.dt) if tau.size else float("nan"),
    }


def claim_column(name: str) -> str:
    """``claim_<slug>`` of a claim's name (lower case, runs of other characters as ``_``)."""
    return "claim_" + re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def claim_columns(claims: Iterable[Claim]) -> dict[str, Any]:
    """The claims table as columns: measured value and verdict per claim, and ``claims_hold``
    (every claim with a verdict holds)."""
    columns: dict[str, Any] = {}
    verdicts = []
    for claim in claims:
        column = claim_column(claim.name)
        columns[column] = float(claim.measured)
        columns[f"{column}_holds"] = None if claim.holds is None else bool(claim.holds)
        if claim.holds is not None:
            verdicts.append(bool(claim.holds))
    columns["claims_hold"] = all(verdicts)
    return columns


def claim_descriptions(claims: Iterable[Claim]) -> dict[str, dict[str, str]]:
    """``claim_<slug>`` → the claim's name, what it claims and the unit of its measure."""
    return {
        claim_column(c.name): {"name": c.name, "claimed": c.claimed, "unit": c.unit} for c in claims
    }
