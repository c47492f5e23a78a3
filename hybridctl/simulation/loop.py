"""The simulation loop: one loop for every controller, plant and sensor (see the step protocol,
:mod:`hybridctl.simulation.steppers`)."""

from __future__ import annotations

import inspect
import logging
import math
import sys
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from tqdm import tqdm

from constraints import SurfaceUnreachable
from constraints.constraint import Constraint
from hybridctl.budget import check_count
from hybridctl.controllers.base import Controller
from hybridctl.controllers.gains import STEP_BOUND
from hybridctl.exceptions import (
    InitialStateError,
    InvalidParameterError,
    SimulationDiverged,
    UnsupportedMovingSurface,
)
from hybridctl.hardware.actuators import ActuatorModel
from hybridctl.hardware.encoders import Encoders
from hybridctl.hardware.record import Hardware
from hybridctl.hardware.sensors import ForceSensor
from hybridctl.hardware.timing import ControlTiming
from hybridctl.plant.base import Plant
from hybridctl.plant.friction import JointFriction
from hybridctl.references.base import (
    LIMIT_CHECK_SAMPLES,
    ReferenceTable,
    check_fits,
    check_within_limits,
)
from hybridctl.results.result import SimulationResult
from hybridctl.simulation.compiled_setup import compiled_parts
from hybridctl.simulation.divergence import check_run_gains, divergence_error
from hybridctl.simulation.log import SimulationLog
from hybridctl.simulation.options import SimulationOptions
from hybridctl.simulation.steppers import (
    DIVERGED,
    LAW_NOT_FINITE,
    CompiledStepper,
    ObjectStepper,
    Stepper,
)
from hybridctl.validation import is_number

__all__ = ["Observer", "RunSetup", "simulate"]

logger = logging.getLogger(__name__)

_PROGRESS_CHUNK = 2000

Observer = Callable[[float, np.ndarray, np.ndarray, np.ndarray], None]
"""``observer(t, q, v, λ)``: told of every state the simulation reaches."""


class RunSetup(NamedTuple):
    """Everything a stepper needs to know about the run it takes the steps of."""

    plant: Plant
    controller: Controller
    sensor: ForceSensor
    integrator: str
    dt: float
    steps: int
    """N, the number of logged steps (t_k = k dt, k < N)."""
    times: np.ndarray
    """(N,) [s]."""
    q0: np.ndarray
    v0: np.ndarray
    limits: tuple[float, float]
    """(velocity limit [rad/s], force limit [N])."""
    correction_tolerances: tuple[float, float]
    """(|Φ| [m], |J_Φ v| [m/s]) accepted without a post-step correction."""
    reference_table: ReferenceTable | None
    """The controller's reference on the time grid (compiled stepper only)."""
    timing: ControlTiming
    """When the controller runs and when its torque acts."""
    control_period: int
    """T_c in simulation steps."""
    actuators: ActuatorModel | None
    """Torque limits and lag between the command and the joints (None: none)."""
    encoders: Encoders
    """The joint encoders the controller reads."""


def _check_positive(value: float, name: str, unit: str) -> float:
    """A finite number > 0 (an int or a float, not a string or a bool)."""
    if not (is_number(value) and np.isfinite(value) and value > 0):
        raise InvalidParameterError(
            f"{name} must be a finite positive number [{unit}]; got {value!r}"
        )
    return float(value)


def _bytes_per_step(nq: int, nv: int, m: int) -> float:
    """What one step of a run holds [bytes]: its log (q, v, τ, λ, friction, disturbance, Φ, the
    reference's q_d, v_d, λ_d, the contact force, the reading, the impulse), its row of the
    reference table and of the disturbance, an upper bound over the laws."""
    return 8.0 * (3 * nq + 10 * nv + 8 * m + 20)


