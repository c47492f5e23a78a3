"""The robot: the library's one boundary with Pinocchio.

Every other module sees the robot only through :class:`Robot`, which owns a ``pinocchio.Model``
and its ``pinocchio.Data`` and returns plain numpy arrays in one convention: Jacobians and
accelerations of points are expressed in the world frame at the point (Pinocchio's
``LOCAL_WORLD_ALIGNED``), and accelerations are *classical* (the second time derivative of the
point's position), not spatial.

Joints are revolute or prismatic (one entry of q each) or continuous (unbounded revolute: two
entries of q, the unit vector (cos θ, sin θ), and one of v). The *joint coordinates* θ (nv,) give
every joint one number: its position for a revolute or prismatic joint, its angle
atan2(sin θ, cos θ) ∈ (−π, π] for a continuous one (:meth:`Robot.coordinates`); differences of
configurations are taken on the manifold, the angle of a continuous joint wrapped into (−π, π]
(:meth:`Robot.coordinate_differences`, equal to :meth:`Robot.difference`). For a model without
continuous joints θ is q itself.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numba import njit

from robots.exceptions import (
    ContinuousJointIndex,
    FrameNotFound,
    InvalidStateError,
    JointNotFound,
    NotOnUnitCircle,
    UnsupportedJoint,
)

__all__ = [
    "UNIT_TOLERANCE",
    "JointLayout",
    "PinocchioPoint",
    "PinocchioViews",
    "PointDynamics",
    "Robot",
    "frame_kinematics",
    "frame_state",
    "integrate_configuration",
    "point_kinematics",
]

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_BATCHED_RNEA = getattr(pin, "rneaInParallel", None) if hasattr(pin, "ModelPool") else None
"""Pinocchio's RNEA over a batch of states (its builds with a model pool: the PyPI wheels)."""

UNIT_TOLERANCE = 1e-6
"""|‖(cos θ, sin θ)‖ − 1| accepted for a continuous joint by :meth:`Robot.check_configuration`
(a pair written with six decimals passes; Pinocchio's integrate keeps it near 1e-16)."""


class PointDynamics(NamedTuple):
    """Dynamics and point kinematics evaluated together at one state (q, v).

    One call to :meth:`Robot.point_dynamics` fills all fields with a minimum of Pinocchio passes;
    it is what simulation loops use.
    """

    M: np.ndarray
    """Joint-space inertia matrix (nv, nv) [kg·m², kg·m, kg]."""
    M_inv: np.ndarray
    """Its inverse (nv, nv), by its Cholesky factor."""
    bias: np.ndarray
    """C(q, v) v + G(q), shape (nv,) [N·m or N]."""
    position: np.ndarray
    """World position of the point, shape (3,) [m]."""
    jacobian: np.ndarray
    """Linear Jacobian of the point, world-aligned, shape (3, nv)."""
    acceleration_bias: np.ndarray
    """Classical acceleration of the point at zero joint acceleration, J̇ v, shape (3,) [m/s²]."""


@njit(cache=True)
def _symmetric_from_upper(upper: np.ndarray) -> np.ndarray:
    """A symmetric copy of a matrix whose upper triangle is the one to keep (compiled: this runs
    every simulation step, where numpy's indexing costs several times more)."""
    n = upper.shape[0]
    full = upper.copy()
    for i in range(n):
        for j in range(i):
            full[i, j] = upper[j, i]
    return full


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


class PinocchioPoint(NamedTuple):
    """Pinocchio's outputs at one state (q, v) for a point of a frame, before any arithmetic:
    what :meth:`Robot.evaluate_point` returns and :func:`point_kinematics` consumes."""

    M: np.ndarray
    """M(q) (nv, nv), symmetric."""
    M_inv: np.ndarray
    """M⁻¹ (nv, nv), by its Cholesky factor."""
    bias: np.ndarray
    """C v + G (nv,) [N·m]."""
    placement: np.ndarray
    """World placement of the frame (4, 4)."""
    J6: np.ndarray
    """World-aligned spatial Jacobian of the frame (6, nv): linear rows, then angular."""
    acceleration: np.ndarray
    """Classical acceleration of the frame at zero q̈, world-aligned (6,): linear, angular."""
    velocity: np.ndarray
    """Velocity of the frame, world-aligned (6,): linear, angular."""


class PinocchioViews(NamedTuple):
    """Arrays that alias one robot's ``pinocchio.Data`` (no copy: :meth:`Robot.compute_terms`
    updates them in place) for a frame, and the frame's constant placement on its joint.

    What compiled code reads of Pinocchio after CRBA (world convention) and the nonlinear
    effects: :func:`frame_state` turns it into :class:`PinocchioPoint`'s quantities. The arrays
    do not keep the data alive: whoever holds the views holds the :class:`Robot`.
    """

    M_upper: np.ndarray
    """``data.M`` (nv, nv): CRBA's upper triangle."""
    bias: np.ndarray
    """``data.nle`` (nv,): C v + G [N·m]."""
    joint_jacobians: np.ndarray
    """``data.J`` (6, nv): each joint's motion subspace in the world frame, at the world origin
    (linear rows, then angular)."""
    joint_rotation: np.ndarray
    """R_i (3, 3) of the frame's parent joint i in the world (``data.oMi[i]``)."""
    joint_translation: np.ndarray
    """p_i (3,) [m]."""
    joint_velocity: np.ndarray
    """The joint's spatial velocity in its own frame (6,) (``data.v[i]``): linear, angular."""
    joint_acceleration_gf: np.ndarray
    """Its spatial acceleration at zero q̈ with the gravity field (6,) (``data.a_gf[i]``)."""
    frame_rotation: np.ndarray
    """R_f (3, 3): the frame in the joint's frame (constant)."""
    frame_translation: np.ndarray
    """p_f (3,) [m] (constant)."""
    support: np.ndarray
    """1.0 for the velocity indices of the joints that move the frame, else 0.0 (nv,)."""
    gravity: np.ndarray
    """g (3,) [m/s²]: the model's gravity."""


