"""The simulation loop: a plant, a controller, a sensor and an integrator, step by step."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from tqdm import tqdm

from hybridctl.controllers.base import Command, Controller, ControllerInput
from hybridctl.controllers.fnn_smc import FNNSlidingModeController, SlidingModeKernel
from hybridctl.exceptions import InitialStateError, InvalidParameterError, SimulationDiverged
from hybridctl.integrators import INTEGRATORS, StepFunction
from hybridctl.kernels import fnn_smc_rigid_step
from hybridctl.plant.base import Plant, PlantEvaluation
from hybridctl.plant.rigid import RigidPlant
from hybridctl.plant.sensors import ForceSensor, IdealForceSensor
from hybridctl.result import SimulationResult

__all__ = ["simulate"]

logger = logging.getLogger(__name__)

_PROGRESS_CHUNK = 2000

Observer = Callable[[float, np.ndarray, np.ndarray, np.ndarray], None]
"""``observer(t, q, v, λ)``: told of every state the simulation reaches."""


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
    compiled: bool = True,
    observer: Observer | None = None,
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
        observer: called as ``observer(t, q, v, λ)`` after every step (e.g.
            :meth:`hybridctl.viewer.LiveViewer.follow`, which shows the run while it happens).
        compiled: take each step in one compiled call where the combination allows it (the
            FNN sliding-mode law or its plain variant with σ as FNN input, on a rigid plant
            sharing the controller's constraint, ideal sensor, semi-implicit Euler); the same
            arithmetic as the object-by-object loop (tested), 1.7 times as fast on the paper's
            arm.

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
    log = _Log(
        t=np.arange(n) * dt,
        q=np.empty((n, nq)),
        v=np.empty((n, nv)),
        tau=np.empty((n, nv)),
        lam=np.empty((n, m)),
        friction=np.empty((n, nv)),
        disturbance=np.empty((n, nv)),
        phi=np.empty((n, m)),
        sigma_min=np.empty(n),
        rank_deficient=np.zeros(n, dtype=bool),
        q_d=np.full((n, nq), np.nan),
        v_d=np.full((n, nv), np.nan),
        lam_d=np.full((n, m), np.nan),
    )
    show = progress if progress is not None else (n >= 20_000 and sys.stderr.isatty())
    bar = tqdm(total=n, unit="step", disable=not show, leave=False, desc="simulating")
    limits = (velocity_limit, force_limit)
    fast = _compiled_step_inputs(plant, controller, sensor, integrator) if compiled else None
    try:
        if fast is None:
            _generic_loop(plant, controller, sensor, step, q, v, log, dt, limits, bar, observer)
        else:
            _compiled_loop(*fast, q, v, log, dt, limits, bar, observer)
    finally:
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
    rank_loss_steps = int(log.rank_deficient.sum())
    if rank_loss_steps:
        logger.info("%d of %d steps at rank loss of J_Φ (λ regularised there)", rank_loss_steps, n)
    return SimulationResult(**log._asdict(), metadata=info)


class _Log(NamedTuple):
    """The per-step arrays of a run, filled in place (see :class:`SimulationResult`)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    friction: np.ndarray
    disturbance: np.ndarray
    phi: np.ndarray
    sigma_min: np.ndarray
    rank_deficient: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    lam_d: np.ndarray


def _generic_loop(
    plant: Plant,
    controller: Controller,
    sensor: ForceSensor,
    step: StepFunction,
    q: np.ndarray,
    v: np.ndarray,
    log: _Log,
    dt: float,
    limits: tuple[float, float],
    bar: tqdm,
    observer: Observer | None,
) -> None:
    """Object by object: controller, sensor, integrator step, correction, log."""
    m = plant.constraint.m
    lam_previous = np.zeros(m)
    times = log.t
    log_q, log_v, log_tau, log_lam = log.q, log.v, log.tau, log.lam
    log_friction, log_disturbance, log_phi = log.friction, log.disturbance, log.phi
    log_sigma, log_rank = log.sigma_min, log.rank_deficient
    log_q_d, log_v_d, log_lam_d = log.q_d, log.v_d, log.lam_d
    last = len(times) - 1
    for k in range(len(times)):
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
        _check_divergence(t, k, q_next, v_next, evaluation, plant, sensor, command, limits)
        q, v, impulse = plant.correct(q_next, v_next)
        lam = evaluation.lam if impulse is None else evaluation.lam + impulse / dt
        log_lam[k] = lam
        sensor.update(lam)
        lam_previous = lam
        if observer is not None:
            observer(t + dt, q, v, lam)
        if k % _PROGRESS_CHUNK == 0 and k:
            bar.update(_PROGRESS_CHUNK)


def _compiled_step_inputs(
    plant: Plant, controller: Controller, sensor: ForceSensor, integrator: str
) -> tuple[RigidPlant, FNNSlidingModeController, SlidingModeKernel] | None:
    """The plant, controller and kernel data where the compiled step applies, else None."""
    if not (
        isinstance(controller, FNNSlidingModeController)
        and isinstance(plant, RigidPlant)
        and isinstance(sensor, IdealForceSensor)
        and integrator == "semi-implicit-euler"
        and controller.constraint is plant.constraint
    ):
        return None
    law = controller.kernel()
    return None if law is None else (plant, controller, law)


