"""The step of a :class:`~hybridctl.plant.mujoco.MujocoPlant`: the controller, MuJoCo's
``mj_step`` for the plant (see :mod:`hybridctl.plant.mujoco` for what is logged and in which
sign).

Step k: the controller at the measured state, ``controller(t_k, ControllerInput(q_k, v_k,
λ_{k−1}))`` (its own Pinocchio model evaluated there); the torque τ_k = τ₀ + T λ_meas with
λ_meas the sensor's measurement (``sensor.measure()``; the previous step's force where the
sensor gives none, the ideal sensor), folded in at the control instant and held; τ_k to the
actuators and −d(t_k), with the library's surface friction at the previous step's normal force
where the contact has one, to ``qfrc_applied``; one ``mj_step`` at the run's dt; row k of the
log from the state the step started from and the forces MuJoCo applied during it; the sensor
takes λ_k. A non-finite torque is reported as :data:`LAW_NOT_FINITE` before MuJoCo sees it;
MuJoCo's resets of a bad state (its ``BADQACC`` … warnings) and a runaway state as
:data:`DIVERGED`.

Two ways to take that step, with the same arithmetic:

- **compiled**, where the controller and the sensor have compiled forms (every shipped law and
  sensor) and compiled code can read this MuJoCo's ``mjData``
  (:func:`~hybridctl.plant.mujoco_memory.data_layout`): per step, Pinocchio's passes at the
  state MuJoCo reached, the compiled step's :func:`~hybridctl.simulation.compiled_step.settle`
  and :func:`~hybridctl.simulation.compiled_step.command` (the sensor, the law, the control
  period, the delay, the held command: the code of the library's own plants), then
  :func:`~hybridctl.simulation.mujoco_compiled_step.apply_command`, ``mujoco.mj_step`` and
  :func:`~hybridctl.simulation.mujoco_compiled_step.record_step`. Where MuJoCo's qpos and qvel
  are Pinocchio's q and v (the joints in the same order, none continuous), the run's state *is*
  MuJoCo's, never copied; where besides the controller reads the plant's model exactly and its
  law is the library's, the compiled parts are one call per step
  (:func:`~hybridctl.simulation.mujoco_compiled_step.finish_and_prepare`: a step is then
  ``mj_step``, Pinocchio's passes and that call);
- **object**, otherwise (a user's Python controller or sensor): the controller through its
  object API (:class:`~hybridctl.simulation.steppers.CommandHold`) and the plant's methods.

:func:`hybridctl.simulate` takes this stepper for a MuJoCo plant, in the one loop of
:mod:`hybridctl.simulation.loop`.
"""

from __future__ import annotations

import functools
import logging
from typing import Any

import mujoco
import numpy as np

from constraints.combined import compiled_geometry
from hybridctl.exceptions import InvalidParameterError, SimulationDiverged
from hybridctl.hardware.actuators import Actuators
from hybridctl.hardware.encoders import fresh_memory
from hybridctl.hardware.sensors import SensedContact, WristForceSensor
from hybridctl.plant.disturbance import sample_disturbance
from hybridctl.plant.friction import FrictionParameters
from hybridctl.plant.mujoco import MujocoPlant, MujocoSelfCheck
from hybridctl.references import ReferenceTable
from hybridctl.simulation import compiled_step, mujoco_compiled_step
from hybridctl.simulation.divergence import is_runaway
from hybridctl.simulation.log import SimulationLog, StepRecord
from hybridctl.simulation.steppers import (
    DIVERGED,
    LAW_NOT_FINITE,
    CommandHold,
    Stepper,
    _DirectCall,
)

__all__ = ["MujocoStepper"]

logger = logging.getLogger(__name__)

_NO_ACTUATORS = Actuators(None)
"""Actuators that pass the command through (the compiled step's record of none)."""


