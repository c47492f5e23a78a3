r"""Holonomic constraints on the rotation of a frame: a tool axis along a surface's normal or a
fixed direction (m = 2), the whole rotation fixed or following a surface's tangent frame (m = 3).

Each is a :class:`~constraints.constraint.Constraint` (tangent basis, projection, reduced model
from the base class) and combines with surfaces into one constraint
(:class:`~constraints.combined.CombinedConstraint`: a pad held flat on a plane is the point on
the plane, m = 1, and the pad's axis along the plane's normal, m = 2).

The measures are minimal and smooth, and vanish on one branch only:

- a direction e of the tool along a target direction d (:class:`AxisAlignment`,
  :class:`FixedAxis`): the stereographic coordinates of d in the tool's plane across e,
  Φ = 2 (c₁ᵀd, c₂ᵀd) / (1 + eᵀd) with (c₁, c₂, e) a right-handed triad of the tool (world
  axes), so |Φ| = 2 tan(θ/2), θ the angle between e and d: zero only at e = +d (never at
  e = −d, the one direction where it is undefined);
- a rotation R on a target R_d (:class:`FixedOrientation`, :class:`SurfaceOrientation`): twice
  the Gibbs vector of E = R_dᵀR, Φ = 2 vee(E − Eᵀ)/(1 + tr E) = 2 tan(θ/2) u: zero only at
  R = R_d, undefined only at θ = π.

Both are dimensionless and equal to the angle θ [rad] to first order, so that λ is a torque
[N·m] to first order. J_Φ has full rank m wherever the arm can turn the frame that way (its
angular Jacobian J_ω spans the directions Φ measures): rank loss is the arm's singularity, and
the tangent basis handles it as for surfaces (:mod:`constraints.nullspace`). Jacobians are the
angular rows of Pinocchio's world-aligned frame Jacobian; J̇_Φ v uses the frame's angular
acceleration at zero q̈, and for a target on a curved surface the normal's own change along
the contact point's motion (∇²φ ẋ, and ∇³φ[ẋ, ẋ] where the Hessian varies). The arithmetic is
:mod:`constraints.orientation_kernels`.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from constraints.constraint import ConstrainedTerms, Constraint, ConstraintRow, axis_name
from constraints.exceptions import InvalidConstraint, OrientationSingular
from constraints.kernels import SURFACE_PARAMETERS
from constraints.orientation_kernels import (
    AXIS_ALIGNMENT,
    FIXED_AXIS,
    FIXED_ORIENTATION,
    MARGIN,
    SURFACE_ORIENTATION,
    DirectionMotion,
    OrientationParts,
    RotationMotion,
    axis_alignment_terms,
    frame_rotation_motion,
    orientation_terms,
    tangent_frame,
    unit_normal,
)
from constraints.surface_constraint import _offset
from constraints.surfaces import Surface, surface_from_description
from robots import Robot
from robots.robot import frame_kinematics, frame_state, point_kinematics

__all__ = [
    "AxisAlignment",
    "FixedAxis",
    "FixedOrientation",
    "HeldDirection",
    "OrientationConstraint",
    "SurfaceOrientation",
]

AXES = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
    "-x": (-1.0, 0.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "-z": (0.0, 0.0, -1.0),
}
"""Axis names accepted wherever a direction is asked for."""


def _direction(value: Any, what: str) -> np.ndarray:
    """A unit 3-vector from an axis name ("x", "-z", …) or 3 finite numbers."""
    if isinstance(value, str):
        if value.strip().lower() not in AXES:
            raise InvalidConstraint(
                f"{what} must be one of {', '.join(AXES)} or 3 numbers; got {value!r}"
            )
        return np.array(AXES[value.strip().lower()])
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        array = np.full(0, np.nan)
    if array.shape != (3,) or not np.isfinite(array).all():
        raise InvalidConstraint(
            f"{what} must be an axis name ({', '.join(AXES)}) or 3 finite numbers; got {value!r}"
        )
    norm = float(np.linalg.norm(array))
    if norm < 1e-12:
        raise InvalidConstraint(f"{what} must be a non-zero vector; got {value!r}")
    return array / norm


def _rotation(value: Any, what: str) -> np.ndarray:
    """A rotation matrix (3, 3) within 1e-6 of orthonormal with det +1, made exactly so."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = np.full(0, np.nan)
    if array.shape != (3, 3) or not np.isfinite(array).all():
        raise InvalidConstraint(f"{what} must be a 3 × 3 rotation matrix; got {value!r}")
    error = float(np.abs(array.T @ array - np.eye(3)).max())
    if error > 1e-6 or np.linalg.det(array) <= 0.0:
        raise InvalidConstraint(
            f"{what} must be a rotation matrix (RᵀR = I, det R = +1); got RᵀR − I of "
            f"{error:.2e} and det R = {np.linalg.det(array):.6g}"
        )
    u, _, vt = np.linalg.svd(array)
    return u @ vt  # the nearest rotation: exact to rounding


