r"""The compiled step: every shipped controller, plant, friction, actuators, sensor and encoders,
compiled once each.

A run is a :class:`Run` (a numba ``StructRef``: one handle that compiled code reads and updates
in place, cheap to pass on every step). Its type is the same for every law, plant, sensor and
surface, so the functions that take it alone compile once for all of them. The controller's,
the plant's (with its friction and actuators), the sensor's and the encoders' records travel
beside it, each in its own handle (:class:`ControllerForm`, :class:`PlantForm`,
:class:`ComponentForm`), and only the function that uses one is specialised on it: a new law
compiles its kernel and :func:`law_entry` for that law (which :func:`command` calls through its
address), a new plant its kernel and :func:`respond` (the plant's kernel through its address
too), new friction or actuators :func:`respond`, a new sensor :func:`sense`, new encoders
:func:`measure_joints`, never the rest of the step again (``docs/design.md``). Between
compiled calls Python only asks Pinocchio for its two passes at the new state
(:meth:`robots.Robot.compute_terms`), whose outputs the run reads in place
(:class:`robots.robot.PinocchioViews`, :func:`robots.robot.frame_state`). Step k is four parts,
one call from Python (:func:`advance`, each part through its address) where settle asks for
nothing and the controller's model is the plant's, else four:

1. :func:`settle`, on the state step k − 1 reached (Pinocchio's passes there): the constraint's
   terms (Φ, J_Φ, J̇_Φ v) and the post-step correction: an impulse along the step's normals
   where only the velocity has left the constraint (compiled,
   :func:`constraints.linalg.impulse_projection`), Newton steps (:func:`correction_step`, each
   after Pinocchio's kinematics at the new q) where the position has; then the tangent basis
   of the state step k starts from.
2. :func:`sense`: the sensor takes the last step's force (:func:`hybridctl.hooks.
   sensor_reading`, resolved by its record's type) into the measurement the law reads.
3. :func:`command`: the controller's law at a control instant (:func:`law_entry` and the law's
   kernel, each through its address: :func:`hybridctl.hooks.call_law`), and the command it
   holds.
4. :func:`respond`: the actuators (:func:`hybridctl.hooks.actuator_torque`), the friction
   (:func:`hybridctl.hooks.friction_torque`), the disturbance and the plant's dynamics
   (its kernel through its address, :func:`hybridctl.hooks.call_plant`); the log's row k; the
   semi-implicit Euler step
   v⁺ = v + dt q̈, q⁺ = q ⊕ dt v⁺; the divergence check.

Where the controller's model is not the plant's (another constraint object, another robot of
the same joint structure, or encoders between the two), at each control instant before
:func:`command`: the encoders' reading (:func:`measure_joints`, :func:`hybridctl.hooks.
encoder_reading`), then its own terms and basis at the measured state
(:func:`settle` with ``controller``).

The arithmetic is the object API's: the same kernels, called from here.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit, typeof, types
from numba.core import cgutils
from numba.experimental import structref
from numba.extending import intrinsic

from constraints.combined import ConstraintGeometry, empty_geometry, geometry_terms
from constraints.constraint import IMPULSE_DAMPING
from constraints.kernels import TangentLayout, TangentMemory
from constraints.kernels import tangent_basis as basis_kernel
from constraints.linalg import (
    MINIMUM_NORM_DAMPING,
    assign,
    damped_minimum_norm,
    impulse_projection,
    mv,
)
from hybridctl.address_calls import KernelLink, call_through_address
from hybridctl.hooks import (
    LAW_INPUTS,
    LAW_RESULT,
    actuator_torque,
    call_law,
    call_plant,
    check_inputs,
    encoder_reading,
    friction_torque,
    law_link,
    learned_output,
    plant_link,
    sensor_reading,
)
from hybridctl.references import ReferenceTable
from hybridctl.simulation.divergence import is_runaway
from hybridctl.simulation.log import SimulationLog
from hybridctl.step_inputs import (
    LawInputs,
    ModelTerms,
    PlantInputs,
    SensorInputs,
    empty_model_terms,
)
from robots.robot import (
    JointLayout,
    PinocchioViews,
    frame_kinematics,
    frame_state,
    integrate_configuration,
)

__all__ = [
    "DIVERGED",
    "LAW_NOT_FINITE",
    "NEEDS_POSITION_CORRECTION",
    "NEEDS_REFRESH",
    "ComponentForm",
    "ControllerForm",
    "ModelState",
    "PlantForm",
    "Run",
    "command",
    "component_form",
    "controller_form",
    "plant_form",
    "respond",
    "sense",
    "settle",
]

# The status codes of the compiled calls, in one table:
#
# | code | name                      | returned by       | meaning                              |
# |------|---------------------------|-------------------|--------------------------------------|
# | 0    | (none) / CORRECTED        | every call        | done / the correction is done        |
# | 1–3  | EVENT_MASK bits           | settle            | the tangent basis's event            |
# |      |                           |                   | (constraints.kernels.TANGENT_*)      |
# | 1    | STEPPED                   | correction_step   | a Newton step moved q                |
# | 2    | OUT_OF_STEPS              | correction_step   | |Φ| is above tolerance, no step left |
# | 4    | NEEDS_REFRESH             | settle            | an impulse changed v                 |
# | 8    | NEEDS_POSITION_CORRECTION | settle            | q left the constraint                |
# | 16   | DIVERGED                  | respond           | the step ran away                    |
# | 32   | LAW_NOT_FINITE            | command           | the law's state became non-finite    |
# | 64   | SETTLED_ONLY              | advance           | settle alone: its status, Python on  |
#
# settle's codes are bits that combine; correction_step's are its own (0–2).
CORRECTED = 0
"""Status of :func:`correction_step`: the state is back on the constraint, its velocity too."""
STEPPED = 1
"""Status of :func:`correction_step`: a Newton step moved q; evaluate the kinematics again."""
OUT_OF_STEPS = 2
"""Status of :func:`correction_step`: |Φ| is still above the tolerance and no step is left."""
DIVERGED = 16
"""Status of :func:`respond`: the step ran away (see
:func:`~hybridctl.simulation.divergence.is_runaway`)."""
LAW_NOT_FINITE = 32
"""Status of :func:`command`: the law's adaptive state became non-finite."""
NEEDS_REFRESH = 4
"""Status of :func:`settle`: an impulse changed v; evaluate the state again."""
NEEDS_POSITION_CORRECTION = 8
"""Status of :func:`settle`: q has left the constraint; settle took the first Newton step back
(:func:`correction_step`), the stepper finishes the correction."""
EVENT_MASK = 3
"""The low bits of :func:`settle`'s status: the tangent basis's event."""


