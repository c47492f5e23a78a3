"""The step protocol: what happens inside one step, object by object or compiled.

A stepper is built for one run (after every component was reset) and takes step k from the
state it holds: it computes the command and the plant's response, writes row k of the log
(:class:`~hybridctl.simulation.log.StepRecord`), integrates, puts the state back on the
constraint (the impulse of that correction is added to row k's λ), and hands the measured force
to the sensor. It returns 0 or a status that :func:`hybridctl.simulate` turns into an error.

- :class:`CompiledStepper`: every component has a compiled form (shipped controllers, plants,
  joint friction, sensors and encoders on constraints with compiled geometry, surfaces and
  orientations, semi-implicit Euler): one Pinocchio evaluation and one compiled call per step
  (four where the step needs Python between its parts: :mod:`hybridctl.simulation.compiled_step`).
- :class:`ObjectStepper`: any controller, plant, sensor and integrator through their object API
  (``controller(t, state)``, ``plant.evaluate(...)``), which runs the same kernels where the
  component has them.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from abc import ABC, abstractmethod
from collections.abc import Iterator
from typing import Any, ClassVar

import numba
import numpy as np

from hybridctl.controllers.base import Command, ControllerInput
from hybridctl.exceptions import InvalidParameterError, SimulationDiverged
from hybridctl.hardware.encoders import fresh_memory as _fresh_memory
from hybridctl.hardware.sensors import SensedContact
from hybridctl.hooks import actuator_kernel, encoder_kernel
from hybridctl.integrators import INTEGRATORS
from hybridctl.simulation import compiled_step
from hybridctl.simulation.compile_ahead import compile_shared
from hybridctl.simulation.compiled_setup import (
    CompiledParts,
    CompiledRun,
    actuator_state,
    compiled_run,
    step_settings,
)
from hybridctl.simulation.divergence import is_runaway
from hybridctl.simulation.log import SimulationLog, StepRecord

__all__ = [
    "DIVERGED",
    "LAW_NOT_FINITE",
    "CompiledStepper",
    "MeasuredController",
    "ObjectStepper",
    "Stepper",
]

DIVERGED = compiled_step.DIVERGED
LAW_NOT_FINITE = compiled_step.LAW_NOT_FINITE


_NEEDS_CORRECTION = compiled_step.NEEDS_REFRESH | compiled_step.NEEDS_POSITION_CORRECTION
_EVENT_MASK = compiled_step.EVENT_MASK
_SETTLED_ONLY = compiled_step.SETTLED_ONLY

logger = logging.getLogger(__name__)

_NEWTON_STEPS = 3
"""Newton steps of the position correction before the projection takes over (as in
:meth:`constraints.constraint.Constraint.correct_state`)."""


class _DirectCall:
    """A compiled step function that a stepper calls with arguments of fixed types (the run,
    a component's form, ints and bools): the first call resolves its compiled entry point for
    those types (compiling it or loading it from the cache) and puts it in the stepper's
    attribute ``name``, so later calls skip numba's per-call type dispatch
    (``python benchmarks/bench_dispatch.py``). ``subject`` names what the function is compiled
    for (the core of the step, a law, a plant), for the notice of a long compilation; ``links``
    are the kernels it calls through their address (:class:`hybridctl.address_calls.
    KernelLink`), resolved with it."""

    def __init__(
        self, owner: Any, name: str, dispatcher: Any, subject: str, links: tuple[Any, ...] = ()
    ) -> None:
        self._owner, self._name, self._dispatcher = owner, name, dispatcher
        self._subject, self._links = subject, links

    @property
    def dispatcher(self) -> Any:
        """The function's dispatcher."""
        return self._dispatcher

    def job(self, *args: Any) -> tuple[Any, tuple[Any, ...]]:
        """(dispatcher, signature) of this function for these arguments, for
        :func:`~hybridctl.simulation.compile_ahead.compile_shared`."""
        return self._dispatcher, self._signature(args)

    def kernel_jobs(self) -> list[tuple[Any, tuple[Any, ...]]]:
        """The same of the kernels it calls."""
        return [(link.kernel, link.arguments) for link in self._links]

    def resolve(self, *args: Any) -> Any:
        """The entry point for these arguments' types, compiled or loaded now with its kernels
        and put in place of this call."""
        with self._noticed():
            entry = self._dispatcher.compile(self._signature(args))
            for link in self._links:
                link.resolve()
        setattr(self._owner, self._name, entry)
        return entry

    @contextlib.contextmanager
    def _noticed(self) -> Iterator[None]:
        """Announce the compilation if it lasts (:attr:`NOTICE_AFTER`). The timer is joined once
        cancelled: until its thread ends it holds this call, and through it the stepper and
        its run's compiled memory."""
        notice = threading.Timer(self.NOTICE_AFTER, self._announce)
        notice.daemon = True
        notice.start()
        try:
            yield
        finally:
            notice.cancel()
            notice.join()

    @staticmethod
    def _signature(args: tuple[Any, ...]) -> tuple[Any, ...]:
        return tuple(numba.typeof(argument) for argument in args)

    NOTICE_AFTER = 2.0
    """Seconds after which a compilation still under way is announced, once per function and
    subject in a process (a cached one loads in a fraction of a second)."""

    _announced: ClassVar[set[tuple[str, str]]] = set()

    def __call__(self, *args: Any) -> Any:
        return self.resolve(*args)(*args)

    def _announce(self) -> None:
        key = (self._dispatcher.py_func.__name__, self._subject)
        if key in _DirectCall._announced:
            return
        _DirectCall._announced.add(key)
        logger.info(
            "numba is compiling the step's %s for %s: once (a minute or less), then cached on "
            "disk for every later run",
            *key,
            extra={"notice": True},  # hybridctl.cli.commands.NOTICE: shown by the command line
        )


class Stepper(ABC):
    """Takes the steps of one run (see the module docstring)."""

    step_under_way = 0
    """The step :meth:`steps` was taking when it raised, else the last one it took."""

    def __init__(self, setup: Any, log: SimulationLog) -> None:
        self.setup = setup
        self.log = log

    @abstractmethod
    def step(self, k: int) -> int:
        """Step k; returns 0, :data:`DIVERGED` or :data:`LAW_NOT_FINITE`."""

    def steps(self, start: int, stop: int) -> tuple[int, int]:
        """Steps start … stop − 1 (stop > start): (stop, 0), or the first step whose status
        was not 0 and that status."""
        k = start
        try:
            for k in range(start, stop):
                status = self.step(k)
                if status:
                    return k, status
        finally:
            self.step_under_way = k
        return stop, 0

    def _learned(self) -> np.ndarray:
        """The controller's learned output of its last control call, for the log's row
        (:meth:`~hybridctl.controllers.base.Controller.learned_output`)."""
        return self.setup.controller.learned_output()  # type: ignore[no-any-return]

    @property
    @abstractmethod
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) the next step starts from (or of the step that failed)."""

    @abstractmethod
    def runaway(self) -> tuple[np.ndarray, np.ndarray]:
        """(v⁺, λ) of the step that ran away, for the divergence message."""


class MeasuredController:
    """The controller as a Python stepper calls it at a control instant: it reads the joints
    through the encoders, and where it reads the plant's own constraint object at those
    measured states it keeps its own branch history of the tangent basis (the compiled stepper
    gives it its own model)."""

    def __init__(self, setup: Any) -> None:
        self.setup = setup
        robot, tangent = setup.plant.robot, setup.plant.constraint.tangent
        self._layout: Any = robot.joint_layout()
        self._encoders = setup.encoders.state(
            robot.nv, setup.steps // setup.control_period + 1, setup.control_period * setup.dt
        )
        self._read = encoder_kernel(type(self._encoders))
        reads_plant_model = getattr(setup.controller, "constraint", None) is setup.plant.constraint
        self._memory: Any = (
            _fresh_memory(tangent.memory)
            if reads_plant_model and not setup.encoders.exact
            else None
        )

    def command(self, t: float, q: np.ndarray, v: np.ndarray, force: np.ndarray) -> Command:
        """The controller's command at t [s] for the true state (q, v) and the measured force.

        Raises:
            SimulationDiverged: the law's adaptive state became non-finite.
        """
        setup = self.setup
        q_read, v_read = q, v
        if not setup.encoders.exact:
            q_read, v_read = np.empty_like(q), np.empty_like(v)
            self._read(self._encoders, self._layout, q, v, q_read, v_read)
        if self._memory is None:
            return setup.controller(t, ControllerInput(q_read, v_read, force))
        tangent: Any = setup.plant.constraint.tangent
        plant_memory = tangent.use_memory(self._memory)
        try:
            return setup.controller(t, ControllerInput(q_read, v_read, force))
        finally:
            self._memory = tangent.use_memory(plant_memory)


def _actuator_kernel(setup: Any) -> Any:
    """The kernel of the run's actuators (:func:`hybridctl.hooks.compiled_actuators`).

    Raises:
        InvalidParameterError: their record has none linked.
    """
    record = type(actuator_state(setup))
    try:
        return actuator_kernel(record)
    except KeyError as error:
        raise InvalidParameterError(
            f"the actuators {type(setup.actuators).__name__} have no kernel: {error.args[0]}"
        ) from None


class CommandHold:
    """The command a Python stepper applies at step k.

    At a control instant it reads the sensor, or λ of the last step where the sensor gives no
    reading (the ideal one), and calls the controller through the encoders
    (:class:`MeasuredController`). It folds the force into the torque where the plant will not
    solve the two together: with a sampled sensor, or with ``joint_solve`` False. The zero-order
    hold applies the command from the next control instant under a computation delay. At every
    step it puts the held torque through the actuators. This is the compiled step's
    :func:`~hybridctl.simulation.compiled_step.command` for the object and MuJoCo steppers.
    """

    def __init__(self, setup: Any, joint_solve: bool) -> None:
        self.setup, self.joint_solve = setup, joint_solve
        self._controller = MeasuredController(setup)
        nv = setup.plant.robot.nv
        idle = Command(np.zeros(nv), None, None, None, None)
        self._held, self._pending = idle, idle
        self._actuators = None if setup.actuators is None else actuator_state(setup)
        self._actuate = None if self._actuators is None else _actuator_kernel(setup)

    def at(self, k: int, q: np.ndarray, v: np.ndarray, lam_previous: np.ndarray) -> Command:
        """The command applied at step k from the state (q, v).

        Raises:
            SimulationDiverged: the law's adaptive state became non-finite.
        """
        setup = self.setup
        if k % setup.control_period == 0:
            measured = setup.sensor.measure()
            force = lam_previous if measured is None else measured
            command = self._controller.command(k * setup.dt, q, v, force)
            if measured is not None or not self.joint_solve:
                command = command._replace(tau=command.applied_torque(force), force_feedback=None)
            if setup.timing.delay:
                self._held, self._pending = self._pending, command
            else:
                self._held = command
        if self._actuate is None:
            return self._held
        return self._held._replace(tau=self._actuate(self._actuators, self._held.tau))


class ObjectStepper(Stepper):
    """Object by object: ``controller(t, state)``, the sensor, the integrator's plant
    evaluations, the plant's correction."""

    def __init__(self, setup: Any, log: SimulationLog) -> None:
        super().__init__(setup, log)
        self._q, self._v = setup.q0.copy(), setup.v0.copy()
        self._lam_previous = np.zeros(setup.plant.constraint.m)
        self._integrate = INTEGRATORS[setup.integrator]
        self._runaway: tuple[np.ndarray, np.ndarray] | None = None
        nq, nv, m = setup.plant.robot.nq, setup.plant.robot.nv, setup.plant.constraint.m
        self._no_q, self._no_v, self._no_lam = (
            np.full(nq, np.nan),
            np.full(nv, np.nan),
            np.full(m, np.nan),
        )
        self._no_measurement = np.zeros(m)
        self._no_impulse = np.zeros(m)
        self._command = CommandHold(setup, joint_solve=True)

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._q, self._v

    def runaway(self) -> tuple[np.ndarray, np.ndarray]:
        return self._runaway  # type: ignore[return-value]

    def step(self, k: int) -> int:
        setup = self.setup
        plant, sensor, dt = setup.plant, setup.sensor, setup.dt
        t = k * dt
        q, v = self._q, self._v
        try:
            command = self._command.at(k, q, v, self._lam_previous)
        except SimulationDiverged:
            return LAW_NOT_FINITE
        lam_measured = None if sensor.measure() is None else self._no_measurement
        last = k == setup.steps - 1
        if last:
            evaluation = plant.evaluate(t, q, v, command, lam_measured)
        else:
            plant.constraint.set_time(t)
            start = plant.constraint.terms(q, v)
            J_step, normals_step = start.J, start.normals
            q_next, v_next, evaluation = self._integrate(plant, t, q, v, command, lam_measured, dt)
        self.log.write(
            k,
            StepRecord(
                q,
                v,
                evaluation.tau,
                evaluation.lam,
                evaluation.friction,
                evaluation.disturbance,
                evaluation.phi,
                evaluation.sigma_min,
                evaluation.rank_deficient,
                self._no_q if command.q_desired is None else command.q_desired,
                self._no_v if command.v_desired is None else command.v_desired,
                self._no_lam if command.lam_desired is None else command.lam_desired,
                evaluation.contact_force,
                evaluation.in_contact,
                self._no_impulse,
                self._learned(),
                evaluation.lam if lam_measured is None else sensor.measure(),
            ),
        )
        if last:
            return 0
        limits = setup.limits
        if is_runaway(q_next, v_next, evaluation.lam, evaluation.rank_deficient, *limits):
            self._runaway = (v_next, evaluation.lam)
            return DIVERGED
        plant.constraint.set_time(t + dt)  # a time-dependent constraint: where the step reached
        self._q, self._v, impulse = plant.correct(q_next, v_next, J_step)
        if impulse is not None:
            self.log.lam[k] += impulse / dt
            self.log.impulse[k] = impulse
            if normals_step is not None:
                self.log.contact_force[k] -= normals_step.T @ impulse / dt
        lam = self.log.lam[k].copy()
        contact = SensedContact(self.log.contact_force[k], normals_step, q, v, self._q, self._v)
        sensor.update(lam, contact)
        self._lam_previous = lam
        return 0