def _check_same_joints(plant: Plant, controller: Controller) -> None:
    """The controller's model reads the plant's q and v: the same numbers of coordinates."""
    model = getattr(controller, "constraint", None)
    if model is None:
        return
    mine, theirs = plant.robot, model.robot
    if (mine.nq, mine.nv) != (theirs.nq, theirs.nv):
        raise InvalidParameterError(
            f"the controller's model is the robot '{theirs.name}' (nq = {theirs.nq}, nv = "
            f"{theirs.nv}) and the plant is '{mine.name}' (nq = {mine.nq}, nv = {mine.nv}): "
            "the controller reads the plant's joints, so build both on arms of the same joints"
        )


def _check_reference(controller: Controller, t_end: float, dt: float) -> None:
    """The controller's reference fits its model (:func:`~hybridctl.references.check_fits`)
    and its arm can follow it over the run (:func:`~hybridctl.references.check_within_limits`)."""
    model, reference = controller.constraint, controller.reference
    if model is not None and reference is not None and hasattr(model, "n_independent"):
        check_fits(reference, model)
        count = min(round(t_end / dt) + 1, LIMIT_CHECK_SAMPLES)
        check_within_limits(reference, model.robot, np.linspace(0.0, t_end, count), model)


def _check_duration(t_end: float, dt: float) -> float:
    """t_end ≥ dt, rounded down to a whole number of steps (with a warning when it is not one)."""
    if t_end < dt:
        raise InvalidParameterError(
            f"t_end = {t_end:g} s is shorter than one step dt = {dt:g} s: a run needs "
            "t_end ≥ dt (lengthen t_end or shorten dt)"
        )
    steps = t_end / dt
    whole = round(steps)
    if abs(steps - whole) <= 1e-9 * steps:
        return t_end
    whole = math.floor(steps)
    logger.warning(
        "t_end = %g s is not a multiple of dt = %g s: the run takes %d steps and ends at "
        "t = %g s (t_end rounded down to a whole number of steps)",
        t_end,
        dt,
        whole,
        whole * dt,
    )
    return whole * dt


def _check_step(
    plant: Plant, controller: Controller, q: np.ndarray, dt: float, integrator: str
) -> None:
    """Warn when dt exceeds the semi-implicit Euler bound of the closed loop's fastest mode
    (:meth:`~hybridctl.controllers.gains.FNNSMCGains.step_limit`), estimated at q0."""
    step_limit = getattr(getattr(controller, "gains", None), "step_limit", None)
    if integrator != "semi-implicit-euler" or step_limit is None:
        return
    friction = getattr(plant, "friction", None)
    robot = plant.robot
    viscous = friction.parameters(robot.nv).viscous if isinstance(friction, JointFriction) else 0.0
    try:
        limit = step_limit(robot.mass_matrix(q), viscous)
    except InvalidParameterError:  # gains sized for a model of other joints than the plant's
        return
    if limit.step_number(dt) >= STEP_BOUND:
        logger.warning("%s", limit.message(dt))


def _check_moving(plant: Plant, controller: Controller) -> None:
    """A moving surface (a time-dependent constraint) runs on a plant and with a law that take
    its time terms (:attr:`~hybridctl.plant.base.Plant.moving_surfaces`,
    :attr:`~hybridctl.controllers.base.Controller.moving_surfaces`).

    Raises:
        UnsupportedMovingSurface: another plant, or another law.
    """
    model = getattr(controller, "constraint", None)
    if not (plant.constraint.time_dependent or getattr(model, "time_dependent", False)):
        return
    if not plant.moving_surfaces:
        raise UnsupportedMovingSurface(
            type(plant).__name__,
            "the rigid, the compliant and a compliant contact plant hold a surface that moves "
            "(a rigid contact's impact and MuJoCo's model are of a surface at rest)",
        )
    if not controller.moving_surfaces:
        raise UnsupportedMovingSurface(
            f"the controller {getattr(controller, 'name', type(controller).__name__)!r}",
            "its law does not say that it takes the surface's time terms (set moving_surfaces "
            "on a law of one's own, or use a law of the library)",
        )


