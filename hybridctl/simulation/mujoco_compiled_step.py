r"""The compiled MuJoCo step: a law's compiled form between two ``mj_step`` calls.

A run on a :class:`~hybridctl.plant.mujoco.MujocoPlant` whose controller and sensor have
compiled forms is a :class:`~hybridctl.simulation.compiled_step.Run`, as on the library's own
plants, and shares its parts: :func:`~hybridctl.simulation.compiled_step.settle` evaluates the
plant's model (Pinocchio's passes at the state MuJoCo reached, then Φ, J_Φ, the tangent basis
and σ_min), :func:`~hybridctl.simulation.compiled_step.sense` the sensor,
:func:`~hybridctl.simulation.compiled_step.command` the law, the control period, the delay and
the held command (with ``joint_solve`` off: τ₀ + T λ_meas is
held, MuJoCo cannot solve the force loop). What :func:`~hybridctl.simulation.compiled_step.
respond` does for a plant of the library is here two calls around Python's ``mj_step``:

1. :func:`apply_command`: the actuators, the torque into ``ctrl``, −d(t_k) and the library's
   surface friction into ``qfrc_applied``; the part of row k known before the step (q_k, v_k,
   τ_k, d, Φ, σ_min, the reference); MuJoCo's warning count;
2. ``mujoco.mj_step(model, data)``, from Python (where the bindings turn MuJoCo's errors into
   exceptions);
3. :func:`record_step`: the contact force read from ``mjData`` in place
   (:mod:`hybridctl.plant.mujoco_memory`), λ in the project's sign, the joint friction of the
   step, the rest of row k; the self-check's tally; MuJoCo's resets of a bad state and the
   runaway check (:data:`~hybridctl.simulation.compiled_step.DIVERGED`); the state the step
   reached (MuJoCo's own qpos and qvel where they are Pinocchio's q and v, else copied).

The plant's records travel as a :class:`~hybridctl.simulation.compiled_step.PlantForm` whose
``dynamics`` is a :class:`MujocoStep` (its ``friction`` is unused: the joint friction is
MuJoCo's own). Both functions take the run and that form only, so they
compile once for every law, sensor and surface. What is logged, and in which sign, is
:mod:`hybridctl.plant.mujoco`'s.

Each call from Python into compiled code costs 0.15–0.4 µs (about 0.1 µs per record it
unboxes), and a step has about 13 µs (three bare ``mj_step`` calls on ur5-plane). Where
nothing but Pinocchio has to run in Python between the parts (the controller reads the plant's
model, exactly, and q, v are MuJoCo's own), the stepper calls them fused, once per step, with
the run and the two forms in one handle (:class:`MujocoRun`): after ``mj_step`` and
Pinocchio's passes at the state it reached, :func:`finish_and_prepare` records step k and
prepares step k + 1 (:func:`prepare_step`: ``settle``, ``sense``, ``command``,
:func:`apply_command`), compiled once per sensor (``command`` reaches the law through its
address, whatever it is). Their statuses are bits that combine (``compiled_step``'s table):
the tangent basis's event, LAW_NOT_FINITE of step k + 1's command, DIVERGED of step k. They
call the sensor through ``sense``, which is written to the disk cache, so they serve the
library's sensors only; a sensor of one's own takes the parts one call each, with
``sense_outside``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit, types
from numba.experimental import structref

from constraints.linalg import assign
from hybridctl.hooks import actuator_torque
from hybridctl.plant.mujoco_kernels import (
    MujocoPlantRecord,
    dry_friction_forces,
    normal_multipliers,
    read_joints,
    surface_friction_force,
)
from hybridctl.plant.mujoco_memory import constraint_rows, dry_friction_rows, tool_contacts
from hybridctl.simulation.compiled_step import (
    DIVERGED,
    LAW_NOT_FINITE,
    PlantForm,
    _borrowed,
    command,
    from_the_library,
    log_state_row,
    sense,
    settle,
)
from hybridctl.simulation.divergence import is_runaway

__all__ = [
    "MujocoRun",
    "MujocoRunState",
    "MujocoStep",
    "apply_command",
    "finish_and_prepare",
    "mujoco_run",
    "plant_form",
    "prepare_step",
    "record_step",
    "run_state",
]


class MujocoRunState(NamedTuple):
    """What the compiled MuJoCo step carries from one step to the next (updated in place)."""

    q_next: np.ndarray
    """The configuration the step reached (nq,) (``qpos`` itself where it is q)."""
    v_next: np.ndarray
    """Its velocity (nv,) [rad/s] (``qvel`` itself where it is v)."""
    normal_forces: np.ndarray
    """The surfaces' normal forces on the tool of the last step (m, 3) [N], which set the
    library's surface friction of the next."""
    surface_force: np.ndarray
    """The library's surface friction applied over this step (3,) [N], world frame."""
    surface_normals: np.ndarray
    """The surfaces' normal forces on the tool of this step (m, 3) [N] (scratch)."""
    contact_force: np.ndarray
    """MuJoCo's contact force on the tool of this step (3,) [N], world frame (scratch)."""
    dry_friction: np.ndarray
    """MuJoCo's dry-friction joint forces of this step (nv,) [N·m] (scratch)."""
    warnings_before: np.ndarray
    """MuJoCo's count of bad-state warnings before this step (1,) int64."""
    checked_steps: np.ndarray
    """The self-check's tally (:class:`~hybridctl.plant.mujoco.MujocoSelfCheck`): steps
    (1,) int64."""
    qfrc_discrepancy: np.ndarray
    """max ``solver_fwdinv[0]`` (1,) [N·m]."""
    efc_discrepancy: np.ndarray
    """max ``solver_fwdinv[1]`` (1,) [N]."""
    unconverged_steps: np.ndarray
    """Steps where the solver used all its iterations (1,) int64."""


