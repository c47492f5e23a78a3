"""The simulation loop: a plant, a controller, a sensor and an integrator, step by step."""

from __future__ import annotations

import logging
import sys
from typing import Any

import numpy as np
from tqdm import tqdm

from hybridctl.controllers.base import Controller, ControllerInput
from hybridctl.exceptions import InitialStateError, InvalidParameterError, SimulationDiverged
from hybridctl.integrators import INTEGRATORS
from hybridctl.plant.base import Plant
from hybridctl.plant.sensors import ForceSensor, IdealForceSensor
from hybridctl.result import SimulationResult

__all__ = ["simulate"]

logger = logging.getLogger(__name__)

_PROGRESS_CHUNK = 2000


def _check_positive(value: float, name: str, unit: str) -> float:
    number = float(value)
    if not (np.isfinite(number) and number > 0):
        raise InvalidParameterError(
            f"{name} must be a finite positive number [{unit}]; got {value}"
        )
    return number


def simulate(
    plant: Plant,
    controller: Controller,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    *,
    t_end: float,
    dt: float,
    integrator: str = "semi-implicit-euler",
    sensor: ForceSensor | None = None,
    progress: bool | None = None,
    velocity_limit: float = 1e3,
    force_limit: float = 1e10,
    constraint_tolerance: float = 1e-8,
    metadata: dict[str, Any] | None = None,
) -> SimulationResult:
    """Run the closed loop from (q0, v0) for t ∈ [0, t_end] with a fixed step.

    Args:
        plant: the constrained arm.
        controller: the feedback law (called once per step).
        q0: initial configuration (nq,), on the constraint.
        v0: initial velocity (nv,), tangent to the constraint; zero by default.
        t_end: duration [s].
        dt: step [s].
        integrator: ``"semi-implicit-euler"`` or ``"rk4"``.
        sensor: force sensor; :class:`~hybridctl.plant.sensors.IdealForceSensor` by default.
        progress: show a progress bar; by default when stderr is a terminal and the run has
            ≥ 20 000 steps.
        velocity_limit: ‖v‖_∞ beyond which the run counts as diverged [rad/s].
        force_limit: ‖λ‖_∞ beyond which the run counts as diverged [N] (not applied at steps of
            rank loss, where λ is the regularised multiplier).
        constraint_tolerance: max |Φ(q0)| and |J_Φ v0| accepted for a rigid plant.
        metadata: extra entries for the result's metadata (e.g. the scenario name).

    Raises:
        InitialStateError: q0 off the constraint or v0 across it (rigid plant).
        SimulationDiverged: a non-finite or runaway state; the message says when and why.
    """
    robot, constraint = plant.robot, plant.constraint
    dt = _check_positive(dt, "dt", "s")
    t_end = _check_positive(t_end, "t_end", "s")
    if integrator not in INTEGRATORS:
        raise InvalidParameterError(
            f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}"
        )
    step = INTEGRATORS[integrator]
    q = robot.check_configuration(q0).copy()
    v = np.zeros(robot.nv) if v0 is None else robot.check_velocity(v0).copy()
    if plant.kind == "rigid":
        _check_initial_state(constraint, q, v, constraint_tolerance)
    sensor = IdealForceSensor() if sensor is None else sensor
    sensor.reset(constraint.m, dt)
    controller.reset()

    n = round(t_end / dt) + 1
    nq, nv, m = robot.nq, robot.nv, constraint.m
    log = {
        "t": np.arange(n) * dt,
        "q": np.empty((n, nq)),
        "v": np.empty((n, nv)),
        "tau": np.empty((n, nv)),
        "lam": np.empty((n, m)),
        "lam_d": np.full((n, m), np.nan),
        "q_d": np.full((n, nq), np.nan),
        "v_d": np.full((n, nv), np.nan),
        "friction": np.empty((n, nv)),
        "disturbance": np.empty((n, nv)),
        "phi": np.empty((n, m)),
        "sigma_min": np.empty(n),
        "rank_deficient": np.zeros(n, dtype=bool),
    }
    show = progress if progress is not None else (n >= 20_000 and sys.stderr.isatty())
    bar = tqdm(total=n, unit="step", disable=not show, leave=False, desc="simulating")
    lam_previous = np.zeros(m)
    times = log["t"]
    log_q, log_v, log_tau, log_lam = log["q"], log["v"], log["tau"], log["lam"]
    log_friction, log_disturbance, log_phi = log["friction"], log["disturbance"], log["phi"]
    log_sigma, log_rank = log["sigma_min"], log["rank_deficient"]
    log_q_d, log_v_d, log_lam_d = log["q_d"], log["v_d"], log["lam_d"]
    speed_limit2, force_limit2 = velocity_limit**2, force_limit**2
    last = n - 1
    for k in range(n):
        t = float(times[k])
        command = controller(t, ControllerInput(q, v, lam_previous))
        lam_measured = sensor.measure()
        if k < last:
            q_next, v_next, evaluation = step(plant, t, q, v, command, lam_measured, dt)
        else:
            evaluation = plant.evaluate(t, q, v, command, lam_measured)
        log_q[k] = q
        log_v[k] = v
        log_tau[k] = evaluation.tau
        log_friction[k] = evaluation.friction
        log_disturbance[k] = evaluation.disturbance
        log_phi[k] = evaluation.phi
        log_sigma[k] = evaluation.sigma_min
        log_rank[k] = evaluation.rank_deficient
        if command.q_desired is not None:
            log_q_d[k] = command.q_desired
        if command.v_desired is not None:
            log_v_d[k] = command.v_desired
        if command.lam_desired is not None:
            log_lam_d[k] = command.lam_desired
        if k == last:
            log_lam[k] = evaluation.lam
            break
        lam = evaluation.lam
        # squared norms propagate NaN and inf, so one comparison each catches them too
        if (
            not (v_next @ v_next < speed_limit2)
            or not (evaluation.rank_deficient or lam @ lam < force_limit2)
            or not (q_next @ q_next < np.inf)
        ):
            bar.close()
            raise SimulationDiverged(
                _divergence_message(
                    t, k, v_next, evaluation, plant, sensor, command, velocity_limit, force_limit
                ),
                time=t,
                step=k,
            )
        q, v, impulse = plant.correct(q_next, v_next)
        if impulse is not None:
            lam = lam + impulse / dt
        log_lam[k] = lam
        sensor.update(lam)
        lam_previous = lam
        if k % _PROGRESS_CHUNK == 0 and k:
            bar.update(_PROGRESS_CHUNK)
    bar.close()
    info = {
        "robot": robot.describe(),
        "constraint": constraint.describe(),
        "plant": plant.describe(),
        "sensor": sensor.describe(),
        "integrator": integrator,
        "dt": dt,
        "t_end": t_end,
        "controller": controller.describe(),
        **(metadata or {}),
    }
    rank_loss_steps = int(log["rank_deficient"].sum())
    if rank_loss_steps:
        logger.info("%d of %d steps at rank loss of J_Φ (λ regularised there)", rank_loss_steps, n)
    return SimulationResult(**log, metadata=info)