@njit(cache=True)
def _spd_inverse(M: np.ndarray) -> np.ndarray:
    """M⁻¹ of a symmetric positive definite M by its Cholesky factor M = C Cᵀ (small M: loops)."""
    n = M.shape[0]
    C = np.zeros((n, n))
    for j in range(n):
        pivot = M[j, j]
        for k in range(j):
            pivot -= C[j, k] * C[j, k]
        C[j, j] = np.sqrt(pivot)
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc -= C[i, k] * C[j, k]
            C[i, j] = acc / C[j, j]
    inverse_factor = np.zeros((n, n))  # C⁻¹, lower triangular
    for j in range(n):
        inverse_factor[j, j] = 1.0 / C[j, j]
        for i in range(j + 1, n):
            acc = 0.0
            for k in range(j, i):
                acc -= C[i, k] * inverse_factor[k, j]
            inverse_factor[i, j] = acc / C[i, i]
    inverse = np.empty((n, n))  # M⁻¹ = C⁻ᵀ C⁻¹
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(j, n):
                acc += inverse_factor[k, i] * inverse_factor[k, j]
            inverse[i, j] = acc
            inverse[j, i] = acc
    return inverse


@njit(cache=True, inline="always")
def frame_kinematics(views: PinocchioViews) -> tuple[np.ndarray, np.ndarray]:
    r"""The frame's world placement (4, 4) and world-aligned Jacobian J_6 (6, nv) at its
    origin, from the joints' placements and world Jacobians in Pinocchio's data
    (:class:`PinocchioViews`, after CRBA or the joint Jacobians' pass).

    With R_i, p_i the parent joint's placement and R_f, p_f the frame on the joint:

    .. math:: R = R_i R_f, \quad p = R_i p_f + p_i, \quad
              J_6 = \begin{bmatrix} J_{lin} + J_{ang} × p \\ J_{ang} \end{bmatrix}
              \text{ (the columns of the joints that move the frame)}.
    """
    R_i, p_i = views.joint_rotation, views.joint_translation
    R_f, p_f = views.frame_rotation, views.frame_translation
    placement = np.zeros((4, 4))
    placement[3, 3] = 1.0
    for r in range(3):
        for c in range(3):
            placement[r, c] = R_i[r, 0] * R_f[0, c] + R_i[r, 1] * R_f[1, c] + R_i[r, 2] * R_f[2, c]
        placement[r, 3] = R_i[r, 0] * p_f[0] + R_i[r, 1] * p_f[1] + R_i[r, 2] * p_f[2] + p_i[r]
    J, support = views.joint_jacobians, views.support
    nv = J.shape[1]
    J6 = np.zeros((6, nv))
    for j in range(nv):
        if support[j] == 0.0:
            continue
        wx, wy, wz = J[3, j], J[4, j], J[5, j]
        J6[0, j] = J[0, j] + wy * placement[2, 3] - wz * placement[1, 3]
        J6[1, j] = J[1, j] + wz * placement[0, 3] - wx * placement[2, 3]
        J6[2, j] = J[2, j] + wx * placement[1, 3] - wy * placement[0, 3]
        J6[3, j], J6[4, j], J6[5, j] = wx, wy, wz
    return placement, J6


