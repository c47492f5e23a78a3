r"""A point of the arm held on surfaces that move: Φ_i(q, t) = φ_i(x(q), t).

With x(q) the constrained point, J_x its Jacobian, g_i = ∇φ_i and b_i the surface's acceleration
bias (:mod:`constraints.moving_surface`),

.. math::

    J_{Φ,i} = g_i^T J_x, \qquad \dot Φ = J_Φ v + \frac{∂Φ}{∂t}, \qquad
    \ddot Φ = J_Φ \dot v + γ, \qquad γ_i = g_i^T \dot J_x v + b_i
            = \dot J_{Φ,i}\big|_t v + 2 \frac{∂J_{Φ,i}}{∂t} v + \frac{∂²Φ_i}{∂t²},

with :math:`∂J_{Φ,i}/∂t = (∂∇φ_i/∂t)^T J_x`. γ is what :attr:`ConstrainedTerms.Jdot_v` holds
for this constraint (the whole of Φ̈ − J_Φ v̇), so the plant's acceleration solve and a law's
curvature term take the time terms where they read J̇_Φ v; ∂Φ/∂t is
:attr:`ConstrainedTerms.phi_t`, which the drift correction (Baumgarte's Φ̇) and the velocity
projection (onto Φ̇ = 0) read.

The constraint is evaluated at the time of :meth:`MovingSurfaceConstraint.set_time` (the
simulation sets it wherever it evaluates the constraint: the plant at each stage, the
correction after the step, the controller at its call). A time-dependent constraint has no
compiled form: a run on it takes the object stepper.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from constraints.constraint import ConstrainedTerms
from constraints.exceptions import InvalidConstraint
from constraints.kernels import PointSurfaces
from constraints.motion import motion_from_description
from constraints.moving_surface import MovingSurface
from constraints.surface_constraint import SurfaceConstraint
from constraints.surfaces import Surface, surface_from_description
from robots import Robot

__all__ = ["MovingSurfaceConstraint"]


class MovingSurfaceConstraint(SurfaceConstraint):
    """The constrained point of ``frame`` stays on every surface given, some of them moving.

    Args:
        robot, frame, offset, independent_joints, branch_hint, rank_tolerance: see
            :class:`~constraints.SurfaceConstraint`.
        surfaces: :class:`~constraints.moving_surface.MovingSurface` objects, with fixed
            surfaces among them if wanted (their time terms are zero).

    Raises:
        InvalidConstraint: no moving surface (a :class:`~constraints.SurfaceConstraint` holds
            fixed ones), or a moving surface held by another constraint.
    """

    kind = "moving-surface"
    time_dependent = True
    accepts_moving = True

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
        super().__init__(
            robot,
            surfaces,
            frame,
            offset,
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )
        self._moving = tuple(s for s in self.surfaces if isinstance(s, MovingSurface))
        if not self._moving:
            raise InvalidConstraint(
                "MovingSurfaceConstraint needs at least one MovingSurface; for fixed surfaces "
                "use SurfaceConstraint (compiled, and faster)"
            )
        self.time = 0.0
        self.set_time(0.0)

    @property
    def moving_surfaces(self) -> tuple[MovingSurface, ...]:
        """The surfaces that move, in their order among :attr:`surfaces`."""
        return self._moving

    def set_time(self, t: float) -> None:
        """Evaluate every later call at time t [s] (each moving surface's clock)."""
        self.time = float(t)
        for surface in self._moving:
            surface.time = self.time

    def terms(self, q: np.ndarray, v: np.ndarray) -> ConstrainedTerms:
        """:meth:`Constraint.terms` at the current time (the cache knows the time)."""
        key = (q.tobytes(), v.tobytes(), self.time)
        if key != self._cache_key:
            self._cache_terms = self._compute_terms(q, v)
            self._cache_key = key  # type: ignore[assignment]
        return self._cache_terms  # type: ignore[return-value]

    def compiled_geometry(self) -> PointSurfaces | None:
        """None: a moving surface is evaluated in Python (the object stepper)."""
        return None

    def _time_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """∂Φ/∂t (m,), ∂∇φ_i/∂t (m, 3) and ∂²Φ/∂t² (m,) at the point x (zero rows for the fixed
        surfaces)."""
        m = self.m
        phi_t, gradient_t, phi_tt = np.zeros(m), np.zeros((m, 3)), np.zeros(m)
        for i, surface in enumerate(self.surfaces):
            if isinstance(surface, MovingSurface):
                rates = surface.rates(x)
                phi_t[i], gradient_t[i], phi_tt[i] = rates.phi_t, rates.gradient_t, rates.phi_tt
        return phi_t, gradient_t, phi_tt

    def phi_time_derivative(self, q: np.ndarray) -> np.ndarray:
        """∂Φ/∂t (m,) at q [m/s]."""
        return self._time_rows(self.point(q))[0]

    def surface_velocities(self, q: np.ndarray) -> np.ndarray:
        """u_i (m, 3) [m/s]: the velocity of surface i's material at the point x(q), world frame,
        at the current time (zero rows for the fixed surfaces)."""
        x = self.point(q)
        velocities = np.zeros((self.m, 3))
        for i, surface in enumerate(self.surfaces):
            if isinstance(surface, MovingSurface):
                velocities[i] = surface.pose.material_velocity(x)
        return velocities

    def jacobian_time_partial(self, q: np.ndarray) -> np.ndarray:
        """∂J_Φ/∂t (m, nv) at fixed q: (∂∇φ_i/∂t)ᵀ J_x."""
        x, Jx = self.robot.point_position_and_jacobian(q, self.frame, self.offset)
        return self._time_rows(x)[1] @ Jx

    def phi_second_time_derivative(self, q: np.ndarray) -> np.ndarray:
        """∂²Φ/∂t² (m,) at fixed q [m/s²]."""
        return self._time_rows(self.point(q))[2]

    def jacobian_dot_times_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """γ = Φ̈ − J_Φ v̇ (m,): J̇_Φ v with the time terms (the module docstring)."""
        return super().jacobian_dot_times_v(q, v)

    def jacobian_time_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """dJ_Φ/dt (m, nv) along (q, v) at the current time: the fixed surfaces' terms plus
        ∂J_Φ/∂t."""
        robot = self.robot
        q, v = robot.check_configuration(q), robot.check_velocity(v)
        return super().jacobian_time_derivative(q, v) + self.jacobian_time_partial(q)

    def _compute_terms(self, q: np.ndarray, v: np.ndarray) -> ConstrainedTerms:
        point = self.robot.point_dynamics(q, v, self.frame, self.offset)
        x = point.position
        xdot = point.jacobian @ v
        m = self.m
        phi, gradients, bias = np.empty(m), np.empty((m, 3)), np.empty(m)
        phi_t = np.zeros(m)
        for i, surface in enumerate(self.surfaces):
            if isinstance(surface, MovingSurface):
                rates = surface.rates(x)
                phi[i], gradients[i], phi_t[i] = rates.value, rates.gradient, rates.phi_t
                bias[i] = xdot @ rates.hessian @ xdot + 2.0 * rates.gradient_t @ xdot + rates.phi_tt
            else:
                phi[i], gradients[i] = surface.value(x), surface.gradient(x)
                bias[i] = 0.0 if surface.flat else surface.curvature(x, xdot)
        return self._rows_terms(point, phi, gradients, bias, phi_t)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "kind": self.kind, "time_dependent": True}

    @classmethod
    def from_description(cls, robot: Robot, description: dict[str, Any]) -> MovingSurfaceConstraint:
        """Rebuild from :meth:`describe`'s output: each moving surface from its surface at rest
        and its motion (a translation or a rotation), the others as a fixed constraint's."""
        surfaces = [
            MovingSurface(
                surface_from_description(entry["surface"]),
                motion_from_description(entry["motion"]),
            )
            if entry.get("kind") == "moving"
            else surface_from_description(entry)
            for entry in description["surfaces"]
        ]
        return cls(
            robot,
            surfaces,
            description["frame"],
            description.get("offset"),
            independent_joints=description.get("independent_joints"),
        )