def _check_observer(observer: Any) -> None:
    """An observer must be callable as ``observer(t, q, v, λ)`` (checked on its signature,
    where Python can read one)."""
    if observer is None:
        return
    if not callable(observer):
        raise InvalidParameterError(
            f"observer must be a function called as observer(t, q, v, λ); got {observer!r}"
        )
    try:
        signature = inspect.signature(observer)
    except (TypeError, ValueError):  # a builtin without a readable signature
        return
    try:
        signature.bind(0.0, None, None, None)
    except TypeError:
        raise InvalidParameterError(
            f"observer must accept four arguments (t, q, v, λ); its signature is "
            f"{getattr(observer, '__name__', 'observer')}{signature}"
        ) from None


def simulate(
    plant: Plant,
    controller: Controller,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    *,
    t_end: float,
    dt: float,
    hardware: Hardware | None = None,
    observer: Observer | None = None,
    progress: bool | None = None,
    options: SimulationOptions | None = None,
) -> SimulationResult:
    """Run the closed loop from (q0, v0) for t ∈ [0, t_end] with a fixed step.

    Every run starts from the same state: the controller is reset, the sensor too, and the
    branch history of the plant's and the controller's tangent bases is forgotten, so that
    running the same objects twice gives the same log. The steps are taken in compiled code
    where every component has a compiled form (see :mod:`hybridctl.simulation.steppers`), object
    by object otherwise; both run the same arithmetic.

    Args:
        plant: the constrained arm.
        controller: the feedback law (called once per step), with its own constraint model.
        q0: initial configuration (nq,), on the constraint.
        v0: initial velocity (nv,), tangent to the constraint; zero by default.
        t_end: duration [s], at least one step; a duration that is not a whole number of
            steps is rounded down to one (N = ⌊t_end / dt⌋ steps, logged as a warning).
        dt: step [s]. A step beyond the semi-implicit Euler bound of the closed loop's
            fastest mode, estimated at q0 from the controller's gains and M(q0)
            (:meth:`~hybridctl.controllers.gains.FNNSMCGains.step_limit`), is logged as a
            warning naming dt, ω·dt and the gain (the run goes on: it may still diverge).
        hardware: the force sensor, encoders, actuators and control timing between the law
            and the plant (:class:`~hybridctl.hardware.record.Hardware`); the idealised
            loop, ``Hardware()``, by default.
        observer: called as ``observer(t, q, v, λ)`` after every step with the state it reached
            (before the post-step correction of the compiled stepper) (e.g.
            :meth:`hybridctl.viewer.LiveViewer.follow`, which shows the run while it happens).
        progress: show a progress bar; by default when stderr is a terminal and the run has
            ≥ 20 000 steps.
        options: the integrator, the stepper, the divergence limits and extra metadata
            (:class:`~hybridctl.simulation.options.SimulationOptions`); its defaults if None.

    Raises:
        InvalidParameterError: t_end or dt not a finite positive number (a string is not
            one), t_end < dt, encoders that cannot read the arm's joints, a stepper that
            cannot run these components.
        InitialStateError: q0 off the constraint or v0 across it (rigid plant).
        SimulationDiverged: a non-finite or runaway state; the message says when and why.
    """
    robot, constraint = plant.robot, plant.constraint
    hardware = Hardware() if hardware is None else hardware
    options = SimulationOptions() if options is None else options
    sensor, encoders, actuators = hardware.sensor, hardware.encoders, hardware.actuators
    timing, limits = hardware.control, options.limits
    dt = _check_positive(dt, "dt", "s")
    t_end = _check_positive(t_end, "t_end", "s")
    check_count(
        t_end / dt,
        _bytes_per_step(robot.nq, robot.nv, constraint.m),
        "steps (its log, reference table and disturbance)",
        f"t_end = {t_end:g} s at dt = {dt:g} s",
    )
    t_end = _check_duration(t_end, dt)
    _check_same_joints(plant, controller)
    _check_moving(plant, controller)
    _check_reference(controller, t_end, dt)
    q = robot.check_configuration(q0).copy()
    v = np.zeros(robot.nv) if v0 is None else robot.check_velocity(v0).copy()
    _check_observer(observer)
    _check_step(plant, controller, q, dt, options.integrator)
    plant.check_step(dt, options.integrator)
    if encoders is not None and not encoders.exact and robot.joint_layout() is None:
        raise InvalidParameterError(
            "quantised or noisy encoders read revolute, prismatic and continuous joints; "
            f"'{robot.name}' has another kind of joint (use exact encoders)"
        )
    _start_run(plant, controller, sensor, dt)
    if plant.kind == "rigid":
        _check_initial_state(constraint, q, v, limits.start_tolerance)

    period = timing.period(dt)
    n = round(t_end / dt) + 1
    times = np.arange(n) * dt
    log = SimulationLog.allocate(
        n, robot.nq, robot.nv, constraint.m, len(controller.learned_output())
    )
    setup = RunSetup(
        plant,
        controller,
        sensor,
        options.integrator,
        dt,
        n,
        times,
        q,
        v,
        (limits.velocity, limits.force),
        (1e-9, 1e-6),
        None,
        timing,
        period,
        actuators,
        Encoders() if encoders is None else encoders,
    )
    controller.prepare_run(
        dt=dt,
        control_period=period,
        sensor=sensor,
        timing=timing,
        contact=plant.contact_description(),
    )
    check_run_gains(setup)  # control period and force loop vs the sensor's delay (warnings)
    chosen = _stepper(setup, log, n, options.stepper)
    show = progress if progress is not None else (n >= 20_000 and sys.stderr.isatty())
    bar = tqdm(total=n, unit="step", disable=not show, leave=False, desc="simulating")
    try:
        _loop(chosen, setup, log, bar, observer)
    finally:
        bar.close()
    info = {
        "robot": robot.describe(),
        "constraint": constraint.describe(),
        "constraint_rows": [row.describe() for row in constraint.row_meanings()],
        "plant": plant.describe(),
        "sensor": sensor.describe(),
        "integrator": options.integrator,
        "dt": dt,
        "t_end": t_end,
        "controller": controller.describe(),
        "control": timing.describe(dt),
        "actuators": None if actuators is None else actuators.describe(robot),
        "encoders": None if encoders is None else encoders.describe(),
        "stepper": _stepper_name(chosen),
        **options.metadata,
    }
    rank_loss_steps = int(log.rank_deficient.sum())
    if rank_loss_steps:
        logger.info("%d of %d steps at rank loss of J_Φ (λ regularised there)", rank_loss_steps, n)
    return SimulationResult(t=times, **log._asdict(), metadata=info)