@njit(cache=True, inline="always")
def frame_state(
    views: PinocchioViews,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""The quantities of :class:`PinocchioPoint` from Pinocchio's data after its two passes
    (:meth:`Robot.compute_terms`): M, M⁻¹, C v + G, and the frame's placement and J_6
    (:func:`frame_kinematics`), classical acceleration and velocity, world-aligned at its origin
    as Pinocchio's frame functions give them.

    With (v, ω) and (a, α) the parent joint's velocity and acceleration at zero q̈ in its own
    frame (a = a_gf + R_iᵀ g: the gravity field taken out):

    .. math:: \dot x_f = R_i (v + ω × p_f), \qquad
              \ddot x_f = R_i (a + α × p_f + ω × (v + ω × p_f)),

    the angular velocity R_i ω and acceleration R_i α.
    """
    M = _symmetric_from_upper(np.ascontiguousarray(views.M_upper))
    placement, J6 = frame_kinematics(views)
    R_i, p_f = views.joint_rotation, views.frame_translation
    motion, field, g = views.joint_velocity, views.joint_acceleration_gf, views.gravity
    w, alpha = motion[3:], field[3:]
    linear = np.empty(3)  # v + ω × p_f
    accel = np.empty(3)  # a + α × p_f + ω × (v + ω × p_f)
    for r in range(3):
        linear[r] = motion[r]
    linear[0] += w[1] * p_f[2] - w[2] * p_f[1]
    linear[1] += w[2] * p_f[0] - w[0] * p_f[2]
    linear[2] += w[0] * p_f[1] - w[1] * p_f[0]
    for r in range(3):
        accel[r] = field[r] + R_i[0, r] * g[0] + R_i[1, r] * g[1] + R_i[2, r] * g[2]
    accel[0] += alpha[1] * p_f[2] - alpha[2] * p_f[1] + w[1] * linear[2] - w[2] * linear[1]
    accel[1] += alpha[2] * p_f[0] - alpha[0] * p_f[2] + w[2] * linear[0] - w[0] * linear[2]
    accel[2] += alpha[0] * p_f[1] - alpha[1] * p_f[0] + w[0] * linear[1] - w[1] * linear[0]
    acceleration = np.empty(6)
    velocity = np.empty(6)
    for r in range(3):
        acceleration[r] = R_i[r, 0] * accel[0] + R_i[r, 1] * accel[1] + R_i[r, 2] * accel[2]
        acceleration[3 + r] = R_i[r, 0] * alpha[0] + R_i[r, 1] * alpha[1] + R_i[r, 2] * alpha[2]
        velocity[r] = R_i[r, 0] * linear[0] + R_i[r, 1] * linear[1] + R_i[r, 2] * linear[2]
        velocity[3 + r] = R_i[r, 0] * w[0] + R_i[r, 1] * w[1] + R_i[r, 2] * w[2]
    bias = views.bias.copy()
    return M, _spd_inverse(M), bias, placement, J6, acceleration, velocity


@njit(cache=True)
def point_kinematics(
    placement: np.ndarray,
    J6: np.ndarray,
    acceleration: np.ndarray,
    velocity: np.ndarray,
    offset: np.ndarray,
    has_offset: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Position x (3,), linear Jacobian J_x (3, nv) and J̇_x v (3,) of a point fixed in a frame.

    With R, p the frame's placement, r = R o the offset o in world axes, ω and α the frame's
    angular velocity and acceleration bias:

    .. math:: x = p + r, \qquad J_x = J_{lin} − [r]_× J_{ang}, \qquad
              \dot J_x v = a_{lin} + α × r + ω × (ω × r).
    """
    nv = J6.shape[1]
    x = placement[:3, 3].copy()
    Jx = J6[:3].copy()
    bias = acceleration[:3].copy()
    if not has_offset:
        return x, Jx, bias
    r = np.empty(3)
    for i in range(3):
        r[i] = (
            placement[i, 0] * offset[0] + placement[i, 1] * offset[1] + placement[i, 2] * offset[2]
        )
        x[i] += r[i]
    for j in range(nv):
        wx, wy, wz = J6[3, j], J6[4, j], J6[5, j]
        Jx[0, j] -= r[1] * wz - r[2] * wy
        Jx[1, j] -= r[2] * wx - r[0] * wz
        Jx[2, j] -= r[0] * wy - r[1] * wx
    ax, ay, az = acceleration[3], acceleration[4], acceleration[5]
    wx, wy, wz = velocity[3], velocity[4], velocity[5]
    cx, cy, cz = wy * r[2] - wz * r[1], wz * r[0] - wx * r[2], wx * r[1] - wy * r[0]
    bias[0] += ay * r[2] - az * r[1] + wy * cz - wz * cy
    bias[1] += az * r[0] - ax * r[2] + wz * cx - wx * cz
    bias[2] += ax * r[1] - ay * r[0] + wx * cy - wy * cx
    return x, Jx, bias


class JointLayout(NamedTuple):
    """Where each joint sits in q and v, for compiled integration on the configuration space."""

    kinds: np.ndarray
    """Per joint (int64): 0 for one coordinate (revolute, prismatic: q ⊕ dq = q + dq), 1 for a
    continuous joint ((cos θ, sin θ) rotated by dq)."""
    q_start: np.ndarray
    """Index of each joint's first coordinate in q (int64)."""
    v_start: np.ndarray
    """Index of each joint's velocity in v (int64)."""


@njit(cache=True)
def integrate_configuration(layout: JointLayout, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """q ⊕ dq for arms of revolute, prismatic and continuous joints (Pinocchio's formulas,
    with its first-order renormalisation of the (cos, sin) pair)."""
    out = q.copy()
    for joint in range(layout.kinds.shape[0]):
        i, j = layout.q_start[joint], layout.v_start[joint]
        if layout.kinds[joint] == 0:
            out[i] = q[i] + dq[j]
        else:
            c, s = np.cos(dq[j]), np.sin(dq[j])
            ca, sa = q[i], q[i + 1]
            x, y = c * ca - s * sa, s * ca + c * sa
            scale = (3.0 - (x * x + y * y)) / 2.0
            out[i], out[i + 1] = x * scale, y * scale
    return out


class Robot:
    """A rigid-body arm with numpy in, numpy out.

    Build it with :func:`robots.load`. All methods validate the shape and finiteness of ``q``
    (nq,), ``v`` (nv,) and ``a`` (nv,) and raise :class:`~robots.exceptions.InvalidStateError`
    otherwise (and :class:`~robots.exceptions.NotOnUnitCircle` for a continuous joint whose
    (cos θ, sin θ) is not a unit vector). ``frame`` arguments default to the end-effector frame
    :attr:`ee_frame`; an ``offset`` is a point fixed in that frame, in the frame's own
    coordinates [m].

    Raises:
        UnsupportedJoint: a joint that is neither one-degree-of-freedom with nq = 1 nor
            continuous (a free flyer, a planar or spherical joint).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        ee_frame: str,
        source: str,
        visual_model_factory: Callable[[], pin.GeometryModel] | None = None,
        locked_joints: Sequence[str] = (),
    ) -> None:
        self._model = model
        self._data = model.createData()
        self._name = name
        self._source = source
        self._frame_ids = {frame.name: index for index, frame in enumerate(model.frames)}
        self._ee_frame = ee_frame
        self._ee_frame_id = self.frame_id(ee_frame)
        self._visual_model_factory = visual_model_factory
        self.locked_joints: tuple[str, ...] = tuple(locked_joints)
        """Joints fixed at their neutral value when the model was loaded."""
        self._visual_model: pin.GeometryModel | None = None
        self._zero_3 = np.zeros(3)
        self._views: dict[int, PinocchioViews] = {}
        self._joint_v_starts = np.array([joint.idx_v for joint in model.joints[1:]])
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        """Names of the joints, in the order of q and v."""
        scalar_v, scalar_q, continuous_v, continuous_q = [], [], [], []
        for index in range(1, model.njoints):
            joint = model.joints[index]
            if joint.nq == 1 and joint.nv == 1:
                scalar_v.append(joint.idx_v)
                scalar_q.append(joint.idx_q)
            elif joint.nq == 2 and joint.nv == 1:
                continuous_v.append(joint.idx_v)
                continuous_q.append(joint.idx_q)
            else:
                raise UnsupportedJoint(
                    model.names[index],
                    f"a {joint.shortname()} joint (nq = {joint.nq}, nv = {joint.nv})",
                    "only revolute, prismatic and continuous joints are controlled; lock it "
                    f"(robots.load(..., locked_joints=['{model.names[index]}'])) or make it "
                    "fixed in the URDF",
                )
        self._scalar_v, self._scalar_q = np.array(scalar_v, int), np.array(scalar_q, int)
        self._continuous_v = np.array(continuous_v, int)
        self._continuous_q = np.array(continuous_q, int)
        self._q_of_v = np.zeros(model.nv, int)
        self._q_of_v[self._scalar_v] = self._scalar_q
        self._q_of_v[self._continuous_v] = self._continuous_q
        self._continuous_of_v = np.zeros(model.nv, bool)
        self._continuous_of_v[self._continuous_v] = True
        self._velocity_joint_names = [""] * model.nv
        for index in range(1, model.njoints):
            self._velocity_joint_names[model.joints[index].idx_v] = model.names[index]
        self.continuous_joints: tuple[str, ...] = tuple(
            model.names[i] for i in range(1, model.njoints) if model.joints[i].nq == 2
        )
        """Names of the continuous joints (q holds their (cos θ, sin θ))."""

    # ----------------------------------------------------------------------------- description
    @property
    def name(self) -> str:
        """Name of the model (shipped name, example-robot-data name or URDF file stem)."""
        return self._name

    @property
    def source(self) -> str:
        """Where the model came from: the URDF path it was built from."""
        return self._source

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (read it; do not modify it)."""
        return self._model

    @property
    def nq(self) -> int:
        """Dimension of the configuration vector q."""
        return int(self._model.nq)

    @property
    def nv(self) -> int:
        """Dimension of the velocity vector v (number of degrees of freedom)."""
        return int(self._model.nv)

    @property
    def ee_frame(self) -> str:
        """Name of the end-effector frame, the default ``frame`` of every method."""
        return self._ee_frame

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of all frames of the model (joints, links, fixed frames)."""
        return tuple(self._frame_ids)

    @property
    def gravity(self) -> np.ndarray:
        """Gravity vector in the world frame (3,) [m/s²]."""
        return np.array(self._model.gravity.linear)

    @property
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry of the model, loaded on first use (dynamics never need the meshes)."""
        if self._visual_model is None:
            if self._visual_model_factory is None:
                self._visual_model = pin.GeometryModel()
            else:
                self._visual_model = self._visual_model_factory()
        return self._visual_model

    def frame_id(self, frame: str | None = None) -> int:
        """Index of a frame in the model; raises FrameNotFound listing the frames if unknown."""
        if frame is None:
            return self._ee_frame_id
        try:
            return self._frame_ids[frame]
        except KeyError:
            raise FrameNotFound(frame, self._frame_ids) from None

    def describe(self) -> dict[str, object]:
        """What :func:`robots.load` needs to rebuild this robot (JSON-serialisable)."""
        return {
            "name": self._name,
            "source": self._source,
            "ee_frame": self._ee_frame,
            "gravity": self.gravity.tolist(),
            "locked_joints": list(self.locked_joints),
            "nq": self.nq,
            "nv": self.nv,
        }

    def __getstate__(self) -> dict[str, object]:
        """A copy's state without the views: they alias this robot's data, and a copy makes
        its own of its own data (:meth:`views`)."""
        return {**self.__dict__, "_views": {}}

    def __repr__(self) -> str:
        return f"Robot({self._name!r}, nq={self.nq}, nv={self.nv}, ee_frame={self._ee_frame!r})"

    # ------------------------------------------------------------------------------ validation
    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """Return q as a float array of shape (nq,), or raise InvalidStateError.

        The (cos θ, sin θ) pair of each continuous joint must be a unit vector within
        :data:`UNIT_TOLERANCE` (NotOnUnitCircle names the joint otherwise).
        """
        q = self._check(q, self.nq, "q (configuration)")
        if self._continuous_q.size:
            c, s = q[self._continuous_q], q[self._continuous_q + 1]
            off = np.abs(np.hypot(c, s) - 1.0) > UNIT_TOLERANCE
            if off.any():
                i = int(np.flatnonzero(off)[0])
                raise NotOnUnitCircle(
                    self.continuous_joints[i], (float(c[i]), float(s[i])), UNIT_TOLERANCE
                )
        return q

    def check_velocity(self, v: np.ndarray, what: str = "v (velocity)") -> np.ndarray:
        """Return v as a float array of shape (nv,), or raise InvalidStateError."""
        return self._check(v, self.nv, what)

    @staticmethod
    def _check(x: np.ndarray, n: int, what: str) -> np.ndarray:
        try:
            array = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise InvalidStateError(
                f"{what} must be {n} numbers; got {x!r} ({type(x).__name__})"
            ) from None
        if array.shape != (n,):
            raise InvalidStateError(f"{what} must have shape ({n},); got shape {array.shape}")
        if not np.isfinite(array).all():
            bad = np.flatnonzero(~np.isfinite(array)).tolist()
            raise InvalidStateError(f"{what} has non-finite entries at indices {bad}: {array}")
        return array

    # -------------------------------------------------------------------------------- dynamics
    @staticmethod
    def _symmetric(upper: np.ndarray) -> np.ndarray:
        """The full M from CRBA's output, whose strictly lower triangle is not filled."""
        return _symmetric_from_upper(upper)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (nv, nv), symmetric, by CRBA."""
        q = self.check_configuration(q)
        return self._symmetric(pin.crba(self._model, self._data, q))

    def bias_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) v + G(q) (nv,) [N·m], by RNEA with zero acceleration."""
        q, v = self.check_configuration(q), self.check_velocity(v)
        return pin.nonLinearEffects(self._model, self._data, q, v).copy()

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, v) (nv, nv) with C v the velocity terms and Ṁ − 2C skew."""
        q, v = self.check_configuration(q), self.check_velocity(v)
        return pin.computeCoriolisMatrix(self._model, self._data, q, v).copy()

    def gravity_torques(self, q: np.ndarray) -> np.ndarray:
        """Gravity term G(q) (nv,) [N·m]."""
        q = self.check_configuration(q)
        return pin.computeGeneralizedGravity(self._model, self._data, q).copy()

    def inverse_dynamics(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, *, check: bool = True
    ) -> np.ndarray:
        """τ = M(q) a + C(q, v) v + G(q) (nv,) [N·m], by RNEA (``check=False``: no validation)."""
        if check:
            q, v = self.check_configuration(q), self.check_velocity(v)
            a = self.check_velocity(a, "a (acceleration)")
        return pin.rnea(self._model, self._data, q, v, a).copy()

    def inverse_dynamics_along(
        self, configurations: np.ndarray, velocities: np.ndarray, accelerations: np.ndarray
    ) -> np.ndarray:
        """:meth:`inverse_dynamics` at K states (K, nv) [N·m], by RNEA (no validation: for logs
        this library wrote): Pinocchio's batched ``rneaInParallel`` on one thread (a fresh copy
        of the model, so never a stale one), or one ``rnea`` per state where the build has no
        batched form."""
        model, data = self._model, self._data
        count = len(configurations)
        if not count == len(velocities) == len(accelerations):
            raise ValueError(
                f"{count} configurations, {len(velocities)} velocities and "
                f"{len(accelerations)} accelerations: one of each per state"
            )
        if _BATCHED_RNEA is not None and count:
            torques = np.zeros((self.nv, count), order="F")
            _BATCHED_RNEA(
                1,
                pin.ModelPool(model, 1),
                np.asfortranarray(np.asarray(configurations, dtype=float).T),
                np.asfortranarray(np.asarray(velocities, dtype=float).T),
                np.asfortranarray(np.asarray(accelerations, dtype=float).T),
                torques,
            )
            return np.ascontiguousarray(torques.T)
        torques = np.empty((count, self.nv))
        for k, (q, v, a) in enumerate(zip(configurations, velocities, accelerations, strict=True)):
            torques[k] = pin.rnea(model, data, q, v, a)
        return torques

    def points_along(
        self, configurations: np.ndarray, frame: str | None = None, offset: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`frame_position` at K configurations (K, 3) [m] (no validation: for logs this
        library wrote)."""
        model, data, frame_id = self._model, self._data, self.frame_id(frame)
        points = np.empty((len(configurations), 3))
        rotations = np.empty((len(configurations), 3, 3))
        for k, q in enumerate(configurations):
            pin.forwardKinematics(model, data, q)
            placement = pin.updateFramePlacement(model, data, frame_id)
            points[k] = placement.translation
            rotations[k] = placement.rotation
        if offset is None:
            return points
        return points + rotations @ np.asarray(offset, dtype=float)

    def point_jacobians_along(
        self, configurations: np.ndarray, frame: str | None = None, offset: np.ndarray | None = None
    ) -> np.ndarray:
        """The point's linear world-aligned Jacobians J_x(q_k) (K, 3, nv) at K configurations, by
        Pinocchio's frame Jacobian (no validation: for logs this library wrote). A point offset
        by o in the frame is a frame of its own at o, on a fresh copy of the model: one pass per
        configuration, which equals J_lin − [R o]_× J_ang."""
        model, data, frame_id = self._model, self._data, self.frame_id(frame)
        if offset is not None:
            model = pin.Model(model)
            parent = model.frames[frame_id]
            point = pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
            frame_id = model.addFrame(
                pin.Frame(
                    "hybridctl_point",
                    parent.parentJoint,
                    frame_id,
                    parent.placement * point,
                    pin.FrameType.OP_FRAME,
                )
            )
            data = model.createData()
        jacobians = np.empty((len(configurations), 3, self.nv))
        for k, q in enumerate(configurations):
            jacobians[k] = pin.computeFrameJacobian(model, data, q, frame_id, _WORLD_ALIGNED)[:3]
        return jacobians

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """½ vᵀ M(q) v [J]."""
        q, v = self.check_configuration(q), self.check_velocity(v)
        return float(pin.computeKineticEnergy(self._model, self._data, q, v))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy −Σ mᵢ gᵀ cᵢ [J] (zero at the world origin)."""
        q = self.check_configuration(q)
        return float(pin.computePotentialEnergy(self._model, self._data, q))

    # ------------------------------------------------------------------------------ kinematics
    def frame_position(
        self, q: np.ndarray, frame: str | None = None, offset: np.ndarray | None = None
    ) -> np.ndarray:
        """World position (3,) [m] of the frame's origin, or of ``offset`` fixed in the frame."""
        q = self.check_configuration(q)
        frame_id = self.frame_id(frame)
        pin.forwardKinematics(self._model, self._data, q)
        placement = pin.updateFramePlacement(self._model, self._data, frame_id)
        if offset is None:
            return placement.translation.copy()
        return placement.translation + placement.rotation @ np.asarray(offset, dtype=float)

    def frame_placement(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Homogeneous transform (4, 4) of the frame in the world."""
        q = self.check_configuration(q)
        frame_id = self.frame_id(frame)
        pin.forwardKinematics(self._model, self._data, q)
        return pin.updateFramePlacement(self._model, self._data, frame_id).homogeneous.copy()

    def frame_jacobian(
        self, q: np.ndarray, frame: str | None = None, offset: np.ndarray | None = None
    ) -> np.ndarray:
        """Linear Jacobian (3, nv) of the point, world-aligned: ẋ = J(q) v."""
        return self._point_jacobian(self.frame_jacobian6(q, frame), q, frame, offset)

    def point_position_and_jacobian(
        self, q: np.ndarray, frame: str | None = None, offset: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and linear world-aligned Jacobian (3, nv) of the point, in one pass.

        Like :meth:`point_dynamics`, meant for inner loops: q is not validated.
        """
        model, data, frame_id = self._model, self._data, self.frame_id(frame)
        J6 = pin.computeFrameJacobian(model, data, q, frame_id, _WORLD_ALIGNED)
        placement = pin.updateFramePlacement(model, data, frame_id)
        if offset is None:
            return placement.translation.copy(), J6[:3].copy()
        arm = placement.rotation @ offset
        return placement.translation + arm, J6[:3] - _skew(arm) @ J6[3:]

    def frame_jacobian6(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Spatial Jacobian (6, nv) of the frame, world-aligned: rows (linear; angular)."""
        q = self.check_configuration(q)
        return pin.computeFrameJacobian(
            self._model, self._data, q, self.frame_id(frame), _WORLD_ALIGNED
        )

    def _point_jacobian(
        self, J6: np.ndarray, q: np.ndarray, frame: str | None, offset: np.ndarray | None
    ) -> np.ndarray:
        if offset is None:
            return J6[:3].copy()
        rotation = self.frame_placement(q, frame)[:3, :3]
        arm = rotation @ np.asarray(offset, dtype=float)
        return J6[:3] - _skew(arm) @ J6[3:]

    def frame_jacobian_time_variation(
        self,
        q: np.ndarray,
        v: np.ndarray,
        frame: str | None = None,
        offset: np.ndarray | None = None,
    ) -> np.ndarray:
        """dJ/dt (3, nv) of the point's linear Jacobian along the motion (q, v)."""
        q, v = self.check_configuration(q), self.check_velocity(v)
        model, data, frame_id = self._model, self._data, self.frame_id(frame)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacements(model, data)
        dJ6 = pin.getFrameJacobianTimeVariation(model, data, frame_id, _WORLD_ALIGNED)
        J6 = pin.getFrameJacobian(model, data, frame_id, _WORLD_ALIGNED)
        linear = dJ6[:3].copy()
        if offset is None:
            return linear
        omega = J6[3:] @ v
        arm = data.oMf[frame_id].rotation @ np.asarray(offset, dtype=float)
        arm_rate = np.cross(omega, arm)
        return linear - _skew(arm_rate) @ J6[3:] - _skew(arm) @ dJ6[3:]

    def frame_acceleration_bias(
        self,
        q: np.ndarray,
        v: np.ndarray,
        frame: str | None = None,
        offset: np.ndarray | None = None,
    ) -> np.ndarray:
        """Classical acceleration of the point at zero joint acceleration, J̇(q, v) v (3,) [m/s²]."""
        q, v = self.check_configuration(q), self.check_velocity(v)
        return self.point_dynamics(q, v, frame, offset).acceleration_bias

    def compute_terms(self, q: np.ndarray, v: np.ndarray) -> None:
        """Pinocchio's two passes at (q, v) that :meth:`views` alias: :meth:`compute_kinematics`
        then :meth:`compute_bias`. Meant for inner loops: nothing is validated."""
        pin.crba(self._model, self._data, q, pin.Convention.WORLD)
        pin.nonLinearEffects(self._model, self._data, q, v)

    def compute_kinematics(self, q: np.ndarray) -> None:
        """CRBA at q in the world convention: M, the joints' placements and world Jacobians
        (what :func:`frame_kinematics` reads). Meant for inner loops: nothing is validated."""
        pin.crba(self._model, self._data, q, pin.Convention.WORLD)

    def compute_bias(self, q: np.ndarray, v: np.ndarray) -> None:
        """The nonlinear effects at (q, v): C v + G and the joints' velocities and accelerations
        at zero q̈ (after :meth:`compute_kinematics` at the same q, :meth:`views` hold both
        passes). Meant for inner loops: nothing is validated."""
        pin.nonLinearEffects(self._model, self._data, q, v)

    def views(self, frame_id: int) -> PinocchioViews:
        """The :class:`PinocchioViews` of the frame ``frame_id`` on this robot's data (made once
        per frame; valid as long as the robot lives)."""
        views = self._views.get(frame_id)
        if views is None:
            model, data = self._model, self._data
            frame = model.frames[frame_id]
            joint = frame.parentJoint
            support = np.zeros(model.nv)
            for index in model.supports[joint][1:]:
                start = model.joints[index].idx_v
                support[start : start + model.joints[index].nv] = 1.0
            views = PinocchioViews(
                data.M,
                data.nle,
                data.J,
                data.oMi[joint].rotation,
                data.oMi[joint].translation,
                data.v[joint].vector,
                data.a_gf[joint].vector,
                np.ascontiguousarray(frame.placement.rotation),
                frame.placement.translation.copy(),
                support,
                model.gravity.linear.copy(),
            )
            self._views[frame_id] = views
        return views

    def evaluate_point(self, q: np.ndarray, v: np.ndarray, frame_id: int) -> tuple[np.ndarray, ...]:
        """Pinocchio's passes at (q, v) (:meth:`compute_terms`) and what they give for the frame
        ``frame_id``: M, M⁻¹, C v + G, the frame's placement, world-aligned Jacobian, classical
        acceleration and velocity (:func:`frame_state`, the arithmetic of the compiled
        simulation step).

        Meant for inner loops: nothing is validated, and the result is a plain tuple in the
        order of :class:`PinocchioPoint`'s fields (``PinocchioPoint(*result)`` names them).
        """
        self.compute_terms(q, v)
        return frame_state(self.views(frame_id))  # type: ignore[no-any-return]

    def point_dynamics(
        self,
        q: np.ndarray,
        v: np.ndarray,
        frame: str | None = None,
        offset: np.ndarray | None = None,
    ) -> PointDynamics:
        """M, C v + G and the point's position, Jacobian and J̇ v at (q, v), in few passes.

        Meant for inner loops: q and v are not validated here (the caller validates the state
        once per step); use the single-purpose methods elsewhere.
        """
        raw = PinocchioPoint(*self.evaluate_point(q, v, self.frame_id(frame)))
        has_offset = offset is not None
        x, Jx, bias = point_kinematics(
            raw.placement,
            raw.J6,
            raw.acceleration,
            raw.velocity,
            self._zero_3 if offset is None else np.asarray(offset, dtype=float),
            has_offset,
        )
        return PointDynamics(raw.M, raw.M_inv, raw.bias, x, Jx, bias)

    def joint_layout(self) -> JointLayout | None:
        """The joints' places in q and v for compiled integration, or None where a joint is
        neither one-coordinate (revolute, prismatic) nor continuous."""
        kinds, q_start, v_start = [], [], []
        for joint in self._model.joints[1:]:
            if joint.nq == 1 and joint.nv == 1:
                kinds.append(0)
            elif joint.nq == 2 and joint.nv == 1:
                kinds.append(1)
            else:
                return None
            q_start.append(joint.idx_q)
            v_start.append(joint.idx_v)
        return JointLayout(
            np.array(kinds, dtype=np.int64),
            np.array(q_start, dtype=np.int64),
            np.array(v_start, dtype=np.int64),
        )

    # ----------------------------------------------------------------------- configuration space
    def neutral(self) -> np.ndarray:
        """The model's neutral configuration (nq,)."""
        return pin.neutral(self._model)

    def integrate(self, q: np.ndarray, dq: np.ndarray, *, check: bool = True) -> np.ndarray:
        """q ⊕ dq: the configuration reached from q along the tangent vector dq (nv,).

        ``check=False`` skips the validation, for inner loops that validate the state once.
        """
        if check:
            q, dq = self.check_configuration(q), self.check_velocity(dq, "dq (tangent vector)")
        return pin.integrate(self._model, q, dq)

    def difference(self, q0: np.ndarray, q1: np.ndarray, *, check: bool = True) -> np.ndarray:
        """q1 ⊖ q0: the tangent vector (nv,) that takes q0 to q1.

        ``check=False`` skips the validation, for inner loops that validate the state once.
        """
        if check:
            q0, q1 = self.check_configuration(q0), self.check_configuration(q1)
        return pin.difference(self._model, q0, q1)

    def random_configuration(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """A configuration drawn uniformly within the joint limits (nq,).

        Joints without limits, or with an empty range (lower = upper, what a URDF that omits
        them gives), are drawn in [−π, π] [rad or m]; continuous joints over the whole circle.

        Args:
            rng: generator that makes the draw reproducible; a fresh default one if None.
        """
        rng = np.random.default_rng() if rng is None else rng
        model_lower, model_upper = self._model.lowerPositionLimit, self._model.upperPositionLimit
        unset = ~(model_upper > model_lower)  # lower = upper = 0: a URDF without limits
        lower = np.where(np.isfinite(model_lower) & ~unset, model_lower, -np.pi)
        upper = np.where(np.isfinite(model_upper) & ~unset, model_upper, np.pi)
        pin.seed(int(rng.integers(2**31 - 1)))
        return pin.randomConfiguration(self._model, lower, upper)

    def configuration_indices(self, velocity_indices: Sequence[int] | np.ndarray) -> np.ndarray:
        """Indices in q of the given velocity indices, for joints whose nq = nv = 1.

        Raises:
            ContinuousJointIndex: an index of a continuous joint, whose coordinate is no single
                entry of q (use :meth:`coordinates`).
            InvalidStateError: an index outside [0, nv).
        """
        indices = []
        for index in velocity_indices:
            if not 0 <= int(index) < self.nv:
                raise InvalidStateError(
                    f"velocity index {index} is outside [0, {self.nv}) (nv = {self.nv})"
                )
            joint_id = int(np.searchsorted(self._joint_v_starts, index, side="right"))
            joint = self._model.joints[joint_id]
            if joint.nq != 1:
                raise ContinuousJointIndex(self._model.names[joint_id], int(index))
            indices.append(joint.idx_q + index - joint.idx_v)
        return np.array(indices, dtype=int)

    def coordinate_layout(
        self, velocity_indices: Sequence[int] | np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Where the joint coordinates of the given velocity indices are in q, for compiled code.

        Returns:
            The q index of each coordinate (k,) int64 — for a continuous joint that of its
            cos θ, followed by sin θ — and whether it is continuous (k,) bool. A revolute or
            prismatic coordinate is ``q[index]``; a continuous one is ``atan2(q[index + 1],
            q[index])``, and its difference to an angle θ_d on the manifold is
            ``atan2(s cos θ_d − c sin θ_d, c cos θ_d + s sin θ_d)`` with (c, s) = q[index:index+2].
        """
        indices = np.asarray(velocity_indices, dtype=int)
        if indices.size and not (0 <= indices.min() and indices.max() < self.nv):
            raise InvalidStateError(
                f"velocity indices {indices.tolist()} are not all in [0, nv = {self.nv})"
            )
        return self._q_of_v[indices].astype(np.int64), self._continuous_of_v[indices].copy()

    @property
    def effort_limits(self) -> np.ndarray:
        """Each joint's effort limit from the URDF (nv,) [N·m or N]; ``inf`` where the URDF
        gives none (no effort, or an effort ≤ 0)."""
        effort = np.array(self._model.effortLimit, dtype=float)
        effort[~(np.isfinite(effort) & (effort > 0.0))] = np.inf
        return effort

    @property
    def velocity_limits(self) -> np.ndarray:
        """Each joint's velocity limit from the URDF (nv,) [rad/s or m/s]; ``inf`` where the
        URDF gives none (no velocity, or a velocity ≤ 0)."""
        velocity = np.array(self._model.velocityLimit, dtype=float)
        velocity[~(np.isfinite(velocity) & (velocity > 0.0))] = np.inf
        return velocity

    # ---------------------------------------------------------------------- joint coordinates
    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits of the joint coordinates θ, each (nv,) [rad or m].

        −inf/+inf for continuous joints and for joints whose URDF range is empty (lower =
        upper, what a URDF without limits gives: example-robot-data's double pendulum).
        """
        lower, upper = np.full(self.nv, -np.inf), np.full(self.nv, np.inf)
        model_lower = self._model.lowerPositionLimit[self._scalar_q]
        model_upper = self._model.upperPositionLimit[self._scalar_q]
        ranged = model_upper > model_lower
        lower[self._scalar_v[ranged]] = model_lower[ranged]
        upper[self._scalar_v[ranged]] = model_upper[ranged]
        return lower, upper

    def limit_violations(
        self, q: np.ndarray, tolerance: float = 1e-9
    ) -> dict[str, tuple[float, float, float]]:
        """Joints of q (nq,) outside :attr:`joint_limits` by more than ``tolerance`` [rad or m]:
        name → (coordinate, lower, upper). Empty when q is within its limits."""
        theta = self.coordinates(q)
        lower, upper = self.joint_limits
        outside = np.flatnonzero((theta < lower - tolerance) | (theta > upper + tolerance))
        names = self._velocity_joint_names
        return {
            names[i]: (float(theta[i]), float(lower[i]), float(upper[i])) for i in outside.tolist()
        }

    @property
    def velocity_joint_names(self) -> tuple[str, ...]:
        """Name of the joint of each velocity coordinate (nv,)."""
        return tuple(self._velocity_joint_names)

    @property
    def continuous_mask(self) -> np.ndarray:
        """(nv,) bool: which velocity coordinates belong to continuous joints."""
        return self._continuous_of_v.copy()

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        """Joint coordinates θ (…, nv) of configurations q (…, nq): positions, and the angles
        atan2(sin θ, cos θ) ∈ (−π, π] of continuous joints [rad or m]. θ = q without them."""
        q = np.asarray(q, dtype=float)
        if not self._continuous_v.size:
            return q.copy()
        theta = np.empty((*q.shape[:-1], self.nv))
        theta[..., self._scalar_v] = q[..., self._scalar_q]
        theta[..., self._continuous_v] = np.arctan2(
            q[..., self._continuous_q + 1], q[..., self._continuous_q]
        )
        return theta

    def configuration_from_coordinates(self, theta: np.ndarray) -> np.ndarray:
        """The configurations q (…, nq) of joint coordinates θ (…, nv) (inverse of
        :meth:`coordinates`; any angle, not only (−π, π], for continuous joints)."""
        theta = np.asarray(theta, dtype=float)
        if not self._continuous_v.size:
            return theta.copy()
        q = np.empty((*theta.shape[:-1], self.nq))
        q[..., self._scalar_q] = theta[..., self._scalar_v]
        angles = theta[..., self._continuous_v]
        q[..., self._continuous_q] = np.cos(angles)
        q[..., self._continuous_q + 1] = np.sin(angles)
        return q

    def with_coordinates(
        self, q: np.ndarray, velocity_indices: Sequence[int] | np.ndarray, values: np.ndarray
    ) -> np.ndarray:
        """A copy of q (nq,) whose joint coordinates at ``velocity_indices`` are ``values``
        (an angle becomes (cos θ, sin θ) for a continuous joint; the other entries are kept)."""
        result = np.array(q, dtype=float)
        indices = np.asarray(velocity_indices, dtype=int)
        values = np.asarray(values, dtype=float)
        if not self._continuous_v.size:
            result[indices] = values
            return result
        for v_index, value in zip(indices.tolist(), values.tolist(), strict=True):
            q_index = int(self._q_of_v[v_index])
            if self._continuous_of_v[v_index]:
                result[q_index], result[q_index + 1] = np.cos(value), np.sin(value)
            else:
                result[q_index] = value
        return result

    def coordinate_differences(self, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
        """q_to ⊖ q_from (…, nv) for configurations (…, nq), joint by joint in closed form.

        The same as :meth:`difference` row by row: q_to − q_from for revolute and prismatic
        joints, and for a continuous joint the angle atan2(s₀c₁ − c₀s₁ … ) of the rotation
        from q_from to q_to, in (−π, π]. Rows with NaN (a missing reference) give NaN rows.
        """
        q_from, q_to = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
        if not self._continuous_v.size:
            return q_to - q_from
        shape = np.broadcast_shapes(q_from.shape, q_to.shape)
        difference = np.empty((*shape[:-1], self.nv))
        difference[..., self._scalar_v] = q_to[..., self._scalar_q] - q_from[..., self._scalar_q]
        c0, s0 = q_from[..., self._continuous_q], q_from[..., self._continuous_q + 1]
        c1, s1 = q_to[..., self._continuous_q], q_to[..., self._continuous_q + 1]
        difference[..., self._continuous_v] = np.arctan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
        return difference

    def unwrapped_coordinates(self, configurations: np.ndarray) -> np.ndarray:
        """Joint coordinates (N, nv) of a sampled motion (N, nq), the angles of continuous
        joints made continuous from row to row (no 2π jumps; the first row in (−π, π])."""
        theta = self.coordinates(configurations)
        if self._continuous_v.size and len(theta) > 1:
            theta[:, self._continuous_v] = np.unwrap(theta[:, self._continuous_v], axis=0)
        return theta

    def joint_indices(self, names: Sequence[str]) -> list[int]:
        """Velocity indices of the named one-degree-of-freedom joints."""
        indices = []
        for name in names:
            if name not in self.joint_names:
                raise JointNotFound(name, self.joint_names)
            joint = self._model.joints[self._model.getJointId(name)]
            if joint.nv != 1:
                raise InvalidStateError(
                    f"joint '{name}' has {joint.nv} degrees of freedom; only 1-DoF joints "
                    "can be named as coordinates"
                )
            indices.append(int(joint.idx_v))
        return indices