class MujocoStep(NamedTuple):
    """The MuJoCo plant's side of a compiled run: the plant and its ``MjData``, and the state
    the steps carry."""

    plant: MujocoPlantRecord
    state: MujocoRunState


@structref.register
class MujocoRunType(types.StructRef):
    def preprocess_fields(self, fields):  # type: ignore[no-untyped-def]
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class MujocoRun(structref.StructRefProxy):
    """A :class:`~hybridctl.simulation.compiled_step.Run` with its MuJoCo plant's form
    (``plant``) and its sensor's (``sensor``), in one handle: a call from Python unboxes one
    record instead of three (≈ 0.1 µs each). The law is the run's (its entry's address)."""


structref.define_proxy(MujocoRun, MujocoRunType, ["run", "plant", "sensor"])


@njit(cache=True)
def _make_mujoco_run(run: Any, plant: Any, sensor: Any) -> MujocoRun:
    return MujocoRun(run, plant, sensor)


def mujoco_run(run: Any, plant: Any, sensor: Any) -> MujocoRun:
    """The :class:`MujocoRun` of a run, its MuJoCo plant's and sensor's forms (shared, not
    copied), for a sensor of the library (:func:`~hybridctl.simulation.compiled_step.
    from_the_library`: the handle's constructor is written to the disk cache)."""
    return _make_mujoco_run(run, plant, sensor)


@njit(cache=True)
def _make_plant_form(step: Any, friction: Any, actuators: Any, kernel: np.ndarray) -> PlantForm:
    """The :class:`~hybridctl.simulation.compiled_step.PlantForm` of a MuJoCo step's,
    its friction's and its actuators' records. Apart from the stepped plants' constructor
    (:func:`hybridctl.simulation.compiled_step.plant_form`) so that the disk cache's index of
    that one holds no MuJoCo type, which a run of another plant would otherwise import
    MuJoCo to read."""
    return PlantForm(step, friction, actuators, kernel)


