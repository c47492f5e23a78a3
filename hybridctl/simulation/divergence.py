"""Divergence: the one check every stepper applies, the explanation of what went wrong, and the
gains' stability checks before a run (:func:`check_run_gains`)."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numba import njit

from hybridctl.controllers.stability import GainCheck, gain_checks, log_checks
from hybridctl.exceptions import SimulationDiverged

__all__ = ["check_run_gains", "divergence_error", "is_runaway", "likely_causes"]

logger = logging.getLogger(__name__)


@njit(cache=True)
def is_runaway(
    q_next: np.ndarray,
    v_next: np.ndarray,
    lam: np.ndarray,
    rank_deficient: bool,
    velocity_limit: float,
    force_limit: float,
) -> bool:
    """True when the step reached a non-finite state, ‖v⁺‖₂ ≥ the velocity limit, or
    ‖λ‖₂ ≥ the force limit away from rank loss (where λ is the regularised multiplier)."""
    q2 = 0.0
    for i in range(q_next.shape[0]):
        q2 += q_next[i] * q_next[i]
    if not q2 < np.inf:
        return True
    v2 = 0.0
    for i in range(v_next.shape[0]):
        v2 += v_next[i] * v_next[i]
    if not v2 < velocity_limit * velocity_limit:
        return True
    lam2 = 0.0
    for i in range(lam.shape[0]):
        lam2 += lam[i] * lam[i]
    return not (lam2 < np.inf and (rank_deficient or lam2 < force_limit * force_limit))


def _norm(x: np.ndarray) -> float:
    """‖x‖₂ without overflow (the norm :func:`is_runaway` compares with the limits)."""
    scale = float(np.max(np.abs(x))) if x.size else 0.0
    if scale == 0.0 or not np.isfinite(scale):
        return scale
    return scale * float(np.sqrt(np.sum((x / scale) ** 2)))


def _cause(v_next: np.ndarray, lam: np.ndarray, velocity_limit: float, force_limit: float) -> str:
    """Which test of :func:`is_runaway` failed, in its order and with its Euclidean norms: a
    velocity that is not finite or reaches its limit, then a force that is not finite or reaches
    its limit (named even at rank loss, where the check leaves λ's size out), else the
    configuration (the one remaining test)."""
    if not np.isfinite(v_next).all():
        return "a non-finite velocity v⁺"
    speed = _norm(v_next)
    if not speed < velocity_limit:
        return f"‖v⁺‖₂ = {speed:.3e} rad/s ≥ the velocity limit {velocity_limit:.3g} rad/s"
    if not np.isfinite(lam).all():
        return "a non-finite constraint force λ"
    force = _norm(lam)
    if not force < force_limit:
        return f"‖λ‖₂ = {force:.3e} N ≥ the force limit {force_limit:.3g} N"
    return "a non-finite configuration q⁺"


def _run_checks(setup: Any) -> list[GainCheck]:
    """:func:`~hybridctl.controllers.stability.gain_checks` of a run (a
    :class:`~hybridctl.simulation.loop.RunSetup`) at its start q0, on the plant's M(q0) and
    viscous friction."""
    from hybridctl.plant.friction import JointFriction

    robot = setup.plant.robot
    friction = getattr(setup.plant, "friction", None)
    viscous = friction.parameters(robot.nv).viscous if isinstance(friction, JointFriction) else 0.0
    return gain_checks(
        setup.controller,
        robot.mass_matrix(setup.q0),
        setup.dt,
        sensor=setup.sensor,
        timing=setup.timing,
        viscous=viscous,
    )


def check_run_gains(setup: Any) -> None:
    """Before a run: log a warning for each of the controller's gains beyond (or within 10 % of)
    its discrete stability bound at the run's step, control period and sensor delay (the
    policy of :func:`~hybridctl.controllers.stability.check_gains` with ``strict=False``: the
    run the user asked for still runs, and its divergence message names the bound). The step's
    own check at dt is left to :func:`hybridctl.simulation.loop.simulate`'s step warning
    (semi-implicit Euler only), which it would repeat."""
    log_checks([c for c in _run_checks(setup) if c.kind != "step"], log=logger)


def likely_causes(setup: Any) -> list[str]:
    """The bounds a run's gains violate at its start (one line each; empty when none does):
    a step too large for the fastest mode, a control period too long for it, a force-loop gain
    too high for the sensor's delay."""
    try:
        return [c.message for c in _run_checks(setup) if c.violated]
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):  # never mask the divergence
        logger.debug("no gain check for the divergence message", exc_info=True)
        return []


SINGULAR_POINT = 0.01
"""σ_min(J_x) [m/rad] below which the divergence message calls the tool point singular."""


