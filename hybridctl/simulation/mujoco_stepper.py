"""The step of a :class:`~hybridctl.plant.mujoco.MujocoPlant`: the controller through its
object API, MuJoCo's ``mj_step`` for the plant (see :mod:`hybridctl.plant.mujoco` for what is
logged and in which sign).

Step k: the controller is called at the measured state, ``controller(t_k, ControllerInput(q_k,
v_k, λ_{k−1}))`` (its own Pinocchio model evaluated there); the torque τ_k = τ₀ + T λ_meas with
λ_meas the sensor's measurement (``sensor.measure()``; the previous step's force where the sensor
gives none, the ideal sensor); τ_k to the actuators and −d(t_k), with the library's surface
friction at the previous step's normal force where the contact has one, to ``qfrc_applied``; one
``mj_step`` at the run's dt; row k of the log from the state the step started from and the forces
MuJoCo applied during it; ``sensor.update(λ_k, contact)``. A non-finite torque is reported as
:data:`LAW_NOT_FINITE` before MuJoCo sees it; MuJoCo's resets of a bad state (its ``BADQACC`` …
warnings) and a runaway state as :data:`DIVERGED`.

:func:`hybridctl.simulate` takes this stepper for a MuJoCo plant, in the one loop of
:mod:`hybridctl.simulation.loop`.
"""

from __future__ import annotations

import logging
from typing import Any

import mujoco
import numpy as np

from hybridctl.exceptions import InvalidParameterError, SimulationDiverged
from hybridctl.plant.disturbance import sample_disturbance
from hybridctl.plant.mujoco import MujocoPlant, MujocoSelfCheck
from hybridctl.plant.sensors import SensedContact
from hybridctl.simulation.divergence import is_runaway
from hybridctl.simulation.log import SimulationLog, StepRecord
from hybridctl.simulation.steppers import DIVERGED, LAW_NOT_FINITE, CommandHold, Stepper

__all__ = ["MujocoStepper"]

logger = logging.getLogger(__name__)


class MujocoStepper(Stepper):
    """Takes the steps of one run on a :class:`~hybridctl.plant.mujoco.MujocoPlant` (see the
    module docstring). The run's state is its own ``MjData``, made here.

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
        self._command = CommandHold(setup, joint_solve=False)  # MuJoCo solves λ on its own
        self._check = [0, 0.0, 0.0, 0]  # steps, max qfrc, max efc, unconverged
        plant.last_check = None

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._q, self._v

    def runaway(self) -> tuple[np.ndarray, np.ndarray]:
        return self._runaway  # type: ignore[return-value]

    @property
    def data(self) -> mujoco.MjData:
        """The run's MuJoCo state."""
        return self._data

    def self_check(self) -> MujocoSelfCheck:
        """MuJoCo's forward–inverse consistency over the steps taken so far."""
        steps, qfrc, efc, unconverged = self._check
        return MujocoSelfCheck(int(steps), float(qfrc), float(efc), int(unconverged))

    def step(self, k: int) -> int:
        setup, plant, model, data = self.setup, self._plant, self._model, self._data
        sensor = setup.sensor
        t = k * setup.dt
        q, v = self._q, self._v
        try:
            command = self._command.at(k, q, v, self._lam_previous)
        except SimulationDiverged:
            return LAW_NOT_FINITE
        tau = command.tau
        if not np.isfinite(tau).all():
            return LAW_NOT_FINITE  # before MuJoCo zeroes it (and writes MUJOCO_LOG.TXT)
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
            logger.warning(
                "MuJoCo found a non-finite or huge value at t = %.4f s (ctrl = %s) and reset "
                "its state or zeroed the controls: the run stops here",
                t,
                np.array2string(tau, precision=3),
            )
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
