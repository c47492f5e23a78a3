r"""A point of the arm held on one or several surfaces: Φ_i(q) = φ_i(x(q)).

With x(q) the world position of the constrained point, J_x its linear Jacobian and H_i the
Hessian of φ_i,

.. math::

    J_{Φ,i} = ∇φ_i(x)^T J_x, \qquad
    \dot J_{Φ,i} v = ∇φ_i(x)^T \dot J_x v + \dot x^T H_i \dot x .
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from constraints.constraint import ConstrainedTerms, Constraint, ConstraintRow
from constraints.exceptions import InvalidConstraint, RedundantConstraints
from constraints.kernels import PointSurfaces, surface_normals, surface_terms
from constraints.surfaces import Cylinder, Plane, Sphere, Surface, surface_from_description
from robots import PointDynamics, Robot

__all__ = ["SurfaceConstraint"]


def _offset(value: Any) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = np.full(0, np.nan)
    if array.shape not in ((3,), (3, 1), (1, 3)) or not np.isfinite(array).all():
        raise InvalidConstraint(
            "offset must be 3 finite numbers, the constrained point in the frame's coordinates "
            f"[m] (e.g. [0, 0, 0.05]); got {value!r}"
        )
    return array.reshape(3)


def _same(a: Surface, b: Surface, tolerance: float = 1e-9) -> bool:
    """Whether two analytic surfaces are the same set of points."""
    if isinstance(a, Sphere) and isinstance(b, Sphere):
        return bool(
            np.allclose(a.center, b.center, atol=tolerance)
            and abs(a.radius - b.radius) <= tolerance
        )
    if isinstance(a, Cylinder) and isinstance(b, Cylinder):
        parallel = abs(abs(float(a.axis @ b.axis)) - 1.0) <= tolerance
        d = b.point - a.point
        gap = d - float(d @ a.axis) * a.axis
        return bool(
            parallel
            and float(np.linalg.norm(gap)) <= tolerance
            and abs(a.radius - b.radius) <= tolerance
        )
    return False


def _check_distinct(surfaces: Sequence[Surface], tolerance: float = 1e-9) -> None:
    """Refuse surfaces that repeat one another or have no common point (see the class)."""
    for i, a in enumerate(surfaces):
        for j in range(i + 1, len(surfaces)):
            if _same(a, surfaces[j], tolerance):
                raise RedundantConstraints(
                    f"surfaces #{i + 1} and #{j + 1} are the same {type(a).__name__.lower()} "
                    f"({a.describe()}): the constraints are redundant (J_Φ has rank "
                    f"{len(surfaces) - 1} < m = {len(surfaces)} everywhere); give it once"
                )
    planes = [(i, s) for i, s in enumerate(surfaces) if isinstance(s, Plane)]
    if len(planes) < 2:
        return
    normals = np.array([plane.normal for _, plane in planes])
    offsets = np.array([float(plane.normal @ plane.point) for _, plane in planes])
    rank = int(np.linalg.matrix_rank(normals, tol=tolerance))
    if rank == len(planes):
        return
    labels = ", ".join(f"#{i + 1}" for i, _ in planes)
    solution, *_ = np.linalg.lstsq(normals, offsets, rcond=None)
    if float(np.abs(normals @ solution - offsets).max()) > 1e-9:
        raise RedundantConstraints(
            f"the planes {labels} have no common point (their normals span only {rank} "
            "dimension(s), and the planes are parallel but apart): no configuration satisfies "
            "them all; move or drop one"
        )
    for left in range(len(planes)):  # name the pair when two of them coincide
        for right in range(left + 1, len(planes)):
            (i, first), (j, second) = planes[left], planes[right]
            if abs(abs(float(first.normal @ second.normal)) - 1.0) <= tolerance:
                raise RedundantConstraints(
                    f"surfaces #{i + 1} and #{j + 1} are the same plane (normals "
                    f"{np.round(first.normal, 6).tolist()} and "
                    f"{np.round(second.normal, 6).tolist()}, both through "
                    f"{np.round(first.point, 6).tolist()}): the constraints are redundant "
                    f"(J_Φ has rank {len(surfaces) - 1} < m = {len(surfaces)} everywhere); "
                    "give the plane once"
                )
    raise RedundantConstraints(
        f"the planes {labels} are redundant: their normals span only {rank} dimension(s) and "
        f"they meet in a common {'line' if rank == 2 else 'plane'}, so J_Φ has rank below "
        f"m = {len(surfaces)} everywhere; keep {rank} of them"
    )


class SurfaceConstraint(Constraint):
    """The constrained point of ``frame`` (plus ``offset``) stays on every fixed surface given
    (moving ones: :class:`~constraints.moving_constraint.MovingSurfaceConstraint`).

    Args:
        robot: the arm.
        surfaces: one :class:`~constraints.surfaces.Surface` or several (m = their number; two
            planes make a line).
        frame: frame of the constrained point; the robot's end effector by default.
        offset: the point in the frame's coordinates (3,) [m]; the frame origin by default.
        independent_joints, branch_hint, rank_tolerance: see :class:`Constraint`.

    Raises:
        FrameNotFound: unknown frame (the message lists the frames).
        TooManyConstraints: more surfaces than degrees of freedom.
        InvalidConstraint: an offset that is not 3 finite numbers, or no surfaces.
        RedundantConstraints: surfaces that repeat one another (two identical or coincident
            planes, planes through one line) or have no common point (parallel planes): J_Φ
            would have rank below m everywhere, which no branch hint can mend.
    """

    accepts_moving: bool = False
    """Whether the class holds a :class:`~constraints.moving_surface.MovingSurface`."""

    def __init__(
        self,
        robot: Robot,
        surfaces: Surface | Sequence[Surface],
        frame: str | None = None,
        offset: Any = None,
        *,
        independent_joints: Sequence[str] | None = None,
        branch_hint: Any = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        self.surfaces: tuple[Surface, ...] = (
            (surfaces,) if isinstance(surfaces, Surface) else tuple(surfaces)
        )
        if not self.surfaces or not all(isinstance(s, Surface) for s in self.surfaces):
            raise InvalidConstraint(
                f"surfaces must be one Surface or a non-empty list of Surface objects (Plane, "
                f"Sphere, Cylinder, ImplicitSurface); got {surfaces!r}"
            )
        if not self.accepts_moving and any(s.moving for s in self.surfaces):
            raise InvalidConstraint(
                "a MovingSurface depends on time, which a SurfaceConstraint ignores: hold it "
                "with constraints.MovingSurfaceConstraint(robot, surfaces, frame, offset)"
            )
        self.frame = robot.ee_frame if frame is None else frame
        robot.frame_id(self.frame)
        self.offset = None if offset is None else _offset(offset)
        super().__init__(
            robot,
            len(self.surfaces),
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )
        _check_distinct(self.surfaces)  # after the count: too many surfaces is said first
        self._geometry = self.compiled_geometry()

    def point(self, q: np.ndarray) -> np.ndarray:
        """World position of the constrained point (3,) [m]."""
        return self.robot.frame_position(q, self.frame, self.offset)

    def phi(self, q: np.ndarray) -> np.ndarray:
        x = self.point(q)
        return np.array([surface.value(x) for surface in self.surfaces])

    def _gradients(self, x: np.ndarray) -> np.ndarray:
        return np.array([surface.gradient(x) for surface in self.surfaces])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.phi_and_jacobian(self.robot.check_configuration(q))[1]

    def phi_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, Jx = self.robot.point_position_and_jacobian(q, self.frame, self.offset)
        if len(self.surfaces) == 1:
            surface = self.surfaces[0]
            return np.array([surface.value(x)]), (surface.gradient(x) @ Jx)[None, :]
        phi = np.array([s.value(x) for s in self.surfaces])
        return phi, self._gradients(x) @ Jx

    def jacobians(self, configurations: np.ndarray) -> np.ndarray:
        robot, frame, offset = self.robot, self.frame, self.offset
        points = [robot.point_position_and_jacobian(q, frame, offset) for q in configurations]
        if len(points) == 0:
            return np.zeros((0, self.m, robot.nv))
        Jx = np.array([jacobian for _, jacobian in points])
        if len(self.surfaces) == 1 and self.surfaces[0].flat:
            gradient = self.surfaces[0].gradient(points[0][0])
            return np.einsum("i,kin->kn", gradient, Jx)[:, None, :]
        gradients = np.array([self._gradients(x) for x, _ in points])
        return np.einsum("kmi,kin->kmn", gradients, Jx)

    def jacobian_dot_times_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        robot = self.robot
        return self._compute_terms(robot.check_configuration(q), robot.check_velocity(v)).Jdot_v

    def jacobian_time_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        robot = self.robot
        q, v = robot.check_configuration(q), robot.check_velocity(v)
        x = self.point(q)
        Jx = robot.frame_jacobian(q, self.frame, self.offset)
        Jx_dot = robot.frame_jacobian_time_variation(q, v, self.frame, self.offset)
        xdot = Jx @ v
        curvature = np.array([xdot @ s.hessian(x) for s in self.surfaces]) @ Jx
        return self._gradients(x) @ Jx_dot + curvature

    def compiled_geometry(self) -> PointSurfaces | None:
        """The point and its surfaces as a record for compiled code, or None where a surface
        has no compiled form (an :class:`~constraints.surfaces.ImplicitSurface`)."""
        forms = [surface.compiled_form() for surface in self.surfaces]
        if any(form is None for form in forms):
            return None
        return PointSurfaces(
            self.robot.frame_id(self.frame),
            np.zeros(3) if self.offset is None else self.offset.copy(),
            self.offset is not None,
            np.array([form[0] for form in forms], dtype=np.int64),  # type: ignore[index]
            np.array([form[1] for form in forms]),  # type: ignore[index]
        )

    def _compute_terms(self, q: np.ndarray, v: np.ndarray) -> ConstrainedTerms:
        point = self.robot.point_dynamics(q, v, self.frame, self.offset)
        x, Jx, acceleration = point.position, point.jacobian, point.acceleration_bias
        geometry = self._geometry
        if geometry is not None:
            phi, J, Jdot_v = surface_terms(geometry.kinds, geometry.params, x, Jx, acceleration, v)
            normals = surface_normals(geometry.kinds, geometry.params, x)
            return ConstrainedTerms(
                point.M, point.M_inv, point.bias, phi, J, Jdot_v, x, Jx, acceleration, normals
            )
        xdot = Jx @ v
        gradients = self._gradients(x)
        phi = np.array([s.value(x) for s in self.surfaces])
        curvatures = np.array([0.0 if s.flat else s.curvature(x, xdot) for s in self.surfaces])
        return self._rows_terms(point, phi, gradients, curvatures)

    @staticmethod
    def _rows_terms(
        point: PointDynamics,
        phi: np.ndarray,
        gradients: np.ndarray,
        curvatures: np.ndarray,
        phi_t: np.ndarray | None = None,
    ) -> ConstrainedTerms:
        """The terms of the point's rows from Φ (m,), ∇φ_i (m, 3) and the rest of each Φ̈_i at
        zero q̈ beyond ∇φ_i J̇_x v (m,) [m/s²]: J_Φ = ∇φ J_x, J̇_Φ v = ∇φ J̇_x v + that rest."""
        x, Jx, acceleration = point.position, point.jacobian, point.acceleration_bias
        return ConstrainedTerms(
            point.M,
            point.M_inv,
            point.bias,
            phi,
            gradients @ Jx,
            gradients @ acceleration + curvatures,
            x,
            Jx,
            acceleration,
            gradients,
            phi_t,
        )

    def row_meanings(self) -> tuple[ConstraintRow, ...]:
        """One force row [N] per surface (along ∇φ, exactly for a unit gradient)."""
        rows = []
        for surface in self.surfaces:
            try:
                name = str(surface.describe().get("kind", "surface"))
            except (AttributeError, TypeError, ValueError):  # a user's implicit surface
                name = type(surface).__name__.lower()
            rows.append(
                ConstraintRow(
                    0, "surface", "force", "N", self.frame, None, f"{name} on {self.frame}"
                )
            )
        return tuple(rows)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "surface",
            "robot": self.robot.name,
            "frame": self.frame,
            "offset": None if self.offset is None else self.offset.tolist(),
            "surfaces": [surface.describe() for surface in self.surfaces],
            "independent_joints": self.chosen_independent_joints,
        }

    @classmethod
    def from_description(cls, robot: Robot, description: dict[str, Any]) -> SurfaceConstraint:
        """Rebuild a constraint from :meth:`describe`'s output (analytic surfaces only)."""
        return cls(
            robot,
            [surface_from_description(s) for s in description["surfaces"]],
            description["frame"],
            description.get("offset"),
            independent_joints=description.get("independent_joints"),
        )