class StepSettings(NamedTuple):
    """What a run's step is set to, fixed for the run."""

    dt: float
    """The simulation step [s]."""
    velocity_limit: float
    """|v| above which the run has run away [rad/s or m/s]."""
    force_limit: float
    """|λ| above which it has [N]."""
    position_tolerance: float
    """|Φ| above which the state is corrected back onto the constraint [m]."""
    velocity_tolerance: float
    """|J_Φ v| above which the velocity is [m/s]."""
    correct: bool
    """Whether the plant corrects the state after a step (a rigid plant)."""
    control_period: int
    """Simulation steps between two control instants."""
    delay: bool
    """The command applies from the next control instant (one period of computation delay)."""
    actuators: bool
    """The command goes through the actuators' limits and lag."""
    one_sided: bool
    """The contact can let go (a one-sided rigid contact)."""
    restitution: float
    """Its coefficient of restitution e [-]."""
    side: float
    """The tool's side s = ±1 of the surface, which the contact pushes from."""
    ideal_sensor: bool
    """The force sensor is ideal: the force feedback sees the λ being solved (where the plant
    solves it, :attr:`joint_solve`), the law reads λ of the last step."""
    joint_solve: bool = True
    """The plant solves λ with the torque, so that an ideal sensor's force feedback T is
    applied with the step's own λ; False for a plant that cannot (MuJoCo): τ₀ + T λ_meas is
    then held from the control instant, as with a sampled sensor
    (:class:`~hybridctl.simulation.steppers.CommandHold`'s ``joint_solve``)."""


class HeldCommand(NamedTuple):
    """The zero-order hold of the command between control instants (updated in place)."""

    tau: np.ndarray
    """τ₀ applied now (nv,) [N·m] (with a sampled sensor, or without the joint solve of
    :attr:`StepSettings.joint_solve`: τ₀ + T λ_meas, and T = 0)."""
    T: np.ndarray
    """The force feedback solved with λ (ideal sensor) (nv, m)."""
    pending_tau: np.ndarray
    """The command computed at the last instant, applied from the next one (delay = 1)."""
    pending_T: np.ndarray
    """Its force feedback."""


class ModelState(NamedTuple):
    """A constraint model as the compiled step evaluates it, with its terms at the last state
    (arrays overwritten in place)."""

    geometry: ConstraintGeometry
    """The constraint's rows: surfaces on a point and orientations of its frame."""
    layout: TangentLayout
    memory: TangentMemory
    M: np.ndarray
    M_inv: np.ndarray
    bias: np.ndarray
    phi: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray
    L: np.ndarray
    status: np.ndarray
    """(σ_min(J_b), rank deficient 0/1) (2,)."""
    point: np.ndarray
    """The constrained point x (3,) [m]."""
    point_jacobian: np.ndarray
    """J_x (3, nv)."""
    point_bias: np.ndarray
    """J̇_x v (3,) [m/s²]."""
    normals: np.ndarray
    """∇φ_i at x (m, 3) (zero on the orientation rows)."""
    phi_t: np.ndarray
    """∂Φ/∂t (m,): zeros, the compiled step's constraints do not move."""
    surface_velocity: np.ndarray
    """The surfaces' material velocities at x (m, 3): zeros likewise."""


@structref.register
class RunType(types.StructRef):
    def preprocess_fields(self, fields):  # type: ignore[no-untyped-def]
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class Run(structref.StructRefProxy):
    """One run's components, tables, log and state, as compiled code holds them."""


class RunFields(NamedTuple):
    """The fields of a :class:`Run`, in order."""

    plant_model: ModelState
    """The plant's constraint model and its terms."""
    controller_model: ModelState
    """The controller's (the plant's own where ``shared_model``)."""
    plant_views: PinocchioViews
    """Pinocchio's data of the plant's arm, for the plant's frame."""
    controller_views: PinocchioViews
    """Those of the controller's model (the plant's where ``shared_model``)."""
    shared_model: bool
    """Whether the controller's model is the plant's object."""
    joints: JointLayout
    """Where the joints sit in q and v."""
    measured: np.ndarray
    """λ_meas (m,) [N], the sensor's measurement at this step (:func:`sense`), updated in
    place."""
    held: HeldCommand
    """The command held between control instants, and the one pending under a delay."""
    reference: ReferenceTable
    """The controller's reference on the time grid."""
    disturbance: np.ndarray
    """d(t_k) (N, nv) [N·m]."""
    log: SimulationLog
    """The run's log."""
    q: np.ndarray
    """The state's configuration, updated in place."""
    v: np.ndarray
    """Its velocity, updated in place."""
    q_measured: np.ndarray
    """The configuration the controller read at the last control instant (nq,)."""
    v_measured: np.ndarray
    """The velocity it read (nv,) [rad/s]."""
    J_step: np.ndarray
    """J_Φ of the last step (the normals of a correcting impulse)."""
    normals_step: np.ndarray
    """∇φ_i of the last step (m, 3) (the direction of that impulse's force on the point)."""
    hold_independent: bool
    """Whether the position correction moves the dependent coordinates only."""
    lam: np.ndarray
    """λ of the last step (for the divergence message)."""
    v_next: np.ndarray
    """v⁺ of the last step (for the divergence message)."""
    addresses: np.ndarray
    """(:data:`ADDRESSES`,) int64, what the step calls through its address: the law's entry
    (:func:`law_entry` compiled for its form, at :data:`LAW_ENTRY`) and its form (the
    :class:`ControllerForm`'s meminfo, :data:`LAW_FORM`), which :func:`command` calls,
    :func:`constraints.combined.geometry_terms` (:data:`GEOMETRY`), which the models'
    evaluation calls (written by :func:`controller_form` and :func:`geometry_link` before the
    first step), and what :func:`advance` calls (:data:`SETTLE` …, :func:`part_links`)."""
    settings: StepSettings
    """What the step is set to."""


