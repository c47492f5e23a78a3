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

from hybridctl.exceptions import InvalidParameterError, SimulationDiverged
from hybridctl.hardware.sensors import SensedContact
from hybridctl.plant.base import BILATERAL
from hybridctl.plant.disturbance import sample_disturbance
from hybridctl.plant.friction import JointFriction
from hybridctl.plant.mujoco import MujocoPlant, MujocoSelfCheck
from hybridctl.simulation import compiled_step, mujoco_compiled_step
from hybridctl.simulation.compiled_setup import compiled_parts, compiled_run, step_settings
from hybridctl.simulation.divergence import is_runaway
from hybridctl.simulation.log import SimulationLog, StepRecord
from hybridctl.simulation.steppers import (
    DIVERGED,
    LAW_NOT_FINITE,
    CommandHold,
    CompiledCalls,
    Stepper,
    _DirectCall,
)

__all__ = ["MujocoStepper"]

logger = logging.getLogger(__name__)

_MUJOCO_FRICTION = JointFriction()
"""The plant handle's joint friction, unused: MuJoCo applies the arm's own."""


class MujocoStepper(CompiledCalls, Stepper):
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
        event = self._settle(run, k, False, False)
        if event:
            self._report(self._plant.constraint, self._plant_model, event)
        self._read_controller_model(k)
        self._sense(run, self._sensor_form, k)
        if self._command(run, k) or self._apply(run, self._form, k):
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
        parts, missing = compiled_parts(setup, setup.steps)
        if parts is None:
            return missing
        robot, nv, m = plant.robot, plant.robot.nv, plant.constraint.m
        if record.shares_state:
            self._q, self._v = record.memory.qpos, record.memory.qvel
        else:
            self._q, self._v = setup.q0.copy(), setup.v0.copy()
        self._robot = robot
        settings = step_settings(
            setup,
            correct=False,  # MuJoCo's contact is soft: nothing to put back on Φ = 0
            one_sided=BILATERAL,
            joint_solve=False,  # MuJoCo's λ is the output of its solver for the torque
        )
        table = controller.reference_table(setup.times, robot.nq, nv)
        built = compiled_run(
            setup._replace(reference_table=table),
            log,
            parts,
            self._q,
            self._v,
            settings,
            hold_independent=False,
        )
        self._adopt(built, parts)
        run, shared = built.run, built.shared
        self._tally = mujoco_compiled_step.run_state(record, self._q, self._v, m)
        self._form = mujoco_compiled_step.plant_form(
            mujoco_compiled_step.MujocoStep(record, self._tally),
            _MUJOCO_FRICTION.parameters(nv),
            parts.actuators,
        )
        sensor_cached, law_name = self._sensor_cached, self._law_name
        self._apply: Any = _DirectCall(
            self, "_apply", mujoco_compiled_step.apply_command, "MuJoCo plant"
        )
        self._record: Any = _DirectCall(
            self, "_record", mujoco_compiled_step.record_step, "MuJoCo plant"
        )
        self._finish_and_prepare: Any = _DirectCall(
            self,
            "_finish_and_prepare",
            mujoco_compiled_step.finish_and_prepare,
            f"MuJoCo plant with the {law_name}",
            (*self._law_links, *self._geometry_links),
        )
        self._run = run
        if sensor_cached and shared and record.shares_state:
            self._handle = mujoco_compiled_step.mujoco_run(run, self._form, self._sensor_form)
            self._mj_step = functools.partial(mujoco.mj_step, self._model, self._data)
            self._pinocchio = functools.partial(robot.compute_terms, self._q, self._v)
            self._pinocchio()
            prepare = _DirectCall(
                self,
                "_prepare",
                mujoco_compiled_step.prepare_step,
                f"MuJoCo plant ({law_name})",
                (*self._law_links, *self._geometry_links),
            )
            status = prepare(run, self._form, self._sensor_form, 0)
            if status & compiled_step.EVENT_MASK:
                self._report(plant.constraint, self._plant_model, status)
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