class CompiledCalls:
    """What the two compiled steppers (:class:`CompiledStepper`, :class:`~hybridctl.simulation.
    mujoco_stepper.MujocoStepper`) share: the run they step (:func:`~hybridctl.simulation.
    compiled_setup.compiled_run`), the compiled parts of the step that are not the plant's, each
    resolved once (:class:`_DirectCall`; a law, sensor or encoders of one's own through their
    ``_outside`` forms), and the controller's own model read at a control instant."""

    setup: Any
    _report: Any

    def _adopt(self, built: CompiledRun, parts: CompiledParts) -> None:
        """Hold ``built``'s run, models and forms, and link the calls of ``parts``."""
        fields = built.fields
        self._run, self._addresses = built.run, fields.addresses
        self._q_measured, self._v_measured = fields.q_measured, fields.v_measured
        self._lam, self._v_next = fields.lam, fields.v_next
        self._shared = built.shared
        self._plant_model, self._controller_model = built.plant_model, built.controller_model
        self._controller_robot = built.controller_robot
        self._controller_form, self._law_links = built.controller_form, built.law_links
        self._geometry_links = geometry = (built.geometry_link,)
        self._sensor_form, self._encoders_form = built.sensor_form, built.encoders_form
        direct, law = compiled_step, parts.law
        self._law_cached = direct.from_the_library(law.law, law.memory)
        self._sensor_cached = direct.from_the_library(parts.sensor)
        self._law_name = f"law ({type(law.law).__name__})"
        self._settle: Any = _DirectCall(self, "_settle", direct.settle, "constraint", geometry)
        self._command: Any = _DirectCall(
            self, "_command", direct.command, self._law_name, self._law_links
        )
        self._sense: Any = _DirectCall(
            self,
            "_sense",
            direct.sense if self._sensor_cached else direct.sense_outside,
            f"sensor ({type(parts.sensor).__name__})",
        )
        self._measure_joints: Any = _DirectCall(
            self,
            "_measure_joints",
            direct.measure_joints
            if direct.from_the_library(parts.encoders)
            else direct.measure_joints_outside,
            f"encoders ({type(parts.encoders).__name__})",
        )

    def _read_controller_model(self, k: int) -> None:
        """At a control instant where the controller's model is not the plant's: the encoders'
        reading, Pinocchio's passes at the measured state and the model's terms and basis."""
        if self._shared or k % self.setup.control_period:
            return
        run = self._run
        self._measure_joints(run, self._encoders_form)
        self._controller_robot.compute_terms(self._q_measured, self._v_measured)
        event = self._settle(run, k, False, True)
        if event:
            self._report(self.setup.controller.constraint, self._controller_model, event)