structref.define_proxy(Run, RunType, list(RunFields._fields))


@structref.register
class ControllerFormType(types.StructRef):
    def preprocess_fields(self, fields):  # type: ignore[no-untyped-def]
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class ControllerForm(structref.StructRefProxy):
    """A controller's compiled form as :func:`command` takes it: its law's record (``law``),
    its state record (``memory``) and its kernel's address (``kernel`` (1,) int64, written by
    a :class:`~hybridctl.address_calls.KernelLink` before the first step)."""


structref.define_proxy(ControllerForm, ControllerFormType, ["law", "memory", "kernel"])


@structref.register
class PlantFormType(types.StructRef):
    def preprocess_fields(self, fields):  # type: ignore[no-untyped-def]
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class PlantForm(structref.StructRefProxy):
    """A plant's compiled form as :func:`respond` takes it: its record (``dynamics``), its joint
    friction's (``friction``, :func:`hybridctl.hooks.compiled_friction`) and the actuators'
    between the command and the joints (``actuators``, :func:`hybridctl.hooks.
    compiled_actuators`), and its kernel's address (``kernel`` (1,) int64, as
    :class:`ControllerForm`'s; unused by the MuJoCo plant, whose step is MuJoCo's)."""


structref.define_proxy(PlantForm, PlantFormType, ["dynamics", "friction", "actuators", "kernel"])


@structref.register
class ComponentFormType(types.StructRef):
    def preprocess_fields(self, fields):  # type: ignore[no-untyped-def]
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class ComponentForm(structref.StructRefProxy):
    """A sensor's or the encoders' compiled form as :func:`sense` or :func:`measure_joints`
    takes it: its record (``record``)."""


structref.define_proxy(ComponentForm, ComponentFormType, ["record"])


def _null_meminfos(context: Any, builder: Any, typ: Any, value: Any) -> Any:
    """The LLVM value of an array, or of a (nested) tuple's arrays, with no memory owner."""
    if isinstance(typ, types.Array):
        array = context.make_array(typ)(context, builder, value=value)
        array.meminfo = cgutils.get_null_value(array.meminfo.type)
        return array._getvalue()
    if isinstance(typ, types.BaseTuple):
        out = value
        members: Any = typ
        for index, member in enumerate(members):
            item = _null_meminfos(context, builder, member, builder.extract_value(value, index))
            out = builder.insert_value(out, item, index)
        return out
    return value


def _borrowed_views(typingctx: Any, value: Any) -> Any:
    """The same array or record of arrays, as borrowed views (no reference counts): the run
    holds the arrays, so the views that compiled code passes around within a step need no
    counting. Numba raises and lowers an array's count atomically each time a record holding it
    is passed, copied or taken apart: about 1 200 atomic operations per step of the paper's
    case before (``NUMBA_DEBUG_NRT=1``, ``docs/design.md``). Only for the run's own arrays,
    never for a temporary, which numba frees after its last use."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return _null_meminfos(context, builder, signature.args[0], args[0])

    return value(value), codegen


_borrowed: Any = intrinsic(_borrowed_views)


LAW_ENTRY, LAW_FORM, GEOMETRY = 0, 1, 2
"""Where :attr:`RunFields.addresses` holds each address."""
SETTLE, SENSE, COMMAND, RESPOND, SENSOR_FORM, PLANT_FORM = 3, 4, 5, 6, 7, 8
"""Where it holds the addresses :func:`advance` calls: the step's four parts, compiled for the
run's forms, and the sensor's and the plant's forms (their meminfos)."""
ADDRESSES = 9
"""The size of :attr:`RunFields.addresses`."""
_VECTOR, _MATRIX = types.Array(types.float64, 1, "C"), types.Array(types.float64, 2, "C")
GEOMETRY_ARGUMENTS: Any = (typeof(empty_geometry()), _MATRIX, _MATRIX, _VECTOR, _VECTOR, _VECTOR)
"""The numba types of :func:`constraints.combined.geometry_terms`'s arguments as the step
passes them: the geometry, the frame's placement and J_6, its acceleration and velocity, v."""
GEOMETRY_RESULT: Any = types.Tuple((_VECTOR, _MATRIX, _VECTOR, _VECTOR, _MATRIX, _VECTOR, _MATRIX))
"""What it returns: Φ, J_Φ, J̇_Φ v, x, J_x, J̇_x v, the normals."""


def _call_geometry_terms(
    typingctx: Any,
    address: Any,
    geometry: Any,
    placement: Any,
    J6: Any,
    acceleration: Any,
    velocity: Any,
    v: Any,
) -> Any:
    arguments = (geometry, placement, J6, acceleration, velocity, v)
    check_inputs(arguments, GEOMETRY_ARGUMENTS, "the geometry's arguments")
    call = call_through_address(GEOMETRY_RESULT, "the constraint's geometry")
    return GEOMETRY_RESULT(address, *arguments), call


