r"""Several constraints on one arm held at once, as one constraint.

With parts Φ₁ (m₁), …, Φ_p (m_p) on the same arm,

.. math:: Φ = (Φ_1, …, Φ_p) ∈ \mathbb{R}^m, \quad J_Φ = \begin{bmatrix} J_1 \\ ⋮ \\ J_p
          \end{bmatrix}, \quad \dot J_Φ v = (\dot J_1 v, …, \dot J_p v), \quad m = Σ m_i,

and one tangent basis L (J_Φ L = 0), projection and reduced model on them (the base class), as
for the surfaces of one :class:`~constraints.surface_constraint.SurfaceConstraint`. A pad held
flat on a table is ``CombinedConstraint([SurfaceConstraint(arm, table, frame),
AxisAlignment(arm, frame, "-z", table)])``: m = 1 + 2.

Its compiled form (:func:`compiled_geometry`, evaluated by :func:`geometry_terms`) holds the
surfaces on one point of a frame and the orientation parts on that frame's rotation in one
record type, whatever the kinds and their number: the compiled step compiles once for them all.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints.constraint import ConstrainedTerms, Constraint, ConstraintRow
from constraints.exceptions import InvalidConstraint, RedundantConstraints
from constraints.kernels import SURFACE_PARAMETERS, PointSurfaces, surface_normals, surface_terms
from constraints.linalg import mv
from constraints.moving_constraint import MovingSurfaceConstraint
from constraints.orientation import (
    AxisAlignment,
    FixedAxis,
    FixedOrientation,
    OrientationConstraint,
    SurfaceOrientation,
)
from constraints.orientation_kernels import (
    OrientationParts,
    frame_rotation_motion,
    orientation_part_terms,
)
from constraints.surface_constraint import SurfaceConstraint, _check_distinct
from robots import Robot
from robots.robot import frame_kinematics, point_kinematics

__all__ = [
    "CombinedConstraint",
    "ConstraintGeometry",
    "compiled_geometry",
    "constraint_from_description",
    "geometry_terms",
    "tool_point",
]


def _flatten(parts: Sequence[Constraint]) -> list[Constraint]:
    flat: list[Constraint] = []
    for part in parts:
        flat.extend(part.parts if isinstance(part, CombinedConstraint) else (part,))
    return flat


def _point_of(part: SurfaceConstraint) -> tuple[str, tuple[float, ...] | None]:
    """(frame, offset) of a surface part's constrained point."""
    return part.frame, None if part.offset is None else tuple(part.offset.tolist())