def plant_form(step: MujocoStep, friction: Any, actuators: Any) -> PlantForm:
    """The MuJoCo plant's compiled form, for the fused step (:func:`prepare_step`,
    :func:`finish_and_prepare`): its step's, friction's and actuators' records, shared, not
    copied. It has no kernel: ``mj_step`` steps the plant, from Python."""
    library = from_the_library(step, friction, actuators)
    make = _make_plant_form if library else _make_plant_form_outside
    return make(step, friction, actuators, np.zeros(1, np.int64))


_make_plant_form_outside = njit(_make_plant_form.py_func)
""":func:`_make_plant_form` for records not all of the library's (never written to the disk
cache, :func:`~hybridctl.simulation.compiled_step.from_the_library`)."""


def run_state(plant: MujocoPlantRecord, q: np.ndarray, v: np.ndarray, m: int) -> MujocoRunState:
    """A fresh :class:`MujocoRunState`; ``q``, ``v`` are the run's state arrays (MuJoCo's own
    where :attr:`~hybridctl.plant.mujoco_kernels.MujocoPlantRecord.shares_state`)."""
    shares = plant.shares_state
    return MujocoRunState(
        q if shares else np.zeros_like(q),
        v if shares else np.zeros_like(v),
        np.zeros((m, 3)),
        np.zeros(3),
        np.zeros((m, 3)),
        np.zeros(3),
        np.zeros(v.shape[0]),
        np.zeros(1, dtype=np.int64),
        np.zeros(1, dtype=np.int64),
        np.zeros(1),
        np.zeros(1),
        np.zeros(1, dtype=np.int64),
    )


@njit(cache=True, inline="always")
def _bad_states(plant: MujocoPlantRecord) -> int:
    """How often MuJoCo found a non-finite or huge qpos, qvel, qacc or ctrl."""
    count = 0
    for warning in plant.bad_state_warnings:
        count += plant.memory.warnings[warning]
    return count


@njit(cache=True)
def apply_command(run: Any, form: Any, k: int) -> int:
    """Step k's inputs to MuJoCo, after :func:`~hybridctl.simulation.compiled_step.command`
    (the module docstring). Returns 0, or :data:`~hybridctl.simulation.compiled_step.
    LAW_NOT_FINITE` for a non-finite torque (before MuJoCo would zero it)."""
    step = _borrowed(form.dynamics)
    plant, state, memory = step.plant, step.state, step.plant.memory
    settings = run.settings
    held = _borrowed(run.held)
    tau = actuator_torque(_borrowed(form.actuators), held.tau) if settings.actuators else held.tau
    for i in range(tau.shape[0]):
        if not np.isfinite(tau[i]):
            return LAW_NOT_FINITE
    model = _borrowed(run.plant_model)
    log, reference = _borrowed(run.log), _borrowed(run.reference)
    q, v = _borrowed(run.q), _borrowed(run.v)
    disturbance = run.disturbance[k]
    order, ctrl = plant.actuator_order, memory.ctrl
    for j in range(order.shape[0]):
        ctrl[j] = tau[order[j]]
    dof, applied = plant.dof_of_v, memory.qfrc_applied
    if plant.surface_friction > 0.0:
        force, generalised = surface_friction_force(
            plant.surface_friction,
            settings.dt,
            plant.slip_velocity,
            v,
            model.point_jacobian,
            model.M_inv,
            state.normal_forces,
        )
        assign(state.surface_force, force)
        for i in range(dof.shape[0]):
            applied[dof[i]] = generalised[i] - disturbance[i]
    else:  # no surface friction: J_xᵀ F = 0
        for i in range(dof.shape[0]):
            applied[dof[i]] = 0.0 - disturbance[i]
    state.warnings_before[0] = _bad_states(plant)
    log_state_row(log, reference, k, q, v, tau, disturbance, model)
    if not settings.ideal_sensor:
        assign(log.lam_measured[k], run.measured)
    return 0