_geometry_terms: Any = intrinsic(_call_geometry_terms)


def geometry_link(addresses: np.ndarray) -> KernelLink:
    """The link that writes :func:`constraints.combined.geometry_terms`'s address into a run's
    :attr:`RunFields.addresses` (compiled once for every constraint: one geometry type)."""
    return KernelLink(geometry_terms, GEOMETRY_ARGUMENTS, GEOMETRY_RESULT, addresses, GEOMETRY)


@njit(cache=True, inline="always")
def _evaluate_model(
    model: ModelState, v: np.ndarray, views: PinocchioViews, addresses: np.ndarray
) -> None:
    """The model's M, M⁻¹, C v + G, Φ, J_Φ and J̇_Φ v from Pinocchio's data, in place."""
    M, M_inv, bias, placement, J6, acceleration, velocity = frame_state(views)
    phi, J, Jdot_v, x, Jx, acceleration_bias, normals = _geometry_terms(
        addresses[GEOMETRY], model.geometry, placement, J6, acceleration, velocity, v
    )
    assign(model.normals, normals)
    assign(model.point, x)
    assign(model.point_jacobian, Jx)
    assign(model.point_bias, acceleration_bias)
    assign(model.M, M)
    assign(model.M_inv, M_inv)
    assign(model.bias, bias)
    assign(model.phi, phi)
    assign(model.J, J)
    assign(model.Jdot_v, Jdot_v)


@njit(cache=True, inline="always")
def _terms(model: ModelState) -> ModelTerms:
    """The :class:`~hybridctl.step_inputs.ModelTerms` of a model at its last state (its arrays,
    not copies)."""
    return ModelTerms(
        model.M,
        model.M_inv,
        model.bias,
        model.phi,
        model.J,
        model.Jdot_v,
        model.L,
        model.layout.dependent,
        model.status[1] > 0.5,
        model.point,
        model.point_jacobian,
        model.point_bias,
        model.normals,
        model.phi_t,
        model.surface_velocity,
    )


@njit(cache=True, inline="always")
def _reference_row(reference: ReferenceTable, k: int) -> ReferenceTable:
    """Row k of the reference table, as a law reads it."""
    return ReferenceTable(
        reference.q_a[k],
        reference.v_a[k],
        reference.a_a[k],
        reference.lam[k],
        reference.q[k],
        reference.v[k],
        reference.x[k],
        reference.xdot[k],
        reference.xddot[k],
    )


@njit(cache=True, inline="always")
def _update_basis(model: ModelState) -> int:
    """The tangent basis at the model's current J_Φ; returns the basis's event."""
    L, sigma, rank_deficient, event = basis_kernel(model.layout, model.memory, model.J)
    assign(model.L, L)
    model.status[0] = sigma
    model.status[1] = 1.0 if rank_deficient else 0.0
    return event


@njit(cache=True)
def _log_impulse(run: Any, k: int, impulse: np.ndarray) -> None:
    """Book a correction's impulse Λ (m,) [N·s] on the step that reached the state (row
    k − 1): Λ/dt into λ and, along the step's normals, into the contact force."""
    log, dt = _borrowed(run.log), run.settings.dt
    normals = run.normals_step
    for i in range(impulse.shape[0]):
        log.lam[k - 1, i] += impulse[i] / dt
        log.impulse[k - 1, i] += impulse[i]
        for j in range(3):
            log.contact_force[k - 1, j] -= normals[i, j] * impulse[i] / dt


@njit(cache=True)
def _stop_normal_velocity(run: Any, k: int, M_inv: np.ndarray, J: np.ndarray) -> bool:
    """The correcting impulse along the step's normals J_0: J_Φ v⁺ = 0 (bilateral), or for a
    one-sided contact J_0 v⁺ = −e J_0 v where the tool approaches along J_0, nothing where it
    leaves (:mod:`hybridctl.plant.contact`). Returns whether v changed."""
    settings, v = run.settings, run.v
    scale = 1.0
    if settings.one_sided:  # along the step's normal J_0 alone: ΔE ≤ 0 exactly
        J = run.J_step
        if -settings.side * (J[0] @ v) <= 0.0:
            return False
        scale += settings.restitution
    v_stop, impulse = impulse_projection(M_inv, J, run.J_step, v, IMPULSE_DAMPING)
    if scale == 1.0:
        assign(v, v_stop)
    else:
        for i in range(v.shape[0]):
            v[i] += scale * (v_stop[i] - v[i])
    _log_impulse(run, k, scale * impulse)
    return True


@njit(cache=True)
def _needs_correction(run: Any, phi: np.ndarray, J: np.ndarray) -> int:
    """What the state the step reached needs: :data:`NEEDS_POSITION_CORRECTION` where q left
    the constraint (a one-sided contact: went inside the surface), :data:`NEEDS_REFRESH` where
    only the normal velocity did (one-sided: the tool on the surface moves into it), else 0."""
    settings, v = run.settings, run.v
    position_tolerance = settings.position_tolerance
    velocity_tolerance = settings.velocity_tolerance
    if settings.one_sided:
        side = settings.side
        penetration, rate = -side * phi[0], -side * (J[0] @ v)
        if penetration > position_tolerance:
            return NEEDS_POSITION_CORRECTION
        if penetration > -position_tolerance and rate > velocity_tolerance:
            return NEEDS_REFRESH
        return 0
    phi2 = 0.0
    for i in range(phi.shape[0]):
        phi2 += phi[i] * phi[i]
    normal = J @ v
    normal2 = 0.0
    for i in range(normal.shape[0]):
        normal2 += normal[i] * normal[i]
    if phi2 > position_tolerance * position_tolerance:
        return NEEDS_POSITION_CORRECTION
    if normal2 > velocity_tolerance * velocity_tolerance:
        return NEEDS_REFRESH
    return 0