def _without_partition(description: dict[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in description.items() if key != "independent_joints"}


class CombinedConstraint(Constraint):
    """The parts' constraints all at once (see the module docstring).

    Args:
        parts: constraints on one :class:`~robots.Robot` object: surfaces
            (:class:`~constraints.surface_constraint.SurfaceConstraint`), orientations
            (:mod:`constraints.orientation`), joint-space constraints; a
            :class:`CombinedConstraint` among them is flattened. Their rows keep this order.
        independent_joints, branch_hint, rank_tolerance: see :class:`Constraint`, for the
            combined m rows (the parts' own partitions and hints are not used).

    The constrained point of the terms (x, J_x, J̇_x v, and ∇φ per row, zero on the rows that
    are not a surface's) is the surfaces' point, where every surface part holds the same point
    of the same frame; otherwise the terms have no point (a plant then reports no contact force,
    and the dynamics residual uses J_Φᵀ λ).

    Raises:
        InvalidConstraint: no parts, a part that is not a Constraint, or parts on different
            robot objects.
        RedundantConstraints: a part given twice, surfaces on one point that repeat one another
            (as :class:`~constraints.surface_constraint.SurfaceConstraint` refuses them), or
            more than 3 rows with constant targets (fixed axes and rotations, planes' normals)
            on one frame: J_Φ would have rank below m everywhere.
        TooManyConstraints: m ≥ nv.
    """

    kind = "combined"

    def __init__(
        self,
        parts: Sequence[Constraint],
        *,
        independent_joints: Sequence[str] | None = None,
        branch_hint: Any = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        if isinstance(parts, Constraint) or not all(isinstance(p, Constraint) for p in parts):
            raise InvalidConstraint(
                "parts must be a list of Constraint objects (SurfaceConstraint, AxisAlignment, "
                f"FixedOrientation, …); got {parts!r}"
            )
        self.parts: tuple[Constraint, ...] = tuple(_flatten(parts))
        if not self.parts:
            raise InvalidConstraint("parts must be a non-empty list of Constraint objects")
        moving = [i + 1 for i, p in enumerate(self.parts) if p.time_dependent]
        if moving:
            raise InvalidConstraint(
                f"part(s) {moving} depend on time (a moving surface), which a "
                "CombinedConstraint does not take yet: hold a moving surface alone, with "
                "MovingSurfaceConstraint"
            )
        robot = self.parts[0].robot
        others = [i + 1 for i, p in enumerate(self.parts) if p.robot is not robot]
        if others:
            raise InvalidConstraint(
                f"every part must be on the same Robot object; part(s) {others} are on another "
                f"(of '{self.parts[others[0] - 1].robot.name}' against '{robot.name}'): build "
                "all of them on one robots.load(...)"
            )
        super().__init__(
            robot,
            sum(p.m for p in self.parts),
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )
        self._check_redundancy()
        bounds = np.cumsum([0] + [p.m for p in self.parts])
        self._slices = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        surfaces = [i for i, p in enumerate(self.parts) if isinstance(p, SurfaceConstraint)]
        points = {_point_of(self.parts[i]) for i in surfaces}  # type: ignore[arg-type]
        self._point_parts = surfaces if len(points) == 1 else []
        self._point: SurfaceConstraint | None = None
        if self._point_parts:
            first: SurfaceConstraint = self.parts[self._point_parts[0]]  # type: ignore[assignment]
            self._point = SurfaceConstraint(
                robot,
                [s for i in self._point_parts for s in self.parts[i].surfaces],  # type: ignore[attr-defined]
                first.frame,
                first.offset,
            )

    @property
    def slices(self) -> tuple[slice, ...]:
        """The rows of each part in Φ, in the parts' order."""
        return tuple(self._slices)

    @property
    def point_rows(self) -> np.ndarray:
        """The rows (int) of the surfaces on the constrained point (empty where the surface
        parts hold no common point); the others are orientations or joint-space rows."""
        rows = [np.arange(self._slices[i].start, self._slices[i].stop) for i in self._point_parts]
        return np.concatenate(rows) if rows else np.zeros(0, dtype=int)

    def point_surfaces(self) -> SurfaceConstraint | None:
        """The surfaces on the constrained point as one
        :class:`~constraints.surface_constraint.SurfaceConstraint` (its rows are
        :attr:`point_rows`, in order), for what reads a point's surfaces (figures, the viewer);
        None where there is no such point."""
        return self._point

    def row_meanings(self) -> tuple[ConstraintRow, ...]:
        """The parts' rows in order, each with its part's index."""
        return tuple(
            row._replace(part=i) for i, part in enumerate(self.parts) for row in part.row_meanings()
        )

    def _check_redundancy(self) -> None:
        described = [_without_partition(p.describe()) for p in self.parts]
        for i, a in enumerate(described):
            for j in range(i + 1, len(described)):
                if a == described[j]:
                    raise RedundantConstraints(
                        f"parts #{i + 1} and #{j + 1} are the same {a.get('kind')} constraint: "
                        f"the rows repeat (J_Φ has rank below m = {self.m} everywhere); give it "
                        "once"
                    )
        by_point: dict[tuple[str, Any], list[Any]] = {}
        for part in self.parts:
            if isinstance(part, SurfaceConstraint):
                by_point.setdefault(_point_of(part), []).extend(part.surfaces)
        for surfaces in by_point.values():
            _check_distinct(surfaces)
        fixed: dict[str, int] = {}
        for part in self.parts:
            if isinstance(part, OrientationConstraint) and part.fixed_target:
                fixed[part.frame] = fixed.get(part.frame, 0) + part.m
        for frame, rows in fixed.items():
            if rows > 3:
                raise RedundantConstraints(
                    f"{rows} rows on the rotation of frame '{frame}' with constant targets "
                    "(fixed axes and rotations, planes' normals): they all lie in the span of "
                    "the frame's 3 angular velocities, so J_Φ has rank below m everywhere; "
                    "keep at most 3 (one FixedOrientation, or one axis)"
                )

    # --------------------------------------------------------------------------- primitives
    def phi(self, q: np.ndarray) -> np.ndarray:
        return np.concatenate([part.phi(q) for part in self.parts])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return np.vstack([part.jacobian(q) for part in self.parts])

    def phi_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pairs = [part.phi_and_jacobian(q) for part in self.parts]
        return np.concatenate([p for p, _ in pairs]), np.vstack([J for _, J in pairs])

    def jacobian_dot_times_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.concatenate([part.jacobian_dot_times_v(q, v) for part in self.parts])

    def jacobians(self, configurations: np.ndarray) -> np.ndarray:
        """J_Φ (N, m, nv) at every configuration (N, nq): one kinematics pass and the compiled
        rows (:func:`geometry_terms`) per configuration where the parts have a compiled form
        (a run's reference check reads every tenth sample), else the parts' own."""
        geometry = compiled_geometry(self)
        if geometry is None:
            return super().jacobians(configurations)
        robot = self.robot
        views = robot.views(geometry.frame_id)
        zero_6, zero_v = np.zeros(6), np.zeros(robot.nv)
        out = np.empty((len(configurations), self.m, robot.nv))
        for k, q in enumerate(configurations):
            robot.compute_kinematics(robot.check_configuration(q))
            placement, J6 = frame_kinematics(views)
            out[k] = geometry_terms(geometry, placement, J6, zero_6, zero_6, zero_v)[1]
        return out

    def jacobian_time_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.vstack([part.jacobian_time_derivative(q, v) for part in self.parts])

    def _compute_terms(self, q: np.ndarray, v: np.ndarray) -> ConstrainedTerms:
        terms = [part._compute_terms(q, v) for part in self.parts]
        first = terms[0]
        phi = np.concatenate([t.phi for t in terms])
        J = np.vstack([t.J for t in terms])
        Jdot_v = np.concatenate([t.Jdot_v for t in terms])
        if not self._point_parts:
            return ConstrainedTerms(first.M, first.M_inv, first.bias, phi, J, Jdot_v)
        point = terms[self._point_parts[0]]
        normals = np.zeros((self.m, 3))
        for i in self._point_parts:
            normals[self._slices[i]] = terms[i].normals
        return ConstrainedTerms(
            first.M,
            first.M_inv,
            first.bias,
            phi,
            J,
            Jdot_v,
            point.x,
            point.point_jacobian,
            point.point_bias,
            normals,
        )

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "robot": self.robot.name,
            "parts": [part.describe() for part in self.parts],
            "independent_joints": self.chosen_independent_joints,
        }

    @classmethod
    def from_description(cls, robot: Robot, description: dict[str, Any]) -> CombinedConstraint:
        """Rebuild from :meth:`describe`'s output (see :func:`constraint_from_description`)."""
        return cls(
            [constraint_from_description(robot, part) for part in description["parts"]],
            independent_joints=description.get("independent_joints"),
        )


def tool_point(constraint: Constraint) -> tuple[SurfaceConstraint, np.ndarray]:
    """The surfaces of a constraint's tool point, and the rows (int) that are not theirs:
    (the constraint itself, none) for a :class:`~constraints.surface_constraint.
    SurfaceConstraint`; for a :class:`CombinedConstraint`, its point's surfaces
    (:meth:`~CombinedConstraint.point_surfaces`) and its other rows (an orientation's).

    Raises:
        InvalidConstraint: a constraint that holds no point on a surface (an orientation
            alone, surfaces on two points, joint-space rows).
    """
    if isinstance(constraint, SurfaceConstraint):
        return constraint, np.zeros(0, dtype=int)
    point = constraint.point_surfaces() if isinstance(constraint, CombinedConstraint) else None
    if point is None:
        raise InvalidConstraint(
            f"a {type(constraint).__name__} holds no point on a surface, and a path, a push or "
            "a tool-point error is the tool point's on its surfaces; give the point's surfaces "
            "with it (CombinedConstraint([SurfaceConstraint(...), AxisAlignment(...)]))"
        )
    others = np.setdiff1d(np.arange(constraint.m), constraint.point_rows)  # type: ignore[attr-defined]
    return point, others


_KINDS: dict[str, Any] = {
    kind.kind: kind
    for kind in (
        AxisAlignment,
        CombinedConstraint,
        FixedAxis,
        FixedOrientation,
        MovingSurfaceConstraint,
        SurfaceOrientation,
    )
}


def constraint_from_description(robot: Robot, description: dict[str, Any]) -> Constraint:
    """Rebuild a constraint from its ``describe()`` output, whatever its kind: surfaces (analytic
    or expressions), orientations, and combinations of them.

    Raises:
        InvalidConstraint: a kind that cannot be rebuilt from data (a joint-space constraint is
            Python code) or that is unknown.
    """
    kind = description.get("kind")
    if kind == "surface":
        return SurfaceConstraint.from_description(robot, description)
    if kind in _KINDS:
        return _KINDS[kind].from_description(robot, description)  # type: ignore[no-any-return]
    raise InvalidConstraint(
        f"a constraint of kind {kind!r} cannot be rebuilt from its description (known: "
        f"surface, {', '.join(sorted(_KINDS))}; a joint-space constraint is Python code: pass "
        "it explicitly)"
    )


# ------------------------------------------------------------------------ the compiled form
class ConstraintGeometry(NamedTuple):
    """A constraint's rows on one frame as compiled code evaluates them
    (:func:`geometry_terms`): surfaces on one point of the frame and orientation parts on its
    rotation, in any order and number (one record type for every combination)."""

    frame_id: int
    """Pinocchio id of the frame."""
    point: PointSurfaces
    """The point and its m_s surfaces (none for orientation parts alone)."""
    surface_rows: np.ndarray
    """The surfaces' rows in Φ (m_s,) int64."""
    orientations: OrientationParts
    """The p orientation parts."""
    orientation_rows: np.ndarray
    """Each part's first row in Φ (p,) int64 (2 or 3 rows by its kind)."""
    m: int
    """The number of rows."""
    has_point: bool
    """Whether there are surfaces (else the terms' point is zeros, as the object API's)."""


def _no_orientations() -> OrientationParts:
    return OrientationParts(
        np.zeros(0, dtype=np.int64),
        np.zeros((0, 3, 3)),
        np.zeros((0, 3, 3)),
        np.zeros((0, 3)),
        np.zeros(0, dtype=np.int64),
        np.zeros((0, SURFACE_PARAMETERS)),
        np.zeros((0, 3)),
        np.zeros(0, dtype=bool),
    )


def empty_geometry() -> ConstraintGeometry:
    """A :class:`ConstraintGeometry` of no rows: its numba type is every geometry's."""
    point = PointSurfaces(0, np.zeros(3), False, np.zeros(0, dtype=np.int64), np.zeros((0, 13)))
    no_rows = np.zeros(0, dtype=np.int64)
    return ConstraintGeometry(0, point, no_rows, _no_orientations(), no_rows.copy(), 0, False)


def compiled_geometry(constraint: Constraint) -> ConstraintGeometry | None:
    """The constraint's :class:`ConstraintGeometry`, or None where it has no compiled form: a
    part that is neither a surface constraint with compiled surfaces nor an orientation with a
    compiled form (a joint-space constraint, an implicit surface, a kind or a subclass of
    one's own), surfaces on two points, or parts on two frames. A
    :class:`CombinedConstraint` subclassed elsewhere has none either (it may change the
    rows)."""
    if isinstance(constraint, CombinedConstraint):
        if type(constraint).__module__ != __name__:
            return None
        parts: Sequence[Constraint] = constraint.parts
    else:
        parts = (constraint,)
    frames, points = set(), set()
    surfaces: list[PointSurfaces] = []
    orientations: list[OrientationParts] = []
    surface_rows: list[int] = []
    orientation_rows: list[int] = []
    row = 0
    for part in parts:
        if isinstance(part, SurfaceConstraint):
            point = part.compiled_geometry()
            if point is None:
                return None
            surfaces.append(point)
            surface_rows.extend(range(row, row + part.m))
            points.add(_point_of(part))
        elif isinstance(part, OrientationConstraint):
            record = part.compiled_part()
            if record is None:
                return None
            orientations.append(record)
            orientation_rows.append(row)
        else:
            return None
        frames.add(part.frame)  # type: ignore[attr-defined]
        row += part.m
    if len(frames) != 1 or len(points) > 1:
        return None
    frame_id = constraint.robot.frame_id(frames.pop())
    if surfaces:
        first = surfaces[0]
        point = first._replace(
            kinds=np.concatenate([s.kinds for s in surfaces]),
            params=np.concatenate([s.params for s in surfaces]),
        )
    else:
        point = PointSurfaces(
            frame_id, np.zeros(3), False, np.zeros(0, dtype=np.int64), np.zeros((0, 13))
        )
    if orientations:
        fields = OrientationParts._fields
        parts_record = OrientationParts(
            *(np.concatenate([getattr(o, f) for o in orientations]) for f in fields)
        )
    else:
        parts_record = _no_orientations()
    return ConstraintGeometry(
        frame_id,
        point,
        np.array(surface_rows, dtype=np.int64),
        parts_record,
        np.array(orientation_rows, dtype=np.int64),
        row,
        bool(surfaces),
    )


@njit(cache=True, inline="always")
def _same_point(point: PointSurfaces, parts: OrientationParts, i: int) -> bool:
    """Whether orientation part i reads its target at the surfaces' point."""
    if parts.has_offset[i] != point.has_offset:
        return False
    offset = parts.offsets[i]
    return (
        offset[0] == point.offset[0]
        and offset[1] == point.offset[1]
        and (offset[2] == point.offset[2])
    )


@njit(cache=True)
def geometry_terms(
    geometry: ConstraintGeometry,
    placement: np.ndarray,
    J6: np.ndarray,
    acceleration: np.ndarray,
    velocity: np.ndarray,
    v: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Φ (m,), J_Φ (m, nv), J̇_Φ v (m,) of the constraint, its point x (3,) [m], J_x (3, nv),
    J̇_x v (3,) [m/s²] and ∇φ per row (m, 3) (zero on the orientation rows), from the frame's
    placement (4, 4), world-aligned Jacobian J_6 (6, nv), classical acceleration at zero q̈
    (6,) and velocity (6,) (:func:`robots.robot.frame_state`), at the joint velocity v (nv,).

    The surfaces' rows are :func:`constraints.kernels.surface_terms`, the orientation parts'
    :func:`constraints.orientation_kernels.orientation_part_terms`, each in its rows; with no
    orientation part the surfaces' arrays themselves. NaN rows where an orientation's measure
    is undefined."""
    point = geometry.point
    x, Jx, x_bias = point_kinematics(
        placement, J6, acceleration, velocity, point.offset, point.has_offset
    )
    phi_s, J_s, Jdot_s = surface_terms(point.kinds, point.params, x, Jx, x_bias, v)
    normals_s = surface_normals(point.kinds, point.params, x)
    parts = geometry.orientations
    if parts.kinds.shape[0] == 0:
        return phi_s, J_s, Jdot_s, x, Jx, x_bias, normals_s
    m, nv = geometry.m, J6.shape[1]
    phi, J, Jdot_v, normals = np.empty(m), np.empty((m, nv)), np.empty(m), np.zeros((m, 3))
    for i in range(geometry.surface_rows.shape[0]):
        r = geometry.surface_rows[i]
        phi[r], Jdot_v[r] = phi_s[i], Jdot_s[i]
        for j in range(nv):
            J[r, j] = J_s[i, j]
        for j in range(3):
            normals[r, j] = normals_s[i, j]
    tool = frame_rotation_motion(placement, J6, acceleration, velocity)
    xdot = mv(Jx, v)
    for i in range(parts.kinds.shape[0]):
        if _same_point(point, parts, i):
            phi_i, J_i, Jdot_i = orientation_part_terms(parts, i, tool, x, Jx, xdot, x_bias)
        else:
            xi, Jxi, bias_i = point_kinematics(
                placement, J6, acceleration, velocity, parts.offsets[i], parts.has_offset[i]
            )
            phi_i, J_i, Jdot_i = orientation_part_terms(parts, i, tool, xi, Jxi, mv(Jxi, v), bias_i)
        start = geometry.orientation_rows[i]
        for k in range(phi_i.shape[0]):
            phi[start + k], Jdot_v[start + k] = phi_i[k], Jdot_i[k]
            for j in range(nv):
                J[start + k, j] = J_i[k, j]
    if not geometry.has_point:
        return phi, J, Jdot_v, np.zeros(3), np.zeros((3, nv)), np.zeros(3), normals
    return phi, J, Jdot_v, x, Jx, x_bias, normals