@njit(cache=True)
def record_step(run: Any, form: Any, k: int, last: bool) -> int:
    """Row k's forces after ``mj_step``, the self-check's tally, the divergence checks and the
    state the step reached (the module docstring). Returns 0 or :data:`~hybridctl.simulation.
    compiled_step.DIVERGED` (a runaway, or MuJoCo's reset of a bad state: then v⁺ is NaN).
    After the last step and a failed one, what the next step would read is left as it was
    (the run's q and v, where they are not MuJoCo's own, and the last step's forces)."""
    step = _borrowed(form.dynamics)
    plant, state, memory = step.plant, step.state, step.plant.memory
    settings = run.settings
    model = _borrowed(run.plant_model)
    log = _borrowed(run.log)
    surface_normals, contact_force = state.surface_normals, state.contact_force
    surface_normals.fill(0.0)
    contact_force.fill(0.0)
    contacts = tool_contacts(memory, plant.tool, plant.surfaces, surface_normals, contact_force)
    lam = log.lam[k]
    normal_multipliers(surface_normals, model.normals, contacts, lam)
    q_next, v_next = state.q_next, state.v_next
    if not plant.shares_state:
        read_joints(
            plant.q_index,
            plant.v_index,
            plant.qpos_index,
            plant.qvel_index,
            plant.continuous,
            memory.qpos,
            memory.qvel,
            q_next,
            v_next,
        )
    nv = v_next.shape[0]
    friction = log.friction[k]
    for i in range(nv):
        friction[i] = plant.damping[i] * v_next[i]
    if plant.dry_friction:
        dry = state.dry_friction
        dry.fill(0.0)
        row_types, row_ids, row_forces = dry_friction_rows(memory)
        dry_friction_forces(row_types, row_ids, row_forces, plant.friction_row, plant.dof_of_v, dry)
        for i in range(nv):
            friction[i] -= dry[i]
    for j in range(3):
        log.contact_force[k, j] = contact_force[j] + state.surface_force[j]
    log.in_contact[k] = contacts > 0
    if settings.ideal_sensor:
        assign(log.lam_measured[k], lam)
    state.checked_steps[0] += 1
    if plant.self_check:
        state.qfrc_discrepancy[0] = max(state.qfrc_discrepancy[0], memory.fwdinv[0])
        state.efc_discrepancy[0] = max(state.efc_discrepancy[0], memory.fwdinv[1])
    if constraint_rows(memory) > 0 and memory.niter[0] >= plant.iterations:
        state.unconverged_steps[0] += 1
    assign(run.lam, lam)
    if _bad_states(plant) > state.warnings_before[0]:
        for i in range(nv):
            run.v_next[i] = np.nan
        return DIVERGED
    assign(run.v_next, v_next)
    rank_deficient = model.status[1] > 0.5
    if is_runaway(
        q_next, v_next, lam, rank_deficient, settings.velocity_limit, settings.force_limit
    ):
        return DIVERGED
    if last:
        return 0
    if not plant.shares_state:
        assign(run.q, q_next)
        assign(run.v, v_next)
    assign(state.normal_forces, surface_normals)
    assign(run.J_step, model.J)
    assign(run.normals_step, model.normals)
    return 0


@njit(cache=True)
def prepare_step(run: Any, form: Any, sensor: Any, k: int) -> int:
    """Step k up to ``mj_step``, after Pinocchio's passes at its state: ``settle``, ``sense``,
    ``command`` and :func:`apply_command`. Returns the tangent basis's event, with
    LAW_NOT_FINITE where the law or the torque is not finite."""
    never = k < 0  # False as a runtime bool: a literal would compile settle once more
    event = settle(run, k, never, never)
    sense(run, sensor, k)
    if command(run, k):
        return event | LAW_NOT_FINITE
    return event | apply_command(run, form, k)


@njit(cache=True)
def finish_and_prepare(handle: Any, k: int, last: bool) -> int:
    """:func:`record_step` of step k, then (where it went on and was not the last)
    :func:`prepare_step` of step k + 1, after Pinocchio's passes at the state step k reached
    (``handle``: a :class:`MujocoRun`). Returns DIVERGED of step k, or step k + 1's status."""
    run, form = handle.run, handle.plant
    status = record_step(run, form, k, last)
    if status or last:
        return status
    return prepare_step(run, form, handle.sensor, k + 1)