def _surface(value: Any) -> Surface:
    """``value`` if it is a :class:`~constraints.surfaces.Surface`.

    Raises:
        InvalidConstraint: it is not.
    """
    if not isinstance(value, Surface):
        raise InvalidConstraint(
            f"surface must be a Surface (Plane, Sphere, Cylinder, ImplicitSurface); got {value!r}"
        )
    return value


def _perpendicular(axis: np.ndarray) -> np.ndarray:
    """The frame's coordinate axis least aligned with ``axis`` (x first on ties), made
    perpendicular to it and unit."""
    e = np.eye(3)[int(np.argmin(np.abs(axis)))]
    u = e - float(e @ axis) * axis
    return u / np.linalg.norm(u)


class FrameMotion(NamedTuple):
    """One evaluation of a frame for the orientation rows: its rotation's motion, its
    contact point's, and (when evaluated with a velocity) the dynamics of the same pass."""

    rotation: RotationMotion
    """The frame's rotation, angular Jacobian, ω and α at zero q̈."""
    x: np.ndarray
    """The contact point (3,) [m] (the frame origin plus the offset)."""
    Jx: np.ndarray
    """Its world-aligned Jacobian (3, nv)."""
    xdot: np.ndarray
    """ẋ (3,) [m/s]."""
    x_bias: np.ndarray
    """J̇_x v (3,) [m/s²]."""
    dynamics: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    """(M, M⁻¹, C v + G) of the same Pinocchio pass; None for a kinematics-only evaluation."""


class HeldDirection(NamedTuple):
    """A direction of the tool and the one it is held along, at one configuration (for
    drawing: the two coincide on the constraint)."""

    point: np.ndarray
    """The contact point (3,) [m] (the frame origin plus the offset)."""
    held: np.ndarray
    """The tool's held direction in the world (3,), unit."""
    target: np.ndarray
    """The direction it is held along (3,), unit."""