def _compiled_loop(
    plant: RigidPlant,
    controller: FNNSlidingModeController,
    law: SlidingModeKernel,
    q: np.ndarray,
    v: np.ndarray,
    log: _Log,
    dt: float,
    limits: tuple[float, float],
    bar: tqdm,
    observer: Observer | None,
) -> None:
    """One compiled call per step (:func:`hybridctl.kernels.fnn_smc_rigid_step`) between the
    Pinocchio evaluation of the state and the correction: the same arithmetic as
    :func:`_generic_loop` with the same objects."""
    constraint, robot = plant.constraint, plant.robot
    reference, disturbance_of = controller.reference, plant.disturbance
    flags, viscous, coulomb, inverse_smoothing = plant.kernel_parameters()
    q_indices, v_indices = constraint.independent_q_indices, constraint.independent_indices
    dependent = constraint.tangent.dependent
    times = log.t
    log_q, log_v, log_tau, log_lam = log.q, log.v, log.tau, log.lam
    log_friction, log_disturbance, log_phi = log.friction, log.disturbance, log.phi
    log_sigma, log_rank = log.sigma_min, log.rank_deficient
    log_q_d, log_v_d, log_lam_d = log.q_d, log.v_d, log.lam_d
    last = len(times) - 1
    sensor = IdealForceSensor()
    logs = (log_q, log_v, log_tau, log_lam, log_friction, log_disturbance, log_phi)
    speed_limit2, force_limit2 = limits[0] ** 2, limits[1] ** 2
    k1, k_d, k_r, A, boundary_layer, use_fnn, W, c, b, gammas, W_rate, c_rate, b_rate = law
    terms_of, basis_of, reference_at = constraint.terms, constraint.nullspace_info, reference.at
    elapsed_at, record_call = controller.elapsed_since_last_call, controller.record_call
    for k in range(len(times)):
        t = float(times[k])
        terms = terms_of(q, v)
        M, M_inv, bias, phi, J, Jdot_v = terms
        info = basis_of(q, J)
        target = reference_at(t)
        disturbance = disturbance_of(t)
        plant.remember_jacobian(J)
        v_next, lam, speed2, finite = fnn_smc_rigid_step(
            k, q, v, q_indices, v_indices, M, M_inv, bias, J, Jdot_v, phi, info.L, dependent,
            info.rank_deficient, target.q_a, target.v_a, target.lam, k1, k_d, k_r, A,
            boundary_layer, use_fnn, W, c, b, gammas, W_rate, c_rate, b_rate, elapsed_at(t),
            viscous, coulomb, inverse_smoothing, disturbance, flags, dt, logs,
        )  # fmt: skip
        record_call(t)
        if not finite:
            raise SimulationDiverged(
                f"the FNN's adaptive update made its state non-finite at t = {t:.4f} s",
                time=t,
                step=k,
            )
        log_sigma[k] = info.sigma_min
        log_rank[k] = info.rank_deficient
        if target.q is not None:
            log_q_d[k] = target.q
        if target.v is not None:
            log_v_d[k] = target.v
        log_lam_d[k] = target.lam
        if k == last:
            break
        q_next = robot.integrate(q, dt * v_next, check=False)
        if not (speed2 < speed_limit2 and (info.rank_deficient or lam @ lam < force_limit2)):
            evaluation = PlantEvaluation(
                (v_next - v) / dt,
                lam,
                log_tau[k],
                log_friction[k],
                disturbance,
                phi,
                info.sigma_min,
                info.rank_deficient,
            )
            command = Command(log_tau[k], -(J.T * A))
            _check_divergence(t, k, q_next, v_next, evaluation, plant, sensor, command, limits)
        q, v, impulse = plant.correct(q_next, v_next)
        if impulse is not None:
            log_lam[k] = lam + impulse / dt
        if observer is not None:
            observer(t + dt, q, v, log_lam[k])
        if k % _PROGRESS_CHUNK == 0 and k:
            bar.update(_PROGRESS_CHUNK)


def _check_divergence(
    t: float,
    k: int,
    q_next: np.ndarray,
    v_next: np.ndarray,
    evaluation: PlantEvaluation,
    plant: Plant,
    sensor: ForceSensor,
    command: Command,
    limits: tuple[float, float],
) -> None:
    """Raise SimulationDiverged on a non-finite or runaway step (squared norms propagate NaN)."""
    lam = evaluation.lam
    if (
        v_next @ v_next < limits[0] ** 2
        and (evaluation.rank_deficient or lam @ lam < limits[1] ** 2)
        and q_next @ q_next < np.inf
    ):
        return
    raise SimulationDiverged(
        _divergence_message(t, k, v_next, evaluation, plant, sensor, command, *limits),
        time=t,
        step=k,
    )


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
            "> 1, i.e. for A_λ > 1 without filtering (the paper uses A_λ = 10; "
            "docs/paper-notes.md item 4). "
            "Use the ideal sensor (the loop solved jointly, as the paper's analysis assumes), "
            "A_λ < 1, or a filter with α < 2 / (1 + A_λ)."
        )
    return message