def _point_singularity(controller: Any, q: np.ndarray) -> float | None:
    """σ_min(J_x) (of its min(3, nv) largest singular values) at q for a task-space law whose
    tool point is singular there (below :data:`SINGULAR_POINT`), else None."""
    constraint: Any = getattr(controller, "constraint", None)
    if not getattr(controller, "task_space", False) or not hasattr(constraint, "frame"):
        return None
    robot = constraint.robot
    if not np.isfinite(q).all():
        return None
    _, J = robot.point_position_and_jacobian(q, constraint.frame, constraint.offset)
    values = np.linalg.svd(J, compute_uv=False)[: min(3, robot.nv)]
    smallest = float(values.min())
    return smallest if smallest < SINGULAR_POINT else None


def _feeds_force_back_algebraically(setup: Any) -> bool:
    """Whether the run's law feeds the measured force back through its command's T (the paper's
    A_λ, computed torque's k_f) rather than through its own state (True when unknown)."""
    gains = getattr(getattr(setup, "controller", None), "gains", None)
    force_loop_gains = getattr(gains, "force_loop_gains", None)
    if force_loop_gains is None:
        return True
    algebraic = [
        value for name, (value, _) in force_loop_gains().items() if name in ("A_lambda", "k_f")
    ]
    return any(
        value is not None and np.any(np.asarray(value, dtype=float) != 0) for value in algebraic
    )


def divergence_error(
    t: float,
    k: int,
    v_next: np.ndarray,
    lam: np.ndarray,
    *,
    plant_kind: str,
    sensor: Any,
    force_feedback: bool,
    limits: tuple[float, float],
    setup: Any = None,
    q: np.ndarray | None = None,
) -> SimulationDiverged:
    """The error of a runaway step at t [s] (step k), with its likely cause (the norms are taken
    without overflow, :func:`_norm`): with the run's ``setup``, the stability bounds its gains
    violate at q0 (:func:`likely_causes`) come first, then the plant's and the sensor's notes."""
    velocity_limit, force_limit = limits
    what = _cause(v_next, lam, velocity_limit, force_limit)
    message = f"the simulation diverged at t = {t:.4f} s (step {k}): {what}."
    causes = [] if setup is None else likely_causes(setup)
    if causes:
        message += " Likely cause: " + "; ".join(causes) + "."
    if plant_kind == "compliant":
        message += (
            " The contact is a stiff spring-damper: with force feedback through the ideal "
            "sensor its effective stiffness and damping grow by (1 + A_λ), and an explicit step "
            "is stable only while dt·√(k_eff/m) and dt·c_eff/m stay small: reduce dt, the "
            "contact stiffness or A_λ."
        )
    singular = None if setup is None or q is None else _point_singularity(setup.controller, q)
    if singular is not None:
        message += (
            f" The tool point is at a kinematic singularity: σ_min(J_x) = {singular:.2g} m/rad "
            f"at the state reached (below {SINGULAR_POINT:g}). A task-space law commands the "
            "point through J_x⁺ and has no authority there (a law in the constraint's reduced "
            "coordinates, such as the paper's, passes through it)."
        )
    delayed = sensor.kind == "sampled" or plant_kind == "mujoco"
    if (
        singular is None
        and delayed
        and force_feedback
        and not _feeds_force_back_algebraically(setup)
    ):
        message += (
            " The force loop is closed through a delayed measurement and the law's own state "
            "(an integral of the force error): it is stable while K_I·T_c stays below the "
            "discrete bound of the loop's delay (hybridctl.controllers.stability); lower the "
            "integral gain (or force_loop_fraction), or shorten the sensor's latency."
        )
    elif singular is None and delayed and force_feedback:
        alpha = getattr(sensor, "alpha", 1.0)
        message += (
            (
                " MuJoCo's contact force is the previous step's (its solver cannot close the "
                "algebraic loop)."
                if plant_kind == "mujoco"
                else ""
            )
            + " The force loop is closed through a sampled sensor: with λ_meas one sample old, "
            "λ_k = δ_k + G λ_meas,k-1 where G is the force-feedback gain through the constraint "
            "(−A_λ for the paper's law), so the force error follows "
            f"e_k = (1 − α + α G) e_(k−1) with α = {alpha:.3g}; it grows whenever |1 − α(1 + A_λ)| "
            "> 1, i.e. for A_λ > 1 without filtering (the paper uses A_λ = 10; "
            "docs/paper-notes.md item 4). "
            "Use the ideal sensor (the loop solved jointly, as the paper's analysis assumes), "
            "A_λ < 1, or a filter with α < 2 / (1 + A_λ)."
        )
    return SimulationDiverged(message, time=t, step=k)