def _stepper_name(stepper: Stepper) -> str:
    if isinstance(stepper, CompiledStepper):
        return "compiled"
    return "mujoco" if type(stepper).__name__ == "MujocoStepper" else "object"


def _start_run(plant: Plant, controller: Controller, sensor: ForceSensor, dt: float) -> None:
    """Every component back to its initial state: the run owns its state."""
    controller.reset()
    sensor.reset(plant.constraint.m, dt)
    models: list[Constraint] = [plant.constraint]
    if controller.constraint is not None and controller.constraint is not plant.constraint:
        models.append(controller.constraint)
    for model in models:
        model.tangent.reset()
        model.forget_terms()
        model.set_time(0.0)


def _stepper(setup: RunSetup, log: SimulationLog, n: int, choice: str) -> Stepper:
    """The compiled stepper where every component has a compiled form (and ``choice`` allows
    it), else the object one."""
    if setup.plant.kind == "mujoco":  # MuJoCo integrates itself (hybridctl.plant.mujoco)
        from hybridctl.simulation.mujoco_stepper import MujocoStepper

        if choice == "compiled":
            raise InvalidParameterError(
                "SimulationOptions(stepper='compiled') is not possible: a MuJoCo plant is "
                "stepped by mj_step (use stepper='auto' or 'object')"
            )
        return MujocoStepper(setup, log)
    if choice == "object":
        return ObjectStepper(setup, log)
    forms, missing = _compiled_forms(setup, n)
    if forms is None:
        if choice == "compiled":
            raise InvalidParameterError(
                f"SimulationOptions(stepper='compiled') is not possible: {missing} has no "
                "compiled form (use stepper='auto' or 'object')"
            )
        logger.debug("object-by-object steps: %s has no compiled form", missing)
        return ObjectStepper(setup, log)
    controller = setup.controller
    table = controller.reference_table(setup.times, setup.plant.robot.nq, setup.plant.robot.nv)
    return CompiledStepper(setup._replace(reference_table=table), log, forms)


