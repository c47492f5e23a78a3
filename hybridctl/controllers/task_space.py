r"""The task-space layer of the hybrid and force-tracking laws: the tool point's reference and
inverse dynamics.

**Reference.** A task-space law tracks the constrained point x(q). From the reference's full
configuration q_d, velocity v_d and reduced acceleration q̈_a,d
(:class:`~hybridctl.references.ReferenceTable`) :func:`task_space_reference` computes,
exactly and sample by sample,

.. math::

    x_d = x(q_d), \qquad \dot x_d = J_x(q_d)\, v_d, \qquad
    \ddot x_d = J_x(q_d)\, a_d + \dot J_x(q_d, v_d)\, v_d, \qquad a_d = L(q_d)\, \ddot q_{a,d} + p,

with a_d the full acceleration on the constraint manifold (p the particular solution of
J_Φ p = −J̇_Φ v_d, :func:`constraints.kernels.particular_solution`; L follows the branch along
the samples as the run's tangent basis does, from a history of its own). Pinocchio is called once
per sample (:meth:`robots.Robot.evaluate_point`); the arithmetic runs compiled over the grid.

**Inverse dynamics** (:func:`task_space_torque`). For a commanded point acceleration ẍ_cmd (3,)
and constraint force λ_cmd (m,), with the model's M, C v + G, J_x, J̇_x v and J_Φ at the
measured state,

.. math::

    τ = M \big(J_x^{+}(\ddot x_{cmd} − \dot J_x v) + (I − J_x^{+} J_x)\, a_0\big) + C v + G
        + J_Φ^T λ_{cmd}, \qquad
    a_0 = −ω_0^2 (q ⊖ q_d) − 2 ω_0 (v − v_d),

with the damped pseudo-inverse :math:`J_x^{+} = J_x^T (J_x J_x^T + μ^2 I)^{-1}` (the paper's arm
is planar: its J_x has a zero row) and a null-space posture PD a_0 toward the reference's q_d
(redundant arms, nv > 3). On a rigid contact the plant's λ then answers λ_cmd one for one,
λ = λ_cmd + W⁻¹(N ẍ_cmd + c) with W = J_Φ M⁻¹ J_Φᵀ, N the surface gradients (m, 3) and
c = J̇_Φ v − N J̇_x v the surfaces' curvature term (:func:`normal_curvature`): a law that keeps
N ẍ_cmd = −c commands the force exactly.

**Rows that are not the point's surfaces** (an orientation held with them, a
:class:`~constraints.combined.CombinedConstraint`: a pad held flat is the point on the table and
two rows on its axis). The task is then y = (x, Φ_h) ∈ R^(3 + h), the point and the h held rows,
with J_y = [J_x; J_h], J̇_y v = (J̇_x v, J̇_h v), y_d = (x_d, 0), ẏ_d = (ẋ_d, 0), ÿ_d = (ẍ_d, 0)
(the reference lies on the constraint, so Φ_h(q_d) = 0 and its rates vanish), and the rows'
"normals" are N_y = [[N, 0], [0, I_h]] (m, 3 + h), so that J_Φ = N_y J_y exactly and
c = J̇_Φ v − N_y J̇_y v is (c_surfaces, 0) (:func:`task_rows`). Every law is written on y: S_f =
N_y⁺ N_y is I on the held rows (they are force-controlled: their λ_d, zero torque by default,
commanded through J_Φᵀ λ_cmd and the force loop), S_p = I − S_f leaves the point's tangent
directions, and the inverse dynamics with J_y⁺ commands J_h q̈ = ÿ_h,cmd − J̇_h v, the held rows'
own acceleration, so that on a rigid contact λ = λ_cmd + W⁻¹(N_y ÿ_cmd + c) holds for the held
rows as for the surfaces. J_y mixes metres and radians: only the pseudo-inverse's damping μ
depends on the rows' scale (the minimum-norm solution of J_y q̈ = b does not). With no held rows
(a :class:`~constraints.SurfaceConstraint`) y = x and the arithmetic is the surfaces' alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints import InvalidConstraint, SurfaceConstraint, tool_point
from constraints.kernels import (
    PointSurfaces,
    TangentMemory,
    particular_solution,
    surface_terms,
    tangent_basis,
)
from constraints.linalg import assign, mv, solve
from hybridctl.controllers.base import CompiledController
from hybridctl.controllers.force_channel import (
    ForceChannelGains,
    ForceChannelLaw,
    ForceChannelMemory,
    position_force_correction,
)
from hybridctl.controllers.force_loop import ForceLoopGains
from hybridctl.controllers.gains import StepLimit, _gain, _resolved
from hybridctl.controllers.sizing import SizedForRun, size_gains
from hybridctl.exceptions import InvalidParameterError
from hybridctl.references import ReferenceSample, ReferenceTable
from hybridctl.step_inputs import LawInputs
from robots.robot import point_kinematics

__all__ = [
    "RIGID_CONTACT",
    "TaskSpaceController",
    "TaskSpaceGains",
    "TaskSpaceLaw",
    "constraint_mobility",
    "normal_curvature",
    "normal_frame",
    "task_rows",
    "task_space_reference",
    "task_space_result",
    "task_space_torque",
]


# ------------------------------------------------------------------------------ the reference
@njit(cache=True)
def _reference_rows(
    placements: np.ndarray,
    J6: np.ndarray,
    accelerations: np.ndarray,
    velocities: np.ndarray,
    geometry: PointSurfaces,
    v: np.ndarray,
    a_a: np.ndarray,
    layout: Any,
    memory: TangentMemory,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x_d, ẋ_d, ẍ_d (N, 3) from the frame's terms per sample (the module docstring)."""
    n = v.shape[0]
    x = np.empty((n, 3))
    xdot = np.empty((n, 3))
    xddot = np.empty((n, 3))
    offset, has_offset, kinds, params = (
        geometry.offset,
        geometry.has_offset,
        geometry.kinds,
        geometry.params,
    )
    for k in range(n):
        point, Jx, bias = point_kinematics(
            placements[k], J6[k], accelerations[k], velocities[k], offset, has_offset
        )
        _, J, Jdot_v = surface_terms(kinds, params, point, Jx, bias, v[k])
        L, _, rank_deficient, _ = tangent_basis(layout, memory, J)
        a = mv(L, a_a[k]) + particular_solution(J, -Jdot_v, layout.dependent, rank_deficient)
        assign(x[k], point)
        assign(xdot[k], mv(Jx, v[k]))
        assign(xddot[k], mv(Jx, a) + bias)
    return x, xdot, xddot