def _compiled_parts(setup: Any) -> tuple[tuple[Any, ...] | None, str]:
    """The law's, the sensor's and the two constraint models' compiled forms for a MuJoCo run,
    or None and what has none (the checks of the library's compiled step, without a plant's
    compiled form: MuJoCo is the plant)."""
    plant, controller, sensor = setup.plant, setup.controller, setup.sensor
    law = controller.compiled_law()
    if law is None:
        return None, f"the controller {type(controller).__name__}"
    if isinstance(sensor, WristForceSensor) and (
        sensor.robot is not plant.robot or sensor.frame != plant.constraint.frame
    ):
        return None, "the wrist sensor (on another arm or frame than the plant's constrained one)"
    sensor_form = sensor.compiled_sensor(setup.steps, plant.constraint.m)
    if sensor_form is None:
        return None, f"the sensor {type(sensor).__name__}"
    model = controller.constraint
    controller_geometry = compiled_geometry(model)
    plant_geometry = compiled_geometry(plant.constraint)
    if plant_geometry is None or controller_geometry is None:
        return None, "a constraint (joint-space, or a surface evaluated in Python)"
    if plant.robot.joint_layout() is None:
        return None, "a joint of the arm (neither revolute, prismatic nor continuous)"
    if model.robot.nv != plant.robot.nv or model.m != plant.constraint.m:
        return None, "the controller's model (another joint structure than the plant's)"
    for constraint in (plant.constraint, model):
        constraint.tangent.prepare(constraint.jacobian(setup.q0))
    return (law, sensor_form, plant_geometry, controller_geometry), ""