def _compiled_forms(setup: RunSetup, n: int) -> tuple[tuple[Any, ...] | None, str]:
    """The plant's and the other components' compiled forms, or None and the name of the one
    that has none."""
    plant, controller = setup.plant, setup.controller
    if setup.integrator != "semi-implicit-euler":
        return None, f"the integrator {setup.integrator!r}"
    if plant.constraint.time_dependent or getattr(controller.constraint, "time_dependent", False):
        return None, "a moving surface (a time-dependent constraint runs on the object stepper)"
    plant_form = plant.compiled_plant()
    if plant_form is None:
        return None, f"the plant {type(plant).__name__} (or its friction)"
    parts, missing = compiled_parts(setup, n)
    if parts is None:
        return None, missing
    return (plant_form, parts), ""


def _loop(
    stepper: Stepper,
    setup: RunSetup,
    log: SimulationLog,
    bar: tqdm,
    observer: Observer | None,
) -> None:
    """The one loop: the steps in chunks of :data:`_PROGRESS_CHUNK` (one at a time for an
    observer, called after each), each chunk's status, the progress bar. A Ctrl-C leaves with
    the simulated time and step it reached (``error.time`` [s], ``error.step``)."""
    dt, n = setup.dt, setup.steps
    chunk = 1 if observer is not None else _PROGRESS_CHUNK
    k = 0
    try:
        while k < n:
            start, stop = k, min(n, k + chunk)
            try:
                k, status = stepper.steps(start, stop)
            except SurfaceUnreachable as error:
                k = stepper.step_under_way
                raise SimulationDiverged(
                    f"the simulation diverged at t = {k * dt:.4f} s (step {k}): the post-step "
                    f"correction could not bring the state back onto the constraint ({error})",
                    time=k * dt,
                    step=k,
                ) from None
            if status:
                _raise(status, stepper, setup, k)
            if observer is not None and k < n:
                q, v = stepper.state
                observer(k * dt, q, v, log.lam[k - 1])
            bar.update(stop - start)
    except KeyboardInterrupt as interrupt:
        k = stepper.step_under_way
        interrupt.time, interrupt.step = k * dt, k  # type: ignore[attr-defined]
        raise


def _raise(status: int, stepper: Stepper, setup: RunSetup, k: int) -> None:
    t = k * setup.dt
    if status == LAW_NOT_FINITE:
        raise setup.controller.diverged(t, k)
    if status == DIVERGED:
        v_next, lam = stepper.runaway()
        raise divergence_error(
            t,
            k,
            v_next,
            lam,
            plant_kind=setup.plant.kind,
            sensor=setup.sensor,
            force_feedback=setup.controller.closes_force_loop,
            limits=setup.limits,
            setup=setup,
            q=stepper.state[0],
        )


def _check_initial_state(constraint: Any, q: np.ndarray, v: np.ndarray, tolerance: float) -> None:
    phi = constraint.phi(q)
    if np.abs(phi).max() > tolerance:
        raise InitialStateError(
            f"the initial configuration is off the constraint: |Φ(q0)| = {np.abs(phi).max():.3e} "
            f"> {tolerance:.1e}; start from constraint.project(q0) = "
            f"{np.round(constraint.project(q), 6).tolist()}"
        )
    normal_velocity = constraint.phi_rate(q, v)
    if np.abs(normal_velocity).max() > tolerance:
        moving = " + ∂Φ/∂t" if constraint.time_dependent else ""
        raise InitialStateError(
            f"the initial velocity crosses the constraint: |J_Φ v0{moving}| = "
            f"{np.abs(normal_velocity).max():.3e} > {tolerance:.1e}; use a tangent velocity "
            "such as constraint.tangent_velocity(q0, v0)"
            + (" plus the surface's own motion (the reference's v_d(0))" if moving else "")
        )