@njit(cache=True)
def settle(run: Any, k: int, check: bool, controller: bool) -> int:
    """Take Pinocchio's passes at the state the last step reached (step k − 1; k = 0 for the
    initial state) and make it the state step k starts from (see the module docstring).

    With ``controller``, the controller's own model instead (where it is not the plant's), at
    the measured state, after :func:`measure_joints` and Pinocchio's passes there; nothing is
    corrected. One function for both models, so the controller's compiles with the step's
    first run and not as a function of its own."""
    if controller:  # apart from the plant's below: merged, the paper arm's step measured slower
        own = _borrowed(run.controller_model)
        views = _borrowed(run.controller_views)
        _evaluate_model(own, _borrowed(run.v_measured), views, run.addresses)
        return _update_basis(own)
    model = _borrowed(run.plant_model)
    _evaluate_model(model, _borrowed(run.v), _borrowed(run.plant_views), run.addresses)
    settings = run.settings
    if check and settings.correct:
        needs = _needs_correction(run, model.phi, model.J)
        first = needs == NEEDS_POSITION_CORRECTION
        if first:
            # its first Newton step; runtime bools, not the literals True (numba would compile
            # a second correction_step for Literal[bool] beside the one Python calls)
            correction_step(run, k, first, first)
            return needs
        if needs == NEEDS_REFRESH and _stop_normal_velocity(run, k, model.M_inv, model.J):
            return needs
    return _update_basis(model)


@njit(cache=True)
def correction_step(run: Any, k: int, start: bool, may_step: bool) -> int:
    r"""One iteration of the post-step correction of :meth:`Constraint.correct_state`.

    With Φ, J_Φ at the current q (those of :func:`settle` at ``start``, else from Pinocchio's
    kinematics pass there, :func:`robots.robot.frame_kinematics`): where max |Φ| is within the
    tolerance, the velocity is projected
    by the impulse along the step's normals (with the M⁻¹ of the state the step reached) and
    Λ/dt is added to row k − 1's λ; otherwise a Newton step
    q ← q ⊕ (−J⁺Φ) (minimum-norm, or in the dependent coordinates only) where ``may_step``.
    """
    model, settings = _borrowed(run.plant_model), run.settings
    q, v = run.q, run.v
    nv = v.shape[0]
    if start:
        phi, J = model.phi.copy(), model.J.copy()
    else:
        zeros = np.zeros(6)
        placement, J6 = frame_kinematics(_borrowed(run.plant_views))
        phi, J, _, _, _, _, _ = _geometry_terms(
            run.addresses[GEOMETRY], model.geometry, placement, J6, zeros, zeros, np.zeros(nv)
        )
    if np.abs(phi).max() <= settings.position_tolerance:
        if not settings.one_sided:  # a one-sided contact's impact follows at the corrected q
            _stop_normal_velocity(run, k, model.M_inv, J)
        return CORRECTED
    if not may_step:
        return OUT_OF_STEPS
    step = np.zeros(nv)
    if run.hold_independent:
        b = model.layout.dependent
        Jb = np.empty((J.shape[0], b.shape[0]))
        for column in range(b.shape[0]):
            assign(Jb[:, column], J[:, b[column]])
        dependent_step = damped_minimum_norm(Jb, phi, MINIMUM_NORM_DAMPING)
        for column in range(b.shape[0]):
            step[b[column]] = -dependent_step[column]
    else:
        step = -damped_minimum_norm(J, phi, MINIMUM_NORM_DAMPING)
    assign(q, integrate_configuration(run.joints, q, step))
    return STEPPED


@njit(cache=True)
def impact_after_projection(run: Any, k: int) -> None:
    """A one-sided contact's impact after its position correction: the model at the corrected
    q (Pinocchio's passes there), then the impulse in that state's kinetic-energy metric
    (:func:`_stop_normal_velocity`), so that ΔE ≤ 0 holds exactly."""
    model = _borrowed(run.plant_model)
    _evaluate_model(model, _borrowed(run.v), _borrowed(run.plant_views), run.addresses)
    _stop_normal_velocity(run, k, model.M_inv, model.J)


@njit(cache=True)
def measure_joints(run: Any, encoders: Any) -> None:
    """The encoders' reading of the state (q_measured, v_measured) at a control instant
    (:func:`hybridctl.hooks.encoder_reading`). Compiled once per encoders' record type."""
    encoder_reading(
        _borrowed(encoders.record), run.joints, run.q, run.v, run.q_measured, run.v_measured
    )


@njit(cache=True)
def sense(run: Any, sensor: Any, k: int) -> None:
    """The sensor's side of step k from the settled state: it takes what it samples of the
    last step (:func:`hybridctl.hooks.sensor_reading`) into the run's measurement. Compiled
    once per sensor's record type, whatever the law and the plant."""
    log = _borrowed(run.log)
    measured = _borrowed(run.measured)
    previous = np.zeros(measured.shape[0]) if k == 0 else log.lam[k - 1]
    inputs = SensorInputs(
        k,
        run.settings.dt,
        previous,
        log.contact_force[max(k - 1, 0)],
        _borrowed(run.normals_step),
        _borrowed(run.plant_views),
    )
    assign(measured, sensor_reading(_borrowed(sensor.record), inputs))


LAW_ENTRY_RESULT: Any = types.Tuple((*LAW_RESULT, types.Array(types.float64, 1, "C")))
"""What :func:`law_entry` returns: the law's τ₀, T and finite flag, and its learned output."""