class CompiledStepper(CompiledCalls, Stepper):
    """Every component compiled (see :mod:`hybridctl.simulation.compiled_step`)."""

    def __init__(self, setup: Any, log: SimulationLog, forms: Any) -> None:
        super().__init__(setup, log)
        plant_form, parts = forms
        robot = setup.plant.robot
        self._plant_robot = robot
        self._q, self._v = setup.q0.copy(), setup.v0.copy()
        settings = step_settings(
            setup,
            correct=bool(plant_form.correction),
            one_sided=plant_form.one_sided,
            joint_solve=True,
        )
        built = compiled_run(
            setup,
            log,
            parts,
            self._q,
            self._v,
            settings,
            hold_independent=plant_form.hold_independent,
        )
        self._adopt(built, parts)
        self._hold_independent = plant_form.hold_independent
        self._one_sided = plant_form.one_sided.active
        self._plant_form, plant_link = compiled_step.plant_form(
            plant_form.dynamics, plant_form.friction, parts.actuators
        )
        self._last = setup.steps - 1
        direct = compiled_step
        self._plant_name = plant_name = f"plant ({type(plant_form.dynamics).__name__})"
        self._plant_cached = direct.from_the_library(
            plant_form.dynamics, plant_form.friction, parts.actuators
        )
        self._respond: Any = _DirectCall(
            self,
            "_respond",
            direct.respond if self._plant_cached else direct.respond_outside,
            plant_name,
            (plant_link,),
        )
        dispatchers = (self._settle, self._sense, self._command, self._respond)
        parts_of_the_step = tuple(call.dispatcher for call in dispatchers)
        links = direct.part_links(
            self._run, self._addresses, parts_of_the_step, self._sensor_form, self._plant_form
        )
        self._advance: Any = _DirectCall(self, "_advance", direct.advance, "step", links)
        geometry = self._geometry_links
        self._correction_step: Any = _DirectCall(
            self, "_correction_step", direct.correction_step, "constraint", geometry
        )
        self._impact_after_projection: Any = _DirectCall(
            self, "_impact_after_projection", direct.impact_after_projection, "contact", geometry
        )
        self._compile_ahead()

    def _compile_ahead(self) -> None:
        """The step's parts and kernels that are not compiled yet, compiled (or loaded) before
        the first step on both cores (hybridctl/simulation/compile_ahead.py): this process
        takes them from the constraint's part (the largest) on, a forked one from the law's
        kernel back."""
        run = self._run
        if not (self._law_cached and self._plant_cached):
            return  # a part compiled outside the disk cache cannot be shared by a child
        parts = [
            self._settle.job(run, 0, False, False),
            self._advance.job(run, 0, False),
            self._sense.job(run, self._sensor_form, 0),
            self._respond.job(run, self._plant_form, 0, False),
            self._command.job(run, 0),
        ]
        if not self._shared:
            parts.insert(2, self._measure_joints.job(run, self._encoders_form))
        kernels = [
            *self._settle.kernel_jobs(),  # the geometry: compiled already after build_scenario
            *self._respond.kernel_jobs(),
            *reversed(self._command.kernel_jobs()),  # the law's kernel last: the child's first
        ]
        compile_shared(parts + kernels, self._announce_compilation, _DirectCall.NOTICE_AFTER)

    def _announce_compilation(self) -> None:
        logger.info(
            "numba is compiling the step for the %s and the %s on both cores: once (a minute or "
            "less), then cached on disk for every later run",
            self._law_name,
            self._plant_name,
            extra={"notice": True},  # hybridctl.cli.commands.NOTICE: shown by the command line
        )

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._q, self._v

    def runaway(self) -> tuple[np.ndarray, np.ndarray]:
        return self._v_next.copy(), self._lam.copy()

    def _corrected(self, k: int, status: int, last: bool) -> int:
        """Finish a correction :func:`~hybridctl.simulation.compiled_step.settle` asked for,
        then settle again."""
        if status & compiled_step.NEEDS_POSITION_CORRECTION:
            self._correct_position(k)
        self._plant_robot.compute_bias(self._q, self._v)  # the kinematics are at this q
        return self._settle(self._run, k, False, False)

    def step(self, k: int) -> int:
        return self.steps(k, k + 1)[1]

    def steps(self, start: int, stop: int) -> tuple[int, int]:
        """Pinocchio's passes, ``settle`` (and where it asks, the correction in Python), the
        controller's own model where it has one, ``sense``, ``command`` and ``respond`` for
        each step: in one compiled call (:func:`~hybridctl.simulation.compiled_step.advance`)
        where the controller's model is the plant's and settle asks for nothing, else one by
        one. The compiled entry points are resolved once (:class:`_DirectCall`) and bound as
        locals for the chunk (the lookups were a tenth of the paper arm's step)."""
        self.step_under_way = start
        run, last, q, v = self._run, self._last, self._q, self._v
        sensor, plant = self._sensor_form, self._plant_form
        settle = self._entry("_settle", run, start, False, False)
        sense = self._entry("_sense", run, sensor, start)
        command = self._entry("_command", run, start)
        respond = self._entry("_respond", run, plant, start, False)
        own_model = not self._shared
        fused = None if own_model else self._entry("_advance", run, start, False)
        terms = self._plant_robot.compute_terms
        k = start
        try:
            for k in range(start, stop):
                terms(q, v)
                if fused is None:
                    status = settle(run, k, k > 0, False)
                else:
                    status = fused(run, k, k == last)
                    if not status & _SETTLED_ONLY:
                        if status:
                            return k, status
                        continue
                    status ^= _SETTLED_ONLY
                if status & _NEEDS_CORRECTION:
                    status = self._corrected(k, status, k == last)
                if status & _EVENT_MASK:
                    self._report(self.setup.plant.constraint, self._plant_model, status)
                if own_model:
                    self._read_controller_model(k)
                sense(run, sensor, k)
                if command(run, k):
                    return k, compiled_step.LAW_NOT_FINITE
                status = respond(run, plant, k, k == last)
                if status:
                    return k, status
        finally:
            self.step_under_way = k
        return stop, 0

    def _entry(self, name: str, *args: Any) -> Any:
        """The compiled entry point of the call ``name`` for arguments of these types."""
        call = getattr(self, name)
        return call.resolve(*args) if isinstance(call, _DirectCall) else call

    def _correct_position(self, k: int) -> None:
        """After the first Newton step back onto Φ = 0 (taken by ``settle``): more of them,
        each after Pinocchio's kinematics at the new q, the projection of
        :meth:`~constraints.constraint.Constraint.project` if they do not get there, then the
        velocity's impulse."""
        run, q, robot = self._run, self._q, self._plant_robot
        status, steps = compiled_step.STEPPED, 1
        while status == compiled_step.STEPPED:
            robot.compute_kinematics(q)
            status = self._correction_step(run, k, False, steps < _NEWTON_STEPS)
            steps += 1
        if status == compiled_step.OUT_OF_STEPS:
            constraint = self.setup.plant.constraint
            q[:] = constraint.project(q, hold_independent=self._hold_independent, tolerance=1e-9)
            robot.compute_kinematics(q)
            self._correction_step(run, k, False, False)
        if self._one_sided:
            robot.compute_bias(q, self._v)
            self._impact_after_projection(run, k)

    @staticmethod
    def _report(constraint: Any, model: Any, status: int) -> None:
        constraint.tangent.report(status & compiled_step.EVENT_MASK, float(model.status[0]))