def _check_initial_state(constraint: Any, q: np.ndarray, v: np.ndarray, tolerance: float) -> None:
    phi = constraint.phi(q)
    if np.abs(phi).max() > tolerance:
        raise InitialStateError(
            f"the initial configuration is off the constraint: |Φ(q0)| = {np.abs(phi).max():.3e} "
            f"> {tolerance:.1e}; start from constraint.project(q0) = "
            f"{np.round(constraint.project(q), 6).tolist()}"
        )
    normal_velocity = constraint.jacobian(q) @ v
    if np.abs(normal_velocity).max() > tolerance:
        raise InitialStateError(
            f"the initial velocity crosses the constraint: |J_Φ v0| = "
            f"{np.abs(normal_velocity).max():.3e} > {tolerance:.1e}; use a tangent velocity "
            "such as constraint.tangent_velocity(q0, v0)"
        )


def _divergence_message(
    t: float,
    k: int,
    v_next: np.ndarray,
    evaluation: Any,
    plant: Plant,
    sensor: ForceSensor,
    command: Any,
    velocity_limit: float,
    force_limit: float,
) -> str:
    what = (
        f"‖v‖ = {np.abs(v_next).max():.3e} rad/s (limit {velocity_limit:.0e})"
        if np.isfinite(v_next).all()
        else "a non-finite velocity"
    )
    if np.isfinite(evaluation.lam).all() and np.abs(evaluation.lam).max() >= force_limit:
        what = f"‖λ‖ = {np.abs(evaluation.lam).max():.3e} N (limit {force_limit:.0e})"
    message = f"the simulation diverged at t = {t:.4f} s (step {k}): {what}."
    if plant.kind == "compliant":
        message += (
            " The contact is a stiff spring-damper: with force feedback through the ideal "
            "sensor its effective stiffness and damping grow by (1 + A_λ), and an explicit step "
            "is stable only while dt·√(k_eff/m) and dt·c_eff/m stay small: reduce dt, the "
            "contact stiffness or A_λ."
        )
    if sensor.kind == "sampled" and command.force_feedback is not None:
        alpha = getattr(sensor, "alpha", 1.0)
        message += (
            " The force loop is closed through a sampled sensor: with λ_meas one sample old, "
            "λ_k = δ_k + G λ_meas,k-1 where G is the force-feedback gain through the constraint "
            "(−A_λ for the paper's law), so the force error follows "
            f"e_k = (1 − α + α G) e_(k−1) with α = {alpha:.3g}; it grows whenever |1 − α(1 + A_λ)| "
            "> 1, i.e. for A_λ > 1 without filtering (the paper uses A_λ = 10; NOTES item 4). "
            "Use the ideal sensor (the loop solved jointly, as the paper's analysis assumes), "
            "A_λ < 1, or a filter with α < 2 / (1 + A_λ)."
        )
    return message