class OrientationConstraint(Constraint):
    """m rows on the rotation of one frame, evaluated from one Pinocchio pass.

    A kind implements :meth:`_rows` (Φ, J_Φ, J̇_Φ v from a :class:`FrameMotion`); this class
    evaluates the frame, and obtains dJ_Φ/dt by polarisation of J̇_Φ v (exact: see
    :meth:`jacobian_time_derivative`).

    Args:
        robot: the arm.
        m: the number of rows.
        frame: the tool frame; the robot's end effector by default.
        offset: the contact point in the frame's coordinates (3,) [m] (where a surface's normal
            or tangent frame is read); the frame origin by default.
        independent_joints, branch_hint, rank_tolerance: see :class:`Constraint`.
    """

    kind = "orientation"
    fixed_target = True
    """Whether the target is constant (a fixed axis or rotation, or a plane's normal): the rows
    then lie in the span of the frame's angular Jacobian, so at most 3 of them on one frame are
    independent."""

    def __init__(
        self,
        robot: Robot,
        m: int,
        frame: str | None,
        offset: Any,
        *,
        independent_joints: Sequence[str] | None,
        branch_hint: Any,
        rank_tolerance: float,
    ) -> None:
        self.frame = robot.ee_frame if frame is None else frame
        self._frame_id = robot.frame_id(self.frame)
        self.offset = None if offset is None else _offset(offset)
        self._point_offset = np.zeros(3) if self.offset is None else self.offset
        self._zero_6 = np.zeros(6)
        super().__init__(
            robot,
            m,
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )

    # ------------------------------------------------------------------------ evaluation
    def _motion(self, q: np.ndarray, v: np.ndarray | None) -> FrameMotion:
        """The frame at q (kinematics only where v is None: a zero velocity), not validated."""
        robot = self.robot
        views = robot.views(self._frame_id)
        if v is None:
            robot.compute_kinematics(q)
            placement, J6 = frame_kinematics(views)
            acceleration = velocity = self._zero_6
            dynamics = None
            v = np.zeros(robot.nv)
        else:
            robot.compute_terms(q, v)
            M, M_inv, bias, placement, J6, acceleration, velocity = frame_state(views)
            dynamics = (M, M_inv, bias)
        x, Jx, x_bias = point_kinematics(
            placement, J6, acceleration, velocity, self._point_offset, self.offset is not None
        )
        rotation = frame_rotation_motion(placement, J6, acceleration, velocity)
        return FrameMotion(rotation, x, Jx, Jx @ v, x_bias, dynamics)

    @abstractmethod
    def _rows(self, motion: FrameMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Φ (m,), J_Φ (m, nv) and J̇_Φ v (m,) of one evaluation.

        Raises:
            OrientationSingular: the evaluation is where the measure is undefined.
        """

    def rotation(self, q: np.ndarray) -> np.ndarray:
        """The frame's rotation in the world R(q) (3, 3)."""
        q = self.robot.check_configuration(q)
        return self._motion(q, None).rotation.R

    def phi(self, q: np.ndarray) -> np.ndarray:
        return self._rows(self._motion(self.robot.check_configuration(q), None))[0]

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self._rows(self._motion(self.robot.check_configuration(q), None))[1]

    def phi_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi, J, _ = self._rows(self._motion(self.robot.check_configuration(q), None))
        return phi, J

    def jacobian_dot_times_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        robot = self.robot
        q, v = robot.check_configuration(q), robot.check_velocity(v)
        return self._rows(self._motion(q, v))[2]

    def jacobian_time_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""dJ_Φ/dt (m, nv) along (q, v), by polarisation of the quadratic form
        B(u) = J̇_Φ(q, u) u = D²Φ(q)[u, u]:

        .. math:: \dot J_Φ e_k = D^2Φ[v, e_k] = \frac{B(v + h e_k) − B(v − h e_k)}{4h},

        exact for any h (B is quadratic, and D²Φ symmetric on the arms' joints: revolute,
        prismatic and continuous make an abelian configuration group); h = max(1, ‖v‖) balances
        the rounding. 2 nv evaluations.
        """
        robot = self.robot
        q, v = robot.check_configuration(q), robot.check_velocity(v)
        h = max(1.0, float(np.linalg.norm(v)))
        columns = []
        for k in range(robot.nv):
            e = np.zeros(robot.nv)
            e[k] = h
            plus = self._rows(self._motion(q, v + e))[2]
            minus = self._rows(self._motion(q, v - e))[2]
            columns.append((plus - minus) / (4.0 * h))
        return np.column_stack(columns)

    def _compute_terms(self, q: np.ndarray, v: np.ndarray) -> ConstrainedTerms:
        motion = self._motion(q, v)
        phi, J, Jdot_v = self._rows(motion)
        M, M_inv, bias = motion.dynamics  # type: ignore[misc]
        return ConstrainedTerms(M, M_inv, bias, phi, J, Jdot_v)

    def _row_axes(self) -> np.ndarray:
        """a_i (m, 3): the frame direction each row turns about (:class:`ConstraintRow`);
        the frame's own axes x, y, z for a whole rotation (Φ̇ = G Rᵀ(ω − ω_d), G = I at Φ = 0)."""
        return np.eye(3)

    def row_meanings(self) -> tuple[ConstraintRow, ...]:
        """One torque row [N·m, to first order] per row, about the frame axes of
        :meth:`_row_axes`."""
        return tuple(
            ConstraintRow(
                0,
                self.kind,
                "torque",
                "N·m",
                self.frame,
                (float(a[0]), float(a[1]), float(a[2])),
                f"torque about {self.frame} {axis_name(a)}",
            )
            for a in self._row_axes()
        )

    def held_direction(self, q: np.ndarray) -> HeldDirection:
        """The tool's held direction and its target at q (a whole rotation: the frame's z
        axis and the target rotation's)."""
        motion = self._motion(self.robot.check_configuration(q), None)
        held, target = self._directions(motion)
        return HeldDirection(motion.x.copy(), held, target)

    def _directions(self, motion: FrameMotion) -> tuple[np.ndarray, np.ndarray]:
        """(held, target) directions (3,) at an evaluation."""
        raise NotImplementedError

    def compiled_part(self) -> OrientationParts | None:
        """This part as a one-part :class:`~constraints.orientation_kernels.OrientationParts`
        for compiled code, or None where it has no compiled form (a kind of one's own, or a
        target on a surface evaluated in Python); the default has none."""
        return None

    def _compiled(
        self,
        kind: int,
        *,
        triad: np.ndarray | None = None,
        rotation: np.ndarray | None = None,
        direction: np.ndarray | None = None,
        surface: Surface | None = None,
    ) -> OrientationParts | None:
        """The one-part record of a kind code and what it reads (zeros for the rest); None for
        a subclass defined elsewhere (it may change the rows)."""
        if type(self).__module__ != __name__:
            return None
        surface_kind, surface_row = 0, np.zeros(SURFACE_PARAMETERS)
        if surface is not None:
            form = surface.compiled_form()
            if form is None:
                return None
            surface_kind, surface_row = form
        return OrientationParts(
            np.array([kind], dtype=np.int64),
            np.ascontiguousarray([np.eye(3) if triad is None else triad], dtype=float),
            np.ascontiguousarray([np.eye(3) if rotation is None else rotation], dtype=float),
            np.ascontiguousarray([np.zeros(3) if direction is None else direction], dtype=float),
            np.array([surface_kind], dtype=np.int64),
            np.ascontiguousarray([surface_row], dtype=float),
            self._point_offset.reshape(1, 3).copy(),
            np.array([self.offset is not None]),
        )

    def _describe(self, kind: str, **fields: Any) -> dict[str, Any]:
        return {
            "kind": kind,
            "robot": self.robot.name,
            "frame": self.frame,
            "offset": None if self.offset is None else self.offset.tolist(),
            **fields,
            "independent_joints": self.chosen_independent_joints,
        }


class _AxisOnTarget(OrientationConstraint):
    """A direction of the tool along a target direction (m = 2): the stereographic rows of
    :func:`~constraints.orientation_kernels.axis_alignment_terms`."""

    def __init__(
        self,
        robot: Robot,
        frame: str | None,
        axis: Any,
        tilt: float,
        tilt_axis: Any,
        offset: Any,
        **kwargs: Any,
    ) -> None:
        self.axis = _direction(axis, "axis")
        try:
            self.tilt = float(tilt)
        except (TypeError, ValueError):
            self.tilt = float("nan")
        if not np.isfinite(self.tilt) or abs(self.tilt) >= np.pi / 2:
            raise InvalidConstraint(
                f"tilt must be a finite angle with |tilt| < π/2 [rad]; got {tilt!r}"
            )
        if tilt_axis is None:
            self.tilt_axis = _perpendicular(self.axis)
        else:
            u = _direction(tilt_axis, "tilt_axis")
            if abs(float(u @ self.axis)) > 1e-9:
                raise InvalidConstraint(
                    f"tilt_axis must be perpendicular to axis {self.axis.round(6).tolist()}; got "
                    f"{u.round(6).tolist()} (at an angle of "
                    f"{np.degrees(np.arccos(np.clip(u @ self.axis, -1, 1))):.3g}°)"
                )
            self.tilt_axis = u
        # e: the frame direction held along the target, the axis turned by −tilt about u, so
        # that the axis is the target turned by +tilt about u; (c₁, c₂, e) right-handed
        u, a = self.tilt_axis, self.axis
        e = np.cos(self.tilt) * a - np.sin(self.tilt) * np.cross(u, a)
        self._basis = np.ascontiguousarray(np.array([u, np.cross(e, u), e]))
        super().__init__(robot, 2, frame, offset, **kwargs)

    @abstractmethod
    def _target(self, motion: FrameMotion) -> DirectionMotion:
        """The target direction d at the evaluation."""

    def _rows(self, motion: FrameMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        phi, J, Jdot_v, margin = axis_alignment_terms(
            motion.rotation, self._basis, self._target(motion)
        )
        if not margin > MARGIN:
            raise OrientationSingular(
                f"the frame '{self.frame}' has its direction {self._basis[2].round(6).tolist()} "
                "opposite the target direction (1 + cos θ ≈ 0)",
                float(margin),
                "the alignment is measured on the branch along +d and is undefined at −d; "
                "start from a configuration closer to it (or give the opposite axis, e.g. "
                "'-z' for 'z')",
            )
        return phi, J, Jdot_v

    def _row_axes(self) -> np.ndarray:
        """Φ₁ turns about −c₂ and Φ₂ about c₁ (first order, in the frame's coordinates)."""
        return np.array([-self._basis[1], self._basis[0]])

    def _directions(self, motion: FrameMotion) -> tuple[np.ndarray, np.ndarray]:
        return motion.rotation.R @ self._basis[2], np.asarray(self._target(motion).d).copy()

    def alignment(self, q: np.ndarray) -> float:
        """cos θ (dimensionless) of the angle θ between the held direction and the target:
        1 on the constraint, and > 0 on its side of the branch."""
        motion = self._motion(self.robot.check_configuration(q), None)
        target = self._target(motion)
        return float((motion.rotation.R @ self._basis[2]) @ target.d)


class FixedAxis(_AxisOnTarget):
    r"""A tool axis along a fixed world direction (m = 2).

    .. math:: Φ = \frac{2}{1 + e^T d}\,(c_1^T d,\; c_2^T d), \qquad e = R a_f

    (the module docstring; dimensionless, 2 tan(θ/2) of the angle θ between the axis and d, θ
    [rad] to first order; zero only on the branch axis = +d).

    Args:
        robot: the arm.
        frame: the tool frame; the end effector by default.
        axis: the axis in the frame's coordinates: "x", "y", "z", "-x", "-y", "-z" or 3 numbers.
        direction: the world direction, likewise.
        independent_joints, branch_hint, rank_tolerance: see :class:`Constraint`.

    Raises:
        InvalidConstraint: an axis or direction that is not a non-zero 3-vector or axis name.
        FrameNotFound, TooManyConstraints: as for every constraint.
    """

    kind = "fixed-axis"

    def __init__(
        self,
        robot: Robot,
        frame: str | None,
        axis: Any,
        direction: Any,
        *,
        independent_joints: Sequence[str] | None = None,
        branch_hint: Any = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        self.direction = _direction(direction, "direction")
        zero = np.zeros(3)
        self._constant = DirectionMotion(self.direction, np.zeros((3, robot.nv)), zero, zero)
        super().__init__(
            robot,
            frame,
            axis,
            0.0,
            None,
            None,
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )

    def _target(self, motion: FrameMotion) -> DirectionMotion:
        return self._constant

    def compiled_part(self) -> OrientationParts | None:
        return self._compiled(FIXED_AXIS, triad=self._basis, direction=self.direction)

    def describe(self) -> dict[str, Any]:
        return self._describe(self.kind, axis=self.axis.tolist(), direction=self.direction.tolist())

    @classmethod
    def from_description(cls, robot: Robot, description: dict[str, Any]) -> FixedAxis:
        """Rebuild from :meth:`describe`'s output."""
        return cls(
            robot,
            description["frame"],
            description["axis"],
            description["direction"],
            independent_joints=description.get("independent_joints"),
        )


class AxisAlignment(_AxisOnTarget):
    r"""A tool axis along a surface's unit normal at the contact point, or at a fixed tilt
    from it (m = 2).

    With n = ∇φ(x)/‖∇φ(x)‖ at the contact point x (the frame origin plus ``offset``) and the
    frame direction held along n, e = R Rot(u, −tilt) a_f (so that the axis R a_f is n turned
    by ``tilt`` about the tilt axis R u_f):

    .. math:: Φ = \frac{2}{1 + e^T n}\,(c_1^T n,\; c_2^T n), \qquad c_1 = R u_f,\; c_2 = e × c_1,

    dimensionless, 2 tan(θ/2) of the angle θ between e and n, θ [rad] to first order. Zero only
    on the branch e = +n (n the surface's own normal ∇φ/‖∇φ‖: pass ``axis="-z"`` for a tool
    whose z axis points into the surface); undefined at e = −n. J̇_Φ v includes the normal's
    change along the point's motion, ṅ = P ∇²φ ẋ /‖∇φ‖ and its derivative
    (:func:`~constraints.orientation_kernels.unit_normal`). The tool's turn about n is free (it
    is one of the reduced coordinates).

    Args:
        robot: the arm.
        frame: the tool frame; the end effector by default.
        axis: the tool axis a_f in the frame's coordinates ("x", …, "-z" or 3 numbers).
        surface: the :class:`~constraints.surfaces.Surface` whose normal the axis follows.
        tilt: the angle between the axis and the normal [rad], |tilt| < π/2.
        tilt_axis: u_f, the frame direction the tilt turns about (perpendicular to ``axis``);
            by default the frame's coordinate axis least aligned with ``axis`` (x first on ties:
            x for axis z), made perpendicular to it.
        offset: the contact point in the frame's coordinates (3,) [m]; the origin by default.
        independent_joints, branch_hint, rank_tolerance: see :class:`Constraint`.

    Raises:
        InvalidConstraint: a bad axis, tilt, tilt axis or offset, or a surface that is not a
            :class:`~constraints.surfaces.Surface`.
        OrientationSingular: evaluated where ∇φ = 0 or with e = −n.
    """

    kind = "axis-alignment"

    def __init__(
        self,
        robot: Robot,
        frame: str | None,
        axis: Any,
        surface: Surface,
        tilt: float = 0.0,
        *,
        tilt_axis: Any = None,
        offset: Any = None,
        independent_joints: Sequence[str] | None = None,
        branch_hint: Any = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        self.surface = _surface(surface)
        super().__init__(
            robot,
            frame,
            axis,
            tilt,
            tilt_axis,
            offset,
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )

    @property
    def fixed_target(self) -> bool:  # type: ignore[override]
        return bool(self.surface.flat)

    def _target(self, motion: FrameMotion) -> DirectionMotion:
        return _normal_motion(self.surface, motion)

    def compiled_part(self) -> OrientationParts | None:
        return self._compiled(AXIS_ALIGNMENT, triad=self._basis, surface=self.surface)

    def describe(self) -> dict[str, Any]:
        return self._describe(
            self.kind,
            axis=self.axis.tolist(),
            surface=self.surface.describe(),
            tilt=self.tilt,
            tilt_axis=self.tilt_axis.tolist(),
        )

    @classmethod
    def from_description(cls, robot: Robot, description: dict[str, Any]) -> AxisAlignment:
        """Rebuild from :meth:`describe`'s output (analytic surfaces and expressions)."""
        return cls(
            robot,
            description["frame"],
            description["axis"],
            surface_from_description(description["surface"]),
            description.get("tilt", 0.0),
            tilt_axis=description.get("tilt_axis"),
            offset=description.get("offset"),
            independent_joints=description.get("independent_joints"),
        )


def _normal_motion(surface: Surface, motion: FrameMotion) -> DirectionMotion:
    """The surface's unit normal at the contact point and its motion."""
    x, xdot = motion.x, motion.xdot
    g = np.asarray(surface.gradient(x), dtype=float)
    H = np.ascontiguousarray(surface.hessian(x), dtype=float)
    third = surface.hessian_rate(x, xdot) @ xdot
    normal, size = unit_normal(g, H, third, motion.Jx, xdot, motion.x_bias)
    if not size > MARGIN:
        raise OrientationSingular(
            f"the surface's gradient vanishes at the contact point x = {np.round(x, 6).tolist()}",
            float(size),
            "its normal is undefined there (a sphere's or cylinder's centre); move the contact "
            "point off it",
        )
    return normal


class FixedOrientation(OrientationConstraint):
    r"""The frame's whole rotation held at a fixed R_d (m = 3).

    .. math:: Φ = \frac{2 \operatorname{vee}(E − E^T)}{1 + \operatorname{tr} E}
              = 2 \tan(θ/2)\, u, \qquad E = R_d^T R

    (the module docstring): dimensionless, θ [rad] to first order, zero only at R = R_d,
    undefined at θ = π; J_Φ = G(Φ) Rᵀ J_ω has full rank 3 wherever J_ω does.

    Args:
        robot: the arm.
        frame: the tool frame; the end effector by default.
        rotation: R_d (3, 3), world ← frame, a rotation matrix (within 1e-6; made exact).
        independent_joints, branch_hint, rank_tolerance: see :class:`Constraint`.

    Raises:
        InvalidConstraint: ``rotation`` is not a rotation matrix.
        OrientationSingular: evaluated with the frame turned by π from R_d.
    """

    kind = "fixed-orientation"

    def __init__(
        self,
        robot: Robot,
        frame: str | None,
        rotation: Any,
        *,
        independent_joints: Sequence[str] | None = None,
        branch_hint: Any = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        self.target = _rotation(rotation, "rotation")
        super().__init__(
            robot,
            3,
            frame,
            None,
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )
        zero = np.zeros(3)
        self._constant = RotationMotion(self.target, np.zeros((3, robot.nv)), zero, zero)

    def _rows(self, motion: FrameMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _orientation_rows(self, motion.rotation, self._constant)

    def compiled_part(self) -> OrientationParts | None:
        return self._compiled(FIXED_ORIENTATION, rotation=self.target)

    def _directions(self, motion: FrameMotion) -> tuple[np.ndarray, np.ndarray]:
        return motion.rotation.R[:, 2].copy(), self.target[:, 2].copy()

    def describe(self) -> dict[str, Any]:
        return self._describe(self.kind, rotation=self.target.tolist())

    @classmethod
    def from_description(cls, robot: Robot, description: dict[str, Any]) -> FixedOrientation:
        """Rebuild from :meth:`describe`'s output."""
        return cls(
            robot,
            description["frame"],
            description["rotation"],
            independent_joints=description.get("independent_joints"),
        )


def _orientation_rows(
    constraint: OrientationConstraint, tool: RotationMotion, target: RotationMotion
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    phi, J, Jdot_v, margin = orientation_terms(tool, target)
    if not margin > MARGIN:
        raise OrientationSingular(
            f"the frame '{constraint.frame}' is turned by π from its target rotation "
            "(1 + tr E ≈ 0)",
            float(margin),
            "the rotation error 2 tan(θ/2) u is undefined at θ = π; start from a "
            "configuration closer to the target",
        )
    return phi, J, Jdot_v


class SurfaceOrientation(OrientationConstraint):
    r"""The frame's rotation follows the surface's tangent frame at the contact point (m = 3).

    The tangent frame F = [t₁ t₂ n] at the contact point x: n = ∇φ/‖∇φ‖, t₁ the world
    ``reference`` direction projected onto the tangent plane, t₂ = n × t₁
    (:func:`~constraints.orientation_kernels.tangent_frame`). The frame's rotation is held at
    R_d = F R_o (R_o = ``rotation``, the tool in the tangent frame; identity: the tool's z along
    n, its x along t₁), measured as :class:`FixedOrientation` does:

    .. math:: Φ = \frac{2 \operatorname{vee}(E − E^T)}{1 + \operatorname{tr} E}, \qquad
              E = R_d(x)^T R,

    with R_d's angular velocity ω_F = J_F v and acceleration (through ṅ, n̈: the surface's
    curvature along the point's motion) in J_Φ and J̇_Φ v. Dimensionless, θ [rad] to first order,
    zero only at R = R_d; undefined at θ = π and where ``reference`` is along n.

    Args:
        robot: the arm.
        frame: the tool frame; the end effector by default.
        surface: the :class:`~constraints.surfaces.Surface`.
        reference: the world direction that fixes t₁ ("x", …, or 3 numbers); (1, 0, 0) by
            default.
        rotation: R_o (3, 3), the frame in the tangent frame; identity by default.
        offset: the contact point in the frame's coordinates (3,) [m]; the origin by default.
        independent_joints, branch_hint, rank_tolerance: see :class:`Constraint`.

    Raises:
        InvalidConstraint: a bad surface, reference, rotation or offset.
        OrientationSingular: evaluated at θ = π, where ∇φ = 0 or with ``reference`` along n.
    """

    kind = "surface-orientation"

    def __init__(
        self,
        robot: Robot,
        frame: str | None,
        surface: Surface,
        reference: Any = "x",
        rotation: Any = None,
        *,
        offset: Any = None,
        independent_joints: Sequence[str] | None = None,
        branch_hint: Any = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        self.surface = _surface(surface)
        self.reference = _direction(reference, "reference")
        self.relative = np.eye(3) if rotation is None else _rotation(rotation, "rotation")
        super().__init__(
            robot,
            3,
            frame,
            offset,
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )

    @property
    def fixed_target(self) -> bool:  # type: ignore[override]
        return bool(self.surface.flat)

    def target_frame(self, q: np.ndarray) -> np.ndarray:
        """R_d = F(x) R_o (3, 3) at q."""
        motion = self._motion(self.robot.check_configuration(q), None)
        return self._target(motion).R

    def _target(self, motion: FrameMotion) -> RotationMotion:
        frame, rho = tangent_frame(_normal_motion(self.surface, motion), self.reference)
        if not rho > MARGIN:
            raise OrientationSingular(
                f"the reference direction {self.reference.round(6).tolist()} is along the "
                f"surface's normal at x = {np.round(motion.x, 6).tolist()}",
                float(rho),
                "the tangent frame is undefined there; give a reference direction that stays "
                "off the normal over the motion",
            )
        return frame._replace(R=frame.R @ self.relative)

    def _rows(self, motion: FrameMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _orientation_rows(self, motion.rotation, self._target(motion))

    def compiled_part(self) -> OrientationParts | None:
        return self._compiled(
            SURFACE_ORIENTATION,
            rotation=self.relative,
            direction=self.reference,
            surface=self.surface,
        )

    def _directions(self, motion: FrameMotion) -> tuple[np.ndarray, np.ndarray]:
        return motion.rotation.R[:, 2].copy(), self._target(motion).R[:, 2].copy()

    def describe(self) -> dict[str, Any]:
        return self._describe(
            self.kind,
            surface=self.surface.describe(),
            reference=self.reference.tolist(),
            rotation=self.relative.tolist(),
        )

    @classmethod
    def from_description(cls, robot: Robot, description: dict[str, Any]) -> SurfaceOrientation:
        """Rebuild from :meth:`describe`'s output (analytic surfaces and expressions)."""
        return cls(
            robot,
            description["frame"],
            surface_from_description(description["surface"]),
            description.get("reference", "x"),
            description.get("rotation"),
            offset=description.get("offset"),
            independent_joints=description.get("independent_joints"),
        )