@njit(cache=True)
def law_entry(controller: Any, inputs: Any) -> Any:
    """A law's side of a control instant, for its form ``controller``: its kernel (through its
    address, :func:`hybridctl.hooks.call_law`) and its learned output
    (:func:`hybridctl.hooks.learned_output`). Compiled once per law (a few lines: the kernel is
    compiled on its own); :func:`command` calls it through its address with the form erased,
    so that it compiles once for every law."""
    memory = _borrowed(controller.memory)
    law = _borrowed(controller.law)
    tau0, T, finite = call_law(controller.kernel[0], law, memory, inputs)
    return tau0, T, finite, learned_output(memory)


def _call_law_entry(typingctx: Any, address: Any, form: Any, inputs: Any) -> Any:
    check_inputs(inputs, LAW_INPUTS, "a law's inputs")
    erased = (types.voidptr, LAW_INPUTS)  # a StructRef's argument is its meminfo pointer
    call = call_through_address(LAW_ENTRY_RESULT, "a law's entry", erased)
    return LAW_ENTRY_RESULT(address, form, inputs), call


_call_entry: Any = intrinsic(_call_law_entry)


@njit(cache=True)
def command(run: Any, k: int) -> int:
    """The controller's side of step k from the settled state, after :func:`sense`: at a
    control instant the law (:func:`law_entry`, through its address) and the held command;
    the law's learned output into the log's row k. Returns 0 or :data:`LAW_NOT_FINITE`.
    Compiled once for every law, plant and sensor."""
    settings = run.settings
    log, reference = _borrowed(run.log), _borrowed(run.reference)
    held = _borrowed(run.held)
    learned = log.learned
    if k % settings.control_period == 0:
        measured = _borrowed(run.measured)
        shared = run.shared_model
        control = _borrowed(run.plant_model) if shared else _borrowed(run.controller_model)
        inputs = LawInputs(
            k * settings.dt,
            _borrowed(run.q) if shared else _borrowed(run.q_measured),
            _borrowed(run.v) if shared else _borrowed(run.v_measured),
            measured,
            _terms(control),
            _reference_row(reference, k),
        )
        addresses = run.addresses
        tau0, T, finite, output = _call_entry(addresses[LAW_ENTRY], addresses[LAW_FORM], inputs)
        if not finite:
            return LAW_NOT_FINITE
        for i in range(learned.shape[1]):
            learned[k, i] = output[i]
        if not (settings.ideal_sensor and settings.joint_solve):  # T λ_meas folded in, held
            tau0 = tau0 + mv(T, measured)
            T = np.zeros_like(T)
        if settings.delay:
            assign(held.tau, held.pending_tau)
            assign(held.T, held.pending_T)
            assign(held.pending_tau, tau0)
            assign(held.pending_T, T)
        else:
            assign(held.tau, tau0)
            assign(held.T, T)
    else:  # the law's output of its last instant
        for i in range(learned.shape[1]):
            learned[k, i] = learned[k - 1, i]
    return 0


@njit(cache=True, inline="always")
def log_state_row(
    log: SimulationLog,
    reference: ReferenceTable,
    k: int,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    disturbance: np.ndarray,
    model: ModelState,
) -> None:
    """The part of the log's row k known before the plant's forces: the state, the torque
    applied, d(t_k), Φ, σ_min and the rank-loss flag, the reference; no impulse yet."""
    assign(log.q[k], q)
    assign(log.v[k], v)
    assign(log.tau[k], tau)
    assign(log.disturbance[k], disturbance)
    assign(log.phi[k], model.phi)
    log.sigma_min[k] = model.status[0]
    log.rank_deficient[k] = model.status[1] > 0.5
    assign(log.q_d[k], reference.q[k])
    assign(log.v_d[k], reference.v[k])
    assign(log.lam_d[k], reference.lam[k])
    log.impulse[k] = 0.0


@njit(cache=True)
def respond(run: Any, plant: Any, k: int, last: bool) -> int:
    """The plant's side of step k, after :func:`command`: the actuators, the friction, the
    disturbance and the plant's dynamics (:func:`hybridctl.hooks.call_plant`); the log's
    row k; the semi-implicit Euler step v⁺ = v + dt q̈, q⁺ = q ⊕ dt v⁺; the divergence check.
    Returns 0 or :data:`DIVERGED`; with ``last`` the step is only evaluated and logged.
    Compiled once per (plant, friction, actuators) record types, whatever the law."""
    settings = run.settings
    dt = settings.dt
    log, reference = _borrowed(run.log), _borrowed(run.reference)
    plant_model = _borrowed(run.plant_model)
    m = plant_model.phi.shape[0]
    held, measured = _borrowed(run.held), _borrowed(run.measured)
    q, v = _borrowed(run.q), _borrowed(run.v)
    rank_deficient = plant_model.status[1] > 0.5
    command = (
        actuator_torque(_borrowed(plant.actuators), held.tau) if settings.actuators else held.tau
    )
    friction = friction_torque(_borrowed(plant.friction), v)
    disturbance = run.disturbance[k]
    a, lam, tau, tangential, contact = call_plant(
        plant.kernel[0],
        _borrowed(plant.dynamics),
        PlantInputs(
            _terms(plant_model),
            v,
            command,
            held.T,
            measured,
            settings.ideal_sensor,
            friction,
            disturbance,
        ),
    )
    normals = plant_model.normals
    for j in range(3):
        force = tangential[j]
        for i in range(m):
            force -= normals[i, j] * lam[i]
        log.contact_force[k, j] = force
    log.in_contact[k] = contact
    log_state_row(log, reference, k, q, v, tau, disturbance, plant_model)
    assign(log.lam[k], lam)
    assign(log.friction[k], friction)
    assign(log.lam_measured[k], lam if settings.ideal_sensor else measured)
    if last:
        return 0
    nv = v.shape[0]
    v_next = np.empty(nv)
    dq = np.empty(nv)
    for i in range(nv):
        v_next[i] = v[i] + dt * a[i]
        dq[i] = dt * v_next[i]
    q_next = integrate_configuration(run.joints, q, dq)
    assign(run.lam, lam)
    assign(run.v_next, v_next)
    velocity_limit, force_limit = settings.velocity_limit, settings.force_limit
    if is_runaway(q_next, v_next, lam, rank_deficient, velocity_limit, force_limit):
        return DIVERGED
    assign(run.J_step, plant_model.J)
    assign(run.normals_step, normals)
    assign(q, q_next)
    assign(v, v_next)
    return 0