class MujocoStepper(Stepper):
    """Takes the steps of one run on a :class:`~hybridctl.plant.mujoco.MujocoPlant` (see the
    module docstring), compiled where it can. The run's state is its own ``MjData``, made here.

    Raises:
        InvalidParameterError: the plant is not a MuJoCo plant, or another integrator than
            ``"semi-implicit-euler"`` (MuJoCo's Euler) was asked for.
    """

    def __init__(self, setup: Any, log: SimulationLog) -> None:
        super().__init__(setup, log)
        plant = setup.plant
        if not isinstance(plant, MujocoPlant):
            raise InvalidParameterError(
                f"MujocoStepper steps a MujocoPlant; got {type(plant).__name__}"
            )
        if setup.integrator != "semi-implicit-euler":
            raise InvalidParameterError(
                f"a MuJoCo plant is integrated by MuJoCo's semi-implicit Euler; integrator "
                f"{setup.integrator!r} is not available (use 'semi-implicit-euler')"
            )
        self._plant = plant
        self._model = plant.prepare(setup.dt)
        self._data = plant.new_data(setup.q0, setup.v0)
        self._last = setup.steps - 1
        self._failed: int | None = None
        self._pending = 0
        """LAW_NOT_FINITE where the next step's command, prepared with the last, failed."""
        plant.last_check = None
        self._run: Any = None
        why = self._start_compiled(setup, log)
        if why:
            logger.debug("MuJoCo plant stepped object by object: %s has no compiled form", why)
            self._start_objects(setup)

    @property
    def compiled(self) -> bool:
        """Whether the steps are taken by the compiled law (the module docstring)."""
        return self._run is not None

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        if self._failed is not None and self._run is not None:  # the state the step started at
            return self.log.q[self._failed].copy(), self.log.v[self._failed].copy()
        return self._q, self._v

    def runaway(self) -> tuple[np.ndarray, np.ndarray]:
        if self._run is not None:
            return self._run.v_next.copy(), self._run.lam.copy()
        return self._runaway  # type: ignore[return-value]

    @property
    def data(self) -> mujoco.MjData:
        """The run's MuJoCo state."""
        return self._data

    def self_check(self) -> MujocoSelfCheck:
        """MuJoCo's forward–inverse consistency over the steps taken so far."""
        if self._run is not None:
            tally = self._tally
            return MujocoSelfCheck(
                int(tally.checked_steps[0]),
                float(tally.qfrc_discrepancy[0]),
                float(tally.efc_discrepancy[0]),
                int(tally.unconverged_steps[0]),
            )
        steps, qfrc, efc, unconverged = self._check
        return MujocoSelfCheck(int(steps), float(qfrc), float(efc), int(unconverged))

    def step(self, k: int) -> int:
        if self._run is None:
            return self._object_step(k)
        return self._parts_step(k)

    def _fused_step(self, k: int) -> int:
        """Step k with the compiled parts fused (:mod:`~hybridctl.simulation.
        mujoco_compiled_step`): it was prepared up to ``mj_step`` at the end of step k − 1
        (step 0 by :meth:`_start_compiled`). The common path is four calls."""
        if self._pending:
            return self._pending
        self._mj_step()
        last = k == self._last
        if not last:
            self._pinocchio()  # its passes at the state reached: q, v are MuJoCo's
        status: int = self._finish_and_prepare(self._handle, k, last)
        if status or last:
            return self._fused_outcome(k, status, last)
        return 0

    def _fused_outcome(self, k: int, status: int, last: bool) -> int:
        """What :meth:`_fused_step` does with a status that is not 0, or at the last step."""
        if status & compiled_step.EVENT_MASK:
            self._report(self._plant.constraint, self._plant_model, status)
        if status & DIVERGED or last:
            self._finish(k, status & DIVERGED)
            return status & DIVERGED
        self._pending = status & LAW_NOT_FINITE  # step k + 1's
        return 0

    def _parts_step(self, k: int) -> int:
        """Step k with the compiled parts one call each (the controller's own model between
        them, or a law of one's own)."""
        run = self._run
        self._robot.compute_terms(self._q, self._v)
        event = self._settle(run, k, False)
        if event:
            self._report(self._plant.constraint, self._plant_model, event)
        if not self._shared and k % self._period == 0:
            self._measure_joints(run, self._encoders_form)
            self._controller_robot.compute_terms(self._q_measured, self._v_measured)
            event = self._settle_controller_model(run)
            if event:
                self._report(self.setup.controller.constraint, self._controller_model, event)
        self._sense(run, self._sensor_form, k)
        if self._command(run, self._controller_form, k) or self._apply(run, self._form, k):
            return LAW_NOT_FINITE
        mujoco.mj_step(self._model, self._data)
        last = k == self._last
        status: int = self._record(run, self._form, k, last)
        if status or last:
            self._finish(k, status)
        return status

    # ------------------------------------------------------------------------------ compiled
    def _start_compiled(self, setup: Any, log: SimulationLog) -> str:
        """Set up the compiled steps; returns "" or what has no compiled form."""
        plant, controller = setup.plant, setup.controller
        record = plant.compiled_record(self._data)
        if record is None:
            return "this MuJoCo's mjData (compiled code cannot read it)"
        parts, missing = _compiled_parts(setup)
        if parts is None:
            return missing
        law, sensor_form, plant_geometry, controller_geometry = parts
        robot, nq, nv, m = plant.robot, plant.robot.nq, plant.robot.nv, plant.constraint.m
        if record.shares_state:
            self._q, self._v = record.memory.qpos, record.memory.qvel
        else:
            self._q, self._v = setup.q0.copy(), setup.v0.copy()
        self._q_measured, self._v_measured = setup.q0.copy(), setup.v0.copy()
        self._robot = robot
        plant_views = robot.views(plant_geometry.frame_id)
        controller_views = plant_views
        tangent = plant.constraint.tangent
        plant_model = compiled_step.model_state(
            plant_geometry, tangent.layout(), tangent.memory, nv
        )
        shared = controller.constraint is plant.constraint and setup.encoders.exact
        controller_model = plant_model
        if not shared:
            memory = controller.constraint.tangent.memory
            if controller.constraint is plant.constraint:  # encoders: its own branch history
                memory = fresh_memory(memory)
            controller_model = compiled_step.model_state(
                controller_geometry, controller.constraint.tangent.layout(), memory, nv
            )
            self._controller_robot = controller.constraint.robot
            controller_views = self._controller_robot.views(controller_geometry.frame_id)
        self._shared, self._period = shared, int(setup.control_period)
        self._plant_model, self._controller_model = plant_model, controller_model
        velocity_limit, force_limit = setup.limits
        settings = compiled_step.StepSettings(
            dt=setup.dt,
            velocity_limit=velocity_limit,
            force_limit=force_limit,
            position_tolerance=setup.correction_tolerances[0],
            velocity_tolerance=setup.correction_tolerances[1],
            correct=False,  # MuJoCo's contact is soft: nothing to put back on Φ = 0
            control_period=self._period,
            delay=bool(setup.timing.delay),
            actuators=setup.actuators is not None,
            one_sided=False,
            restitution=0.0,
            side=1.0,
            ideal_sensor=setup.sensor.measure() is None,
            joint_solve=False,  # MuJoCo's λ is the output of its solver for the torque
        )
        actuators = (setup.actuators if setup.actuators is not None else _NO_ACTUATORS).state(
            robot, setup.dt
        )
        table = controller.reference_table(setup.times, nq, nv)
        run = compiled_step.new_run(
            compiled_step.RunFields(
                friction=FrictionParameters(np.zeros(nv), np.zeros(nv), 1.0),  # MuJoCo's own
                plant_model=plant_model,
                controller_model=controller_model,
                plant_views=plant_views,
                controller_views=controller_views,
                shared_model=shared,
                joints=robot.joint_layout(),
                measured=np.zeros(m),
                actuators=actuators,
                held=compiled_step.HeldCommand(
                    np.zeros(nv), np.zeros((nv, m)), np.zeros(nv), np.zeros((nv, m))
                ),
                reference=ReferenceTable(*(np.ascontiguousarray(column) for column in table)),
                disturbance=np.ascontiguousarray(
                    sample_disturbance(plant.disturbance, setup.times, nv)
                ),
                log=log,
                q=self._q,
                v=self._v,
                q_measured=self._q_measured,
                v_measured=self._v_measured,
                J_step=np.zeros((m, nv)),
                normals_step=np.zeros((m, 3)),
                hold_independent=False,
                lam=np.zeros(m),
                v_next=np.zeros(nv),
                settings=settings,
            )
        )
        self._tally = mujoco_compiled_step.run_state(record, self._q, self._v, m)
        self._form = compiled_step.plant_form(mujoco_compiled_step.MujocoStep(record, self._tally))
        self._controller_form = compiled_step.controller_form(law.law, law.memory)
        self._sensor_form = compiled_step.component_form(sensor_form)
        encoders = setup.encoders.state(
            nv, setup.steps // self._period + 1, self._period * setup.dt
        )
        self._encoders_form = compiled_step.component_form(encoders)
        cached = compiled_step.from_the_library(law.law, law.memory)
        sensor_cached = compiled_step.from_the_library(sensor_form)
        law_name = f"law ({type(law.law).__name__})"
        self._settle: Any = _DirectCall(self, "_settle", compiled_step.settle, "constraint")
        self._command: Any = _DirectCall(
            self,
            "_command",
            compiled_step.command if cached else compiled_step.command_outside,
            law_name,
        )
        self._apply: Any = _DirectCall(
            self, "_apply", mujoco_compiled_step.apply_command, "MuJoCo plant"
        )
        self._record: Any = _DirectCall(
            self, "_record", mujoco_compiled_step.record_step, "MuJoCo plant"
        )
        self._sense: Any = _DirectCall(
            self,
            "_sense",
            compiled_step.sense if sensor_cached else compiled_step.sense_outside,
            f"sensor ({type(sensor_form).__name__})",
        )
        self._measure_joints: Any = _DirectCall(
            self,
            "_measure_joints",
            compiled_step.measure_joints
            if compiled_step.from_the_library(encoders)
            else compiled_step.measure_joints_outside,
            f"encoders ({type(encoders).__name__})",
        )
        self._settle_controller_model: Any = _DirectCall(
            self, "_settle_controller_model", compiled_step.settle_controller_model, "constraint"
        )
        self._finish_and_prepare: Any = _DirectCall(
            self,
            "_finish_and_prepare",
            mujoco_compiled_step.finish_and_prepare,
            f"MuJoCo plant with the {law_name}",
        )
        self._run = run
        if cached and sensor_cached and shared and record.shares_state:
            self._handle = mujoco_compiled_step.mujoco_run(
                run, self._controller_form, self._form, self._sensor_form
            )
            self._mj_step = functools.partial(mujoco.mj_step, self._model, self._data)
            self._pinocchio = functools.partial(robot.compute_terms, self._q, self._v)
            self._pinocchio()
            prepare = _DirectCall(
                self, "_prepare", mujoco_compiled_step.prepare_step, f"MuJoCo plant ({law_name})"
            )
            status = prepare(run, self._controller_form, self._form, self._sensor_form, 0)
            if status & compiled_step.EVENT_MASK:
                self._report(plant.constraint, plant_model, status)
            self._pending = status & LAW_NOT_FINITE
            self.step = self._fused_step  # type: ignore[method-assign]  # one call less a step
        return ""

    @staticmethod
    def _report(constraint: Any, model: Any, status: int) -> None:
        constraint.tangent.report(status & compiled_step.EVENT_MASK, float(model.status[0]))

    def _finish(self, k: int, status: int) -> None:
        """The self-check at the run's last step, and what made step k fail."""
        self._plant.last_check = self.self_check()
        if not status:
            return
        self._failed = k
        if self._plant.bad_state_warnings(self._data) > int(self._tally.warnings_before[0]):
            self._log_reset(k * self.setup.dt, self.log.tau[k])

    @staticmethod
    def _log_reset(t: float, tau: np.ndarray) -> None:
        logger.warning(
            "MuJoCo found a non-finite or huge value at t = %.4f s (ctrl = %s) and reset "
            "its state or zeroed the controls: the run stops here",
            t,
            np.array2string(tau, precision=3),
        )

    # -------------------------------------------------------------------------------- object
    def _start_objects(self, setup: Any) -> None:
        """Set up the steps through the object API."""
        plant = self._plant
        self._q, self._v = plant.read_state(self._data)
        nq, nv, m = plant.robot.nq, plant.robot.nv, plant.constraint.m
        self._disturbance = sample_disturbance(plant.disturbance, setup.times, nv)
        self._lam_previous = np.zeros(m)
        self._normal_forces = np.zeros((m, 3))
        """The surfaces' normal forces on the tool of the last step (m, 3) [N], which set the
        library's surface friction of the next (:meth:`~hybridctl.plant.mujoco.MujocoPlant.
        surface_friction`)."""
        self._runaway: tuple[np.ndarray, np.ndarray] | None = None
        self._no_q, self._no_v, self._no_lam = (
            np.full(nq, np.nan),
            np.full(nv, np.nan),
            np.full(m, np.nan),
        )
        self._no_impulse = np.zeros(m)
        self._hold = CommandHold(setup, joint_solve=False)  # MuJoCo solves λ on its own
        self._check = [0, 0.0, 0.0, 0]  # steps, max qfrc, max efc, unconverged

    def _object_step(self, k: int) -> int:
        setup, plant, model, data = self.setup, self._plant, self._model, self._data
        sensor = setup.sensor
        t = k * setup.dt
        q, v = self._q, self._v
        try:
            command = self._hold.at(k, q, v, self._lam_previous)
        except SimulationDiverged:
            return LAW_NOT_FINITE
        tau = command.tau
        if not np.isfinite(tau).all():
            return LAW_NOT_FINITE  # before MuJoCo zeroes it (and warns)
        disturbance = self._disturbance[k]
        terms = plant.constraint.terms(q, v)
        surface_force, surface_torque = plant.surface_friction(v, terms, self._normal_forces)
        plant.apply(data, tau, disturbance, surface_torque)
        warnings = plant.bad_state_warnings(data)
        mujoco.mj_step(model, data)
        q_next, v_next = plant.read_state(data)
        lam, reading = plant.contact_force(data, q), plant.tool_force(data)
        contact_force = reading.force + surface_force
        info = plant.constraint.nullspace_info(q, terms.J)
        self.log.write(
            k,
            StepRecord(
                q,
                v,
                tau,
                lam,
                plant.step_friction(data, v_next),
                disturbance,
                terms.phi,
                info.sigma_min,
                bool(info.rank_deficient),
                self._no_q if command.q_desired is None else command.q_desired,
                self._no_v if command.v_desired is None else command.v_desired,
                self._no_lam if command.lam_desired is None else command.lam_desired,
                contact_force,
                reading.contacts > 0,
                self._no_impulse,
                self._learned(),
                lam if sensor.measure() is None else sensor.measure(),
            ),
        )
        self._record_check(model, data)
        last = k == setup.steps - 1
        if last:
            plant.last_check = self.self_check()
        if plant.bad_state_warnings(data) > warnings:
            self._log_reset(t, tau)
            self._runaway = (np.full_like(v_next, np.nan), lam)
        elif is_runaway(q_next, v_next, lam, bool(info.rank_deficient), *setup.limits):
            self._runaway = (v_next, lam)
        if self._runaway is not None:
            plant.last_check = self.self_check()
            return DIVERGED
        if last:
            return 0
        self._q, self._v = q_next, v_next
        sensor.update(lam, SensedContact(contact_force, terms.normals, q, v, q_next, v_next))
        self._lam_previous, self._normal_forces = lam, reading.surface_normals
        return 0

    def _record_check(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        check = self._check
        check[0] += 1
        if self._plant.self_check:
            check[1] = max(check[1], float(data.solver_fwdinv[0]))
            check[2] = max(check[2], float(data.solver_fwdinv[1]))
        if data.nefc and int(data.solver_niter[0]) >= model.opt.iterations:
            check[3] += 1