def task_space_reference(
    constraint: Any,
    table: ReferenceTable,
    memory: TangentMemory | None = None,
    times: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x_d, ẋ_d, ẍ_d (N, 3) [m, m/s, m/s²] of the constrained point along a reference table
    (the module docstring), in the table's (time) order.

    Args:
        constraint: the controller's model, a :class:`~constraints.SurfaceConstraint` of any
            surfaces (compiled ones through their kernels, the others through the object API).
        table: the reference on a grid (its ``q``, ``v`` and ``a_a`` columns).
        memory: the branch history of L along the samples, updated in place (a fresh one when
            None: the first sample at rank loss takes the branch hint).
        times: the samples' times t_k (N,) [s], at which a constraint that moves is evaluated
            (its J̇_Φ v holds the time terms); unused for one that does not.

    Raises:
        InvalidParameterError: a table without full configurations (NaN in ``q`` or ``v``).
    """
    q = np.ascontiguousarray(table.q, dtype=float)
    v = np.ascontiguousarray(table.v, dtype=float)
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        raise InvalidParameterError(
            "a task-space law needs the reference's full configuration q_d and velocity v_d "
            "(give the reference its constraint, e.g. IndependentTrajectory(..., constraint=...))"
        )
    robot = constraint.robot
    geometry = constraint.compiled_geometry() if isinstance(constraint, SurfaceConstraint) else None
    tangent = constraint.tangent
    if len(q):
        tangent.prepare(constraint.jacobian(q[0]))
    layout = tangent.layout()
    if memory is None:
        memory = TangentMemory(np.zeros_like(layout.template), np.zeros(2, dtype=np.int64))
    a_a = np.ascontiguousarray(table.a_a, dtype=float)
    if geometry is None:  # surfaces evaluated in Python (ImplicitSurface, expressions, parts)
        return _object_reference_rows(constraint, q, v, a_a, layout, memory, times)
    n, nv = v.shape
    placements = np.empty((n, 4, 4))
    J6 = np.empty((n, 6, nv))
    accelerations = np.empty((n, 6))
    velocities = np.empty((n, 6))
    evaluate, frame_id = robot.evaluate_point, geometry.frame_id
    for k in range(n):
        raw = evaluate(q[k], v[k], frame_id)
        placements[k], J6[k], accelerations[k], velocities[k] = raw[3:7]
    return _reference_rows(  # type: ignore[no-any-return]
        placements,
        J6,
        accelerations,
        velocities,
        geometry,
        v,
        a_a,
        layout,
        memory,
    )


def _object_reference_rows(
    constraint: Any,
    q: np.ndarray,
    v: np.ndarray,
    a_a: np.ndarray,
    layout: Any,
    memory: TangentMemory,
    times: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_reference_rows` for surfaces evaluated in Python: the point's x, J_x, J̇_x v and
    Φ's J_Φ, J̇_Φ v from the constraint's object API (:meth:`~constraints.Constraint.terms`, a
    moving constraint's at each sample's time), the tangent basis and the particular solution
    from the same kernels.

    Raises:
        InvalidParameterError: a constraint that moves, without the samples' times.
    """
    moving = bool(getattr(constraint, "time_dependent", False))
    if moving and times is None:
        raise InvalidParameterError(
            "a task-space reference on a moving surface needs the samples' times (its "
            "acceleration holds the surface's time terms): pass times"
        )
    n = v.shape[0]
    x, xdot, xddot = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    before = getattr(constraint, "time", 0.0)
    for k in range(n):
        if moving:
            constraint.set_time(float(times[k]))  # type: ignore[index]
        terms = constraint.terms(q[k], v[k])
        L, _, rank_deficient, _ = tangent_basis(layout, memory, terms.J)
        a = L @ a_a[k] + particular_solution(
            terms.J, -terms.Jdot_v, layout.dependent, rank_deficient
        )
        x[k] = terms.x
        xdot[k] = terms.point_jacobian @ v[k]
        xddot[k] = terms.point_jacobian @ a + terms.point_bias
    constraint.set_time(before)  # the time it was evaluated at before
    constraint.forget_terms()
    return x, xdot, xddot


# ------------------------------------------------------------------------- inverse dynamics
class TaskSpaceLaw(NamedTuple):
    """What the inverse dynamics reads besides the inputs: the joint layout (for q ⊖ q_d), the
    posture gains and the pseudo-inverse's damping."""

    kinds: np.ndarray
    """Per joint (int64): 0 one coordinate, 1 a continuous joint's (cos, sin) pair."""
    q_start: np.ndarray
    """Each joint's first index in q (int64)."""
    v_start: np.ndarray
    """Each joint's index in v (int64)."""
    posture_omega: float
    """ω_0 of the null-space posture PD [1/s]."""
    damping: float
    """μ of the damped pseudo-inverse [m]."""
    held: np.ndarray
    """The rows of Φ that are not the point's surfaces (int64, h of them; none for a
    :class:`~constraints.SurfaceConstraint`): held as task rows (the module docstring)."""
    held_servo: float
    """The share of the position servo on the held rows' angles [-] (:class:`TaskSpaceGains`)."""


class TaskRows(NamedTuple):
    """The task y = (x, Φ_h) of :func:`task_rows` at one instant."""

    y: np.ndarray
    """(x, Φ_h) (3 + h,) [m, rad]."""
    J: np.ndarray
    """J_y = [J_x; J_h] (3 + h, nv)."""
    bias: np.ndarray
    """J̇_y v = (J̇_x v, J̇_h v) (3 + h,)."""
    normals: np.ndarray
    """N_y (m, 3 + h): ∇φ on the point's rows, a unit entry on each held row."""
    y_d: np.ndarray
    """(x_d, 0) (3 + h,)."""
    ydot_d: np.ndarray
    """(ẋ_d, 0) (3 + h,)."""
    yddot_d: np.ndarray
    """(ẍ_d, 0) (3 + h,)."""


@njit(cache=True, inline="always")
def task_rows(task: TaskSpaceLaw, inputs: Any) -> TaskRows:
    """The task y = (x, Φ_h) and its terms (:class:`TaskRows`, the module docstring); the
    model's point terms themselves where no row is held."""
    model, reference = inputs.model, inputs.reference
    h = task.held.shape[0]
    if h == 0:
        return TaskRows(
            model.point,
            model.point_jacobian,
            model.point_bias,
            model.normals,
            reference.x,
            reference.xdot,
            reference.xddot,
        )
    nv, m = model.J.shape[1], model.J.shape[0]
    k = 3 + h
    y, J, bias = np.zeros(k), np.zeros((k, nv)), np.zeros(k)
    normals = np.zeros((m, k))
    y_d, ydot_d, yddot_d = np.zeros(k), np.zeros(k), np.zeros(k)
    for i in range(3):
        y[i] = model.point[i]
        bias[i] = model.point_bias[i]
        y_d[i], ydot_d[i], yddot_d[i] = reference.x[i], reference.xdot[i], reference.xddot[i]
        for j in range(nv):
            J[i, j] = model.point_jacobian[i, j]
        for r in range(m):
            normals[r, i] = model.normals[r, i]
    for a in range(h):
        row = task.held[a]
        y[3 + a] = model.phi[row]
        bias[3 + a] = model.Jdot_v[row]
        for j in range(nv):
            J[3 + a, j] = model.J[row, j]
        for i in range(3):
            normals[row, i] = 0.0
        normals[row, 3 + a] = 1.0
    return TaskRows(y, J, bias, normals, y_d, ydot_d, yddot_d)


@njit(cache=True)
def _posture_acceleration(task: TaskSpaceLaw, inputs: Any) -> np.ndarray:
    """a_0 = −ω_0² (q ⊖ q_d) − 2 ω_0 (v − v_d) (nv,); a term whose reference is NaN is dropped."""
    q, v, q_d, v_d = inputs.q, inputs.v, inputs.reference.q, inputs.reference.v
    w = task.posture_omega
    a = np.zeros(v.shape[0])
    for joint in range(task.kinds.shape[0]):
        i, j = task.q_start[joint], task.v_start[joint]
        if task.kinds[joint] == 0:
            e = q[i] - q_d[i]
        else:
            c, s = q[i], q[i + 1]
            e = math.atan2(s * q_d[i] - c * q_d[i + 1], c * q_d[i] + s * q_d[i + 1])
        ev = v[j] - v_d[j]
        a[j] = (-w * w * e if np.isfinite(e) else 0.0) - (
            2.0 * w * ev if np.isfinite(ev) else 2.0 * w * v[j]
        )
    return a


@njit(cache=True, inline="always")
def task_space_torque(
    task: TaskSpaceLaw, inputs: Any, xddot_command: np.ndarray, lam_command: np.ndarray
) -> np.ndarray:
    """τ (nv,) [N·m] = M(J_x⁺(ẍ_cmd − J̇_x v) + (I − J_x⁺ J_x) a_0) + C v + G + J_Φᵀ λ_cmd (the
    module docstring); ``inputs`` is a :class:`~hybridctl.step_inputs.LawInputs`."""
    return task_rows_torque(
        task,
        inputs,
        inputs.model.point_jacobian,
        inputs.model.point_bias,
        xddot_command,
        lam_command,
    )


@njit(cache=True, inline="always")
def task_rows_torque(
    task: TaskSpaceLaw,
    inputs: Any,
    Jy: np.ndarray,
    bias: np.ndarray,
    yddot_command: np.ndarray,
    lam_command: np.ndarray,
) -> np.ndarray:
    """:func:`task_space_torque` on the task y (:func:`task_rows`): τ (nv,) [N·m] =
    M(J_y⁺(ÿ_cmd − J̇_y v) + (I − J_y⁺ J_y) a_0) + C v + G + J_Φᵀ λ_cmd, with J_y (k, nv) and
    J̇_y v (k,)."""
    Jx, M, J = Jy, inputs.model.M, inputs.model.J
    nv = Jx.shape[1]
    A = Jx @ Jx.T
    for i in range(Jx.shape[0]):
        A[i, i] += task.damping * task.damping
    pinv = solve(A, Jx).T  # J_y⁺ (nv, k): A symmetric
    a = mv(pinv, yddot_command - bias)
    a0 = _posture_acceleration(task, inputs)
    a += a0 - mv(pinv, mv(Jx, a0))
    tau = mv(M, a) + inputs.model.bias
    for i in range(nv):
        for j in range(J.shape[0]):
            tau[i] += J[j, i] * lam_command[j]
    return tau


@njit(cache=True, inline="always")
def task_space_result(tau: np.ndarray, inputs: Any) -> tuple[np.ndarray, np.ndarray, bool]:
    """A task-space law's return: τ (nv,) [N·m], T = 0 (nv, m) (no term in λ) and whether τ
    is finite."""
    T = np.zeros((tau.shape[0], inputs.lam.shape[0]))
    return tau, T, bool(np.isfinite(tau).all())


@njit(cache=True)
def normal_frame(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """N⁺ = Nᵀ(N Nᵀ)⁻¹ (3, m) and the force selection S_f = N⁺ N (3, 3) of the surface gradients
    N = ∇φ (m, 3) at the point (S_f = n̂ n̂ᵀ for one surface, n̂ = ∇φ/‖∇φ‖)."""
    pinv = solve(normals @ normals.T, normals).T
    return pinv, pinv @ normals


@njit(cache=True)
def normal_curvature(inputs: Any) -> np.ndarray:
    """c = J̇_Φ v − N J̇_x v (m,) [m/s² times ‖∇φ‖]: the constraint holds iff N ẍ + c = 0."""
    return inputs.model.Jdot_v - mv(inputs.model.normals, inputs.model.point_bias)


@njit(cache=True)
def task_curvature(inputs: Any, rows: TaskRows) -> np.ndarray:
    """c = J̇_Φ v − N_y J̇_y v (m,) (:func:`normal_curvature` on the task y; zero on the held
    rows): the constraint holds iff N_y ÿ + c = 0."""
    return inputs.model.Jdot_v - mv(rows.normals, rows.bias)


@njit(cache=True)
def constraint_mobility(M: np.ndarray, J: np.ndarray) -> np.ndarray:
    """W = J_Φ M⁻¹ J_Φᵀ (m, m): the constraint's mobility (the inverse of its apparent mass)."""
    return J @ solve(M, J.T)


@njit(cache=True, inline="always")
def force_reference_shift(
    force: ForceChannelLaw,
    memory: ForceChannelMemory,
    inputs: LawInputs,
    stiffness: float,
    normals: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The force channel of a law that moves its position reference
    (:func:`~hybridctl.controllers.force_channel.position_force_correction`): the shift
    x_F = −N⁺ W u / K_P (k,) [m, rad], λ_ref (m,) [N], N⁺ (k, m) and W = J_Φ M̂⁻¹ J_Φᵀ (m, m),
    with K_P = ``stiffness`` [1/s²] and N the task's rows' normals (m, k): ∇φ (k = 3), or N_y
    (:func:`task_rows`), which shifts a held row's target by −(W u)_h / K_P."""
    pinv, _ = normal_frame(normals)
    W = constraint_mobility(inputs.model.M, inputs.model.J)
    u, reference = position_force_correction(
        force,
        memory,
        inputs.lam,
        inputs.reference.lam,
        W,
        normals,
        stiffness,
        inputs.t,
    )
    return -(pinv @ (W @ u)) / stiffness, reference, pinv, W


# ------------------------------------------------------------------------------------ gains
@dataclass(frozen=True)
class TaskSpaceGains(ForceChannelGains, ForceLoopGains):
    """Gains of the task-space laws (``hybrid-rc``, ``parallel-cs``, ``impedance``).

    The inverse dynamics cancels the arm's inertia, so every gain is a rate or a ratio, the same
    on every arm. ω and K_I default to None: sized for the run's control period T_c and force-loop
    delay when it starts (:func:`hybridctl.controllers.sizing.size_for_run`): ω = min(60, 0.04/T_c)
    (40 1/s at 1 kHz; ω dt + ω² dt²/2 far inside the semi-implicit Euler bound 2) and
    K_I T_c = ¼ of the force loop's bound
    (:func:`~hybridctl.controllers.sizing.force_loop_integral_gain`).
    For a rigid contact read through the ideal sensor (the ``nominal`` world)
    ``force_loop_fraction = 0.5`` gives the fastest force loop (:data:`RIGID_CONTACT`).

    Attributes:
        omega: natural frequency ω of the position error [1/s] (None: sized): K_P = ω²,
            K_D = 2 ζ ω.
        zeta: its damping ratio ζ [-] (1).
        posture_omega: ω_0 of the null-space posture PD [1/s] (10).
        pinv_damping: μ of the damped pseudo-inverse of J_x [m] (1e-3).
        held_servo: hybrid-rc's servo of the held rows' angles (an orientation held with the
            surfaces), as a share of K_P and K_D [-]: 1 servoes them as the point, 0 leaves
            them to their torque's force channel alone (the ablation; the angle of a pad on a
            rocking contact then runs away). ``parallel-cs`` and ``impedance`` servo every task
            row through their position reference and do not read it.
        k_p_force, k_i_force, force_filter, integral_limit, force_loop_fraction: the force loop
            (:class:`~hybridctl.controllers.force_loop.ForceLoopGains`).
        preload, contact_threshold, damping_rate, approach_rate, approach_speed: the force
            channel (:class:`~hybridctl.controllers.force_channel.ForceChannelGains`).

    Raises:
        InvalidParameterError: a gain of the wrong type, not finite, or out of its range.
    """

    omega: float | None = field(default=None, metadata=_gain("1/s", positive=True, sized=True))
    zeta: float = field(default=1.0, metadata=_gain("-", positive=True))
    posture_omega: float = field(default=10.0, metadata=_gain("1/s"))
    pinv_damping: float = field(default=1e-3, metadata=_gain("m", positive=True))
    held_servo: float = field(default=1.0, metadata=_gain("-"))

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable gains."""
        return {name: np.asarray(value).tolist() for name, value in self.__dict__.items()}

    def step_limit(self, mass_matrix: np.ndarray, viscous: Any = 0.0) -> StepLimit:
        """The error dynamics ë + 2ζω ė + ω² e = 0 that the law imposes (the model cancels the
        inertia): rate 2ζω, stiffness ω² (the faster of the task and posture loops)."""
        _resolved(self, "omega")
        omega = max(float(self.omega), self.posture_omega)  # type: ignore[arg-type]
        zeta = max(self.zeta, 1.0)
        return StepLimit(
            2.0 * zeta * omega,
            omega * omega,
            f"the task-space gains ω = {self.omega:.4g} 1/s, ζ = {self.zeta:.3g}, "
            f"ω_0 = {self.posture_omega:.4g} 1/s",
        )

    def force_loop_gains(self) -> dict[str, tuple[Any, str]]:
        """The gain that closes the force loop proportionally through the measurement (the
        integral's bound depends on the control period: :meth:`ForceLoopGains.check`)."""
        return {"k_p_force": (self.k_p_force, "proportional")}


RIGID_CONTACT: dict[str, Any] = {"force_loop_fraction": 0.5}
"""A documented gain set for a rigid contact read through the ideal sensor (the ``nominal``
world), as a ``[controller]`` table or ``registry.controller(..., gains=RIGID_CONTACT)``: the
force integral sized at half its bound instead of a quarter (at a delay of one period, the
fastest decay: spectral radius 0.5 at K_P = 0.25). Its K_I is twice the default's; on a compliant
contact (the ``realistic`` world) that is beyond what the contact's lag allows."""


# ----------------------------------------------------------------------- the controller base
class TaskSpaceController(SizedForRun, CompiledController):
    """Base of the task-space laws: validation, the task-space reference, and the plumbing of a
    compiled law whose state is a :class:`~hybridctl.controllers.force_channel.ForceChannelMemory`.

    A subclass sets :attr:`name` and ``_law_type``: the NamedTuple type of its record, of
    fields (task, force, k_p, k_d) (:meth:`law_record`), which names its compiled function.

    Args:
        constraint: the controller's model: a :class:`~constraints.SurfaceConstraint` of any
            surfaces (the law reads the tool point and the normals ∇φ; their curvature term
            J̇_Φ v − N J̇_x v comes from the Hessians), or a
            :class:`~constraints.CombinedConstraint` of surfaces on one point and other rows
            (orientations: a pad held flat), which the law holds as task rows (the module
            docstring).
        reference: a reference with full configurations (q_d, v_d).
        gains: :class:`TaskSpaceGains` (the defaults when None).

    Raises:
        InvalidParameterError: a constraint without a point's surfaces (an orientation alone,
            a joint-space constraint, surfaces on two points), or an arm whose joints are not
            revolute, prismatic or continuous.
    """

    closes_force_loop = True
    task_space = True
    _command: Any = None
    _law_type: Any = None

    def __init__(self, constraint: Any, reference: Any, gains: TaskSpaceGains | None = None):
        self._held = _held_rows(self.name, constraint)
        layout = constraint.robot.joint_layout()
        if layout is None:
            raise InvalidParameterError(
                f"{self.name}: the arm {constraint.robot.name!r} has a joint that is neither "
                "one-coordinate nor continuous; the posture term cannot difference it"
            )
        self.constraint = constraint
        self.reference = reference
        given = TaskSpaceGains() if gains is None else gains
        if not isinstance(given, TaskSpaceGains):
            raise InvalidParameterError(
                f"{self.name} takes TaskSpaceGains; got {type(given).__name__}"
            )
        self._given_gains = given
        self.gains = size_gains(given, constraint, reference)
        self._sized_for: dict[str, Any] | None = None
        self._layout = layout
        loop = ForceLoopGains.of(self.gains).law(constraint.m)
        self._force, _ = self.gains.channel(loop, None, None, constraint.m)
        self._memory = ForceChannelMemory.zeros(constraint.m)
        self._reference_memory: TangentMemory | None = None
        self.reset()

    def reset(self) -> None:
        self._memory.reset()
        self._reference_memory = None

    def _task(self) -> TaskSpaceLaw:
        layout, g = self._layout, self.gains
        return TaskSpaceLaw(
            layout.kinds,
            layout.q_start,
            layout.v_start,
            float(g.posture_omega),
            float(g.pinv_damping),
            self._held,
            float(g.held_servo),
        )

    def _pd(self) -> tuple[float, float]:
        """(K_P = ω², K_D = 2ζω) [1/s², 1/s]."""
        g = self.gains
        omega = float(g.omega)  # type: ignore[arg-type]  # sized when the law is built
        return omega * omega, 2.0 * g.zeta * omega

    def law_record(self) -> Any:
        """The law's record: ``_law_type(task, force, K_P, K_D)``."""
        return self._law_type(self._task(), self._force, *self._pd())

    def law_memory(self) -> ForceChannelMemory:
        return self._memory

    def reference_table(self, times: np.ndarray, nq: int, nv: int) -> ReferenceTable:
        """The reference's samples with x_d, ẋ_d, ẍ_d (:func:`task_space_reference`)."""
        table = self.reference.sample(times, nq, nv)
        x, xdot, xddot = task_space_reference(self.constraint, table, times=times)
        return table._replace(x=x, xdot=xdot, xddot=xddot)

    def reference_sample(self, t: float) -> ReferenceSample:
        """The reference at t with x_d, ẋ_d, ẍ_d, by the same function as the table (its
        branch history follows the calls since :meth:`reset`, as the table's its rows)."""
        sample = self.reference.at(t)
        robot = self.constraint.robot
        row = ReferenceTable(
            sample.q_a[None],
            sample.v_a[None],
            sample.a_a[None],
            sample.lam[None],
            (np.full(robot.nq, np.nan) if sample.q is None else sample.q)[None],
            (np.full(robot.nv, np.nan) if sample.v is None else sample.v)[None],
            *(np.full((1, 3), np.nan) for _ in range(3)),
        )
        if self._reference_memory is None:
            layout = self.constraint.tangent
            if sample.q is not None:
                layout.prepare(self.constraint.jacobian(sample.q))
            template = layout.layout().template
            self._reference_memory = TangentMemory(
                np.zeros_like(template), np.zeros(2, dtype=np.int64)
            )
        x, xdot, xddot = task_space_reference(
            self.constraint, row, self._reference_memory, np.array([t])
        )
        return sample._replace(x=x[0], xdot=xdot[0], xddot=xddot[0])

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "gains": self.gains.as_dict(),
            "sized_for": self._sized_for,
            "reference": self.reference.describe(),
        }


def _held_rows(name: str, constraint: Any) -> np.ndarray:
    """The rows a task-space law holds as task rows (int64): none for a SurfaceConstraint,
    the rows off the point's surfaces for a CombinedConstraint with a point.

    Raises:
        InvalidParameterError: a constraint without a point's surfaces.
    """
    try:
        _, held = tool_point(constraint)
    except InvalidConstraint:
        raise InvalidParameterError(
            f"{name} is a task-space law: it tracks a point of the arm on its surfaces, and a "
            f"{type(constraint).__name__} holds no point on a surface (an orientation alone, "
            "joint-space rows, or surfaces on two points); give the surfaces of the tool point "
            "with it (CombinedConstraint([SurfaceConstraint(...), AxisAlignment(...)])), or a "
            "reduced-order law (computed-torque, fnn-smc-sampled), which holds any constraint"
        ) from None
    return held.astype(np.int64)