def _call_settle(
    typingctx: Any, address: Any, run: Any, k: Any, check: Any, controller: Any
) -> Any:
    arguments = (run, types.int64, types.boolean, types.boolean)
    return types.int64(address, *arguments), call_through_address(types.int64, "settle", arguments)


def _call_sense(typingctx: Any, address: Any, run: Any, sensor: Any, k: Any) -> Any:
    call = call_through_address(types.none, "sense", (run, types.voidptr, types.int64))
    return types.none(address, run, types.intp, types.int64), call


def _call_command(typingctx: Any, address: Any, run: Any, k: Any) -> Any:
    call = call_through_address(types.int64, "command", (run, types.int64))
    return types.int64(address, run, types.int64), call


def _call_respond(typingctx: Any, address: Any, run: Any, plant: Any, k: Any, last: Any) -> Any:
    call = call_through_address(
        types.int64, "respond", (run, types.voidptr, types.int64, types.boolean)
    )
    return types.int64(address, run, types.intp, types.int64, types.boolean), call


_settle_at: Any = intrinsic(_call_settle)
_sense_at: Any = intrinsic(_call_sense)
_command_at: Any = intrinsic(_call_command)
_respond_at: Any = intrinsic(_call_respond)

SETTLED_ONLY = 64
"""Status of :func:`advance`: it took :func:`settle` alone, whose status is in the low bits;
Python finishes the step (a correction, an event of the basis)."""


@njit(cache=True)
def advance(run: Any, k: int, last: bool) -> int:
    """Step k in one call from Python where nothing asks for Python between its parts:
    :func:`settle`, then :func:`sense`, :func:`command` and :func:`respond`, each through its
    address (compiled on its own, for the run's forms: :func:`part_links`), so that this
    compiles once for every law, plant and sensor. Returns the status of :func:`command` or
    :func:`respond`, or settle's with :data:`SETTLED_ONLY` where settle asked for a
    correction or reported an event."""
    addresses = run.addresses
    status = _settle_at(addresses[SETTLE], run, k, k > 0, False)
    if status:
        return status | SETTLED_ONLY
    _sense_at(addresses[SENSE], run, addresses[SENSOR_FORM], k)
    if _command_at(addresses[COMMAND], run, k):
        return LAW_NOT_FINITE
    return _respond_at(addresses[RESPOND], run, addresses[PLANT_FORM], k, last)  # type: ignore[no-any-return]


@njit(cache=True)
def _make_run(*fields: Any) -> Run:
    """The :class:`Run` of these fields, built in compiled code so that its construction is
    cached on disk like the kernels (the proxy's own constructor is compiled anew in every
    process)."""
    return Run(*fields)


def model_state(
    geometry: ConstraintGeometry, layout: TangentLayout, memory: TangentMemory, nv: int
) -> ModelState:
    """An empty :class:`ModelState` for a constraint of m = ``geometry.m`` rows (its terms'
    arrays those of :func:`~hybridctl.step_inputs.empty_model_terms`)."""
    terms = empty_model_terms(nv, geometry.m, layout.independent.shape[0])
    return ModelState(
        geometry,
        layout,
        memory,
        terms.M,
        terms.M_inv,
        terms.bias,
        terms.phi,
        terms.J,
        terms.Jdot_v,
        terms.L,
        np.zeros(2),
        terms.point,
        terms.point_jacobian,
        terms.point_bias,
        terms.normals,
        terms.phi_t,
        terms.surface_velocity,
    )


@njit(cache=True)
def _make_controller_form(law: Any, memory: Any, kernel: np.ndarray) -> ControllerForm:
    """The :class:`ControllerForm` of a law, its memory and its kernel's address slot (cached
    like :func:`_make_run`)."""
    return ControllerForm(law, memory, kernel)


@njit(cache=True)
def _make_plant_form(dynamics: Any, friction: Any, actuators: Any, kernel: np.ndarray) -> PlantForm:
    """The :class:`PlantForm` of a plant's, its friction's and its actuators' records and its
    kernel's address slot (cached like :func:`_make_run`)."""
    return PlantForm(dynamics, friction, actuators, kernel)


@njit(cache=True)
def _make_component_form(record: Any) -> ComponentForm:
    """The :class:`ComponentForm` of a sensor's or the encoders' record (cached like
    :func:`_make_run`)."""
    return ComponentForm(record)


def controller_form(law: Any, memory: Any, addresses: np.ndarray) -> tuple[Any, tuple[Any, ...]]:
    """A controller's compiled form (the records are shared, not copied: the memory is updated
    in place), its address into the run's :attr:`RunFields.addresses`, and the links that write
    its kernel's address into the form and its entry's (:func:`law_entry`) into ``addresses``
    (:class:`~hybridctl.address_calls.KernelLink`)."""
    slot = np.zeros(1, np.int64)
    library = from_the_library(law, memory)
    make = _make_controller_form if library else _make_controller_form_outside
    form = make(law, memory, slot)
    addresses[LAW_FORM] = form_address(form)
    entry = law_entry if library else law_entry_outside
    arguments = (typeof(form), LAW_INPUTS)
    entry_link = KernelLink(entry, arguments, LAW_ENTRY_RESULT, addresses, LAW_ENTRY)
    return form, (law_link(law, memory, slot), entry_link)


def plant_form(dynamics: Any, friction: Any, actuators: Any) -> tuple[PlantForm, KernelLink]:
    """A plant's compiled form for :func:`respond`: its dynamics', joint friction's and
    actuators' records (shared, not copied: the actuators' state is updated in place), and
    the link that writes its kernel's address into it. (MuJoCo's plant, which :func:`respond`
    does not step, has its own: :func:`hybridctl.simulation.mujoco_compiled_step.plant_form`.)

    Raises:
        KeyError: the plant's record has no kernel (the message names the decorator).
    """
    slot = np.zeros(1, np.int64)
    library = from_the_library(dynamics, friction, actuators)
    make = _make_plant_form if library else _make_plant_form_outside
    form = make(dynamics, friction, actuators, slot)
    return form, plant_link(dynamics, slot)


def component_form(record: Any) -> ComponentForm:
    """A sensor's compiled form for :func:`sense`, or the encoders' for :func:`measure_joints`
    (the record is shared, not copied: its state is updated in place)."""
    if not from_the_library(record):
        return _make_component_form_outside(record)
    return _make_component_form(record)


_LIBRARY_PACKAGES = ("robots", "constraints", "hybridctl")


def from_the_library(*records: Any) -> bool:
    """Whether every record type here, and every record type in their fields, is defined in the
    library's packages.

    Only these compile into the disk cache. Every process shares one index per compiled
    function, and reading that index rebuilds every type it holds, so an entry for a record of
    a user's script would break every later run that cannot import that script. A law or plant
    of one's own therefore compiles the step's parts that take it (:func:`command_outside`,
    :func:`respond_outside`, :func:`sense_outside`, :func:`measure_joints_outside`) in its own
    process, at every run."""
    for record in records:
        if isinstance(record, tuple) and hasattr(type(record), "_fields"):
            if type(record).__module__.split(".")[0] not in _LIBRARY_PACKAGES:
                return False
            if not from_the_library(*record):
                return False
    return True


def run_jobs(fields: RunFields) -> list[tuple[Any, tuple[Any, ...]]]:
    """(function, numba types) of what takes nothing but a run, for a run of these fields,
    but ``settle``: the constraint's geometry (one type for every constraint), the run's
    constructor (:func:`new_run`), :func:`command` and :func:`advance`
    (:func:`~hybridctl.simulation.compile_ahead.compile_shared`)."""
    field_types = tuple(typeof(field) for field in fields)
    run = RunType(list(zip(RunFields._fields, field_types, strict=True)))
    return [
        (geometry_terms, GEOMETRY_ARGUMENTS),
        (_make_run, (types.BaseTuple.from_types(field_types),)),  # its *fields, one tuple
        (command, (run, types.int64)),
        (advance, (run, types.int64, types.boolean)),
    ]


def _meminfo_pointer(typingctx: Any, meminfo: Any) -> Any:
    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.ptrtoint(args[0], cgutils.intp_t)

    return types.intp(meminfo), codegen


_pointer_of: Any = intrinsic(_meminfo_pointer)
_MEMINFO = types.MemInfoPointer(types.voidptr)


@njit(cache=True)
def _meminfo_address(meminfo: Any) -> int:
    """The address of a meminfo (a StructRef's handle as an argument; borrowed)."""
    return _pointer_of(meminfo)  # type: ignore[no-any-return]


def form_address(form: Any) -> int:
    """The address of a form's meminfo, which a call through an address passes for it (one
    compiled function for every form: the proxy's meminfo, not the form's type)."""
    address = _meminfo_address.compile((_MEMINFO,))
    return int(address(form._meminfo))


def part_links(
    run: Run, addresses: np.ndarray, parts: tuple[Any, Any, Any, Any], sensor: Any, plant: Any
) -> tuple[KernelLink, ...]:
    """The links that write into ``addresses`` (the run's :attr:`RunFields.addresses`) what
    :func:`advance` calls: ``parts`` (the dispatchers of settle, sense, command and respond:
    the library's or the ``_outside`` ones) compiled for ``run`` and these forms; and the
    forms' own addresses, now."""
    addresses[SENSOR_FORM], addresses[PLANT_FORM] = form_address(sensor), form_address(plant)
    run_type = typeof(run)
    settle_part, sense_part, command_part, respond_part = parts
    return (
        KernelLink(
            settle_part, (run_type, types.int64, types.boolean, types.boolean), types.int64,
            addresses, SETTLE,
        ),
        KernelLink(
            sense_part, (run_type, typeof(sensor), types.int64), types.none, addresses, SENSE
        ),
        KernelLink(command_part, (run_type, types.int64), types.int64, addresses, COMMAND),
        KernelLink(
            respond_part, (run_type, typeof(plant), types.int64, types.boolean), types.int64,
            addresses, RESPOND,
        ),
    )  # fmt: skip


def new_run(fields: RunFields) -> Run:
    """The :class:`Run` of these fields, built by cached compiled code. The arrays are shared,
    not copied: q, v, ``J_step``, ``lam``, ``v_next`` and the records' state are updated in
    place by the steps."""
    return _make_run(*fields)


law_entry_outside = njit(law_entry.py_func)
""":func:`law_entry` for a law whose records are not the library's (:func:`from_the_library`):
compiled in the process, never written to the disk cache."""
respond_outside = njit(respond.py_func)
""":func:`respond` for such a plant."""
sense_outside = njit(sense.py_func)
""":func:`sense` for such a sensor."""
measure_joints_outside = njit(measure_joints.py_func)
""":func:`measure_joints` for such encoders."""
_make_controller_form_outside = njit(_make_controller_form.py_func)
_make_plant_form_outside = njit(_make_plant_form.py_func)
_make_component_form_outside = njit(_make_component_form.py_func)
