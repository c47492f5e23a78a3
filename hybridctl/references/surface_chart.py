r"""A surface's own 2-D coordinates (u, v) about a centre on it; a planar path mapped onto it.

At the centre c on the surface, with the unit normal n̂ = ∇φ(c)/‖∇φ(c)‖ and two unit axes
ê_u, ê_v = n̂ × ê_u of the tangent plane (a right-handed frame ê_u, ê_v, n̂), a point p = (u, v)
[m] of the plane is put on the surface along the centre's normal:

.. math::

    x(p) = P + h\,n̂, \qquad P = c + u\,ê_u + v\,ê_v, \qquad φ(P + h\,n̂) = 0,

h [m] by Newton on φ from h = 0 (the nearest crossing). Differentiating φ(x(t)) = 0 twice gives
the velocity and acceleration on the surface from the planar ones, with g = ∇φ(x), H = ∇²φ(x):

.. math::

    \dot h = −\frac{gᵀ \dot P}{gᵀ n̂}, \quad \dot x = \dot P + \dot h\,n̂, \qquad
    \ddot h = −\frac{\dot xᵀ H \dot x + gᵀ \ddot P}{gᵀ n̂}, \quad \ddot x = \ddot P + \ddot h\,n̂ .

What the map preserves. On a plane it is an isometry: lengths, angles, speeds and accelerations
are those of the planar path. On a curved surface (a sphere, a cylinder, an implicit surface) it
is the orthographic projection along n̂: every point keeps its (u, v) (the tangent-plane
coordinates of x are exactly p, :meth:`SurfaceChart.coordinates` inverts the map), and lengths
are kept to first order at the centre only: the speed on the surface is
‖ẋ‖ = √(‖ṗ‖² + ḣ²), between ‖ṗ‖ and ‖ṗ‖ / cos θ where θ is the angle between the surface's
normal at x and n̂ (on a sphere of radius R, at a distance r from the centre: a stretch of
1/cos θ = 1/√(1 − r²/R²) across, none along the circles about c; 0.5 % at r = R/10). The map
is refused where θ exceeds 60° (:data:`MAX_TILT`), where it stretches lengths by more than 2 and
approaches the surface's horizon seen along n̂ (gᵀ n̂ → 0: ḣ unbounded).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from constraints import Surface
from hybridctl.exceptions import InvalidParameterError

__all__ = ["MAX_TILT", "PathSample", "PlanarSample", "SurfaceChart"]

MAX_TILT = math.radians(60.0)
"""The largest angle [rad] between the surface's normal at a mapped point and the centre's."""

_NEWTON_STEPS = 50
"""Newton iterations on h at most (a plane takes one, a sphere or cylinder four or five)."""


class PlanarSample(NamedTuple):
    """A path in the chart's coordinates at one instant."""

    p: np.ndarray
    """(u, v) (2,) [m]."""
    pdot: np.ndarray
    """(u̇, v̇) (2,) [m/s]."""
    pddot: np.ndarray
    """(ü, v̈) (2,) [m/s²]."""


class PathSample(NamedTuple):
    """A path on the surface at one instant (or at N instants: each field (N, 3))."""

    x: np.ndarray
    """x_d (3,) [m], on the surface."""
    xdot: np.ndarray
    """ẋ_d (3,) [m/s], tangent to it."""
    xddot: np.ndarray
    """ẍ_d (3,) [m/s²]."""


def _vector(value: Any, size: int, what: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        array = np.full(0, np.nan)
    if array.shape != (size,) or not np.isfinite(array).all():
        raise InvalidParameterError(f"{what} must be {size} finite numbers; got {value!r}")
    return array


class SurfaceChart:
    """The (u, v) coordinates of a surface about a centre on it (the module docstring).

    Args:
        surface: the surface φ(x) = 0.
        center: c (3,) [m]; a point off the surface is first moved onto it by Newton along ∇φ.
        u_axis: a direction (3,) whose projection on the tangent plane at c is ê_u; the world x
            axis by default (the world y axis where x is within 25° of the normal).

    Raises:
        InvalidParameterError: a centre or an axis that is not 3 finite numbers, an axis along
            the normal, a centre Newton does not bring onto the surface.
    """

    def __init__(self, surface: Surface, center: Any, u_axis: Any = None) -> None:
        if not isinstance(surface, Surface):
            raise InvalidParameterError(
                f"a pattern is drawn on a constraints.Surface (Plane, Sphere, Cylinder, "
                f"ImplicitSurface); got {type(surface).__name__}: give one surface of the "
                "constraint, e.g. constraint.surfaces[0]"
            )
        self._surface = surface
        self._center = self._onto_surface(_vector(center, 3, "the pattern's center [m]"))
        gradient = surface.gradient(self._center)
        normal = gradient / np.linalg.norm(gradient)
        if u_axis is None:
            x_axis = np.array([1.0, 0.0, 0.0])
            u_axis = x_axis if abs(normal @ x_axis) < math.cos(math.radians(25.0)) else [0, 1, 0]
        axis = _vector(u_axis, 3, "u_axis")
        in_plane = axis - (axis @ normal) * normal
        if np.linalg.norm(in_plane) < 1e-6 * max(1.0, float(np.linalg.norm(axis))):
            raise InvalidParameterError(
                f"u_axis = {axis.tolist()} is along the surface's normal {normal.round(6).tolist()}"
                " at the centre: give a direction in (or across) the tangent plane"
            )
        self._normal = normal
        self._u = in_plane / np.linalg.norm(in_plane)
        self._v = np.cross(normal, self._u)
        self._axes = np.column_stack([self._u, self._v])

    def _onto_surface(self, x: np.ndarray) -> np.ndarray:
        surface, start = self._surface, x.copy()
        for _ in range(_NEWTON_STEPS):
            value = surface.value(x)
            if value == 0.0:
                break
            gradient = surface.gradient(x)
            step = (value / float(gradient @ gradient)) * gradient
            x = x - step
            if np.linalg.norm(step) <= 1e-15 * (1.0 + np.linalg.norm(x)):
                break
        if not abs(surface.value(x)) <= 1e-10:
            raise InvalidParameterError(
                f"the pattern's center {start.tolist()} m could not be moved onto the surface "
                f"(φ = {surface.value(x):.3g} after {_NEWTON_STEPS} Newton steps): give a "
                "centre on or near it"
            )
        return x

    @property
    def surface(self) -> Surface:
        """The surface the chart is on."""
        return self._surface

    @property
    def center(self) -> np.ndarray:
        """c (3,) [m], on the surface (a copy)."""
        return self._center.copy()

    @property
    def normal(self) -> np.ndarray:
        """n̂ (3,), the unit normal at c along ∇φ (a copy)."""
        return self._normal.copy()

    @property
    def axes(self) -> np.ndarray:
        """[ê_u ê_v] (3, 2), the tangent plane's axes at c (a copy)."""
        return self._axes.copy()

    def coordinates(self, x: Any) -> np.ndarray:
        """(u, v) = [ê_u ê_v]ᵀ (x − c) (2,) or (N, 2) [m] of points x (3,) or (N, 3): the inverse
        of :meth:`point` for points on the surface."""
        return (np.asarray(x, dtype=float) - self._center) @ self._axes

    def point(self, p: Any) -> np.ndarray:
        """x (3,) [m] on the surface of the planar point p = (u, v) (2,) [m]."""
        x, _ = self._lift(np.asarray(p, dtype=float))
        return x

    def map(self, planar: PlanarSample) -> PathSample:
        """x, ẋ, ẍ on the surface of a planar (p, ṗ, p̈) (the module docstring)."""
        x, gn = self._lift(planar.p)
        surface, n = self._surface, self._normal
        g = surface.gradient(x)
        P_dot = self._axes @ planar.pdot
        xdot = P_dot - ((g @ P_dot) / gn) * n
        P_ddot = self._axes @ planar.pddot
        xddot = P_ddot - ((surface.curvature(x, xdot) + g @ P_ddot) / gn) * n
        return PathSample(x, xdot, xddot)

    def _lift(self, p: np.ndarray) -> tuple[np.ndarray, float]:
        """x on the surface and gᵀn̂ there, by Newton on h (raises where the map is refused)."""
        surface, n = self._surface, self._normal
        base = self._center + self._axes @ p
        h = 0.0
        x = base
        for _ in range(_NEWTON_STEPS):
            value = surface.value(x)
            g = surface.gradient(x)
            gn = float(g @ n)
            if gn <= 0.1 * float(np.linalg.norm(g)):  # Newton would leave: far past MAX_TILT
                self._refuse(p, g)
            if value == 0.0:
                break
            step = value / gn
            h -= step
            x = base + h * n
            if abs(step) <= 1e-15 * (1.0 + abs(h)):
                break
        g = surface.gradient(x)
        gn = float(g @ n)
        if gn <= math.cos(MAX_TILT) * float(np.linalg.norm(g)):
            self._refuse(p, g)
        if not abs(surface.value(x)) <= 1e-10:
            raise InvalidParameterError(
                f"the pattern's point (u, v) = {np.round(p, 6).tolist()} m could not be put on "
                f"the surface along its normal at the centre (φ = {surface.value(x):.3g} after "
                f"{_NEWTON_STEPS} Newton steps): make the pattern smaller"
            )
        return x, gn

    def _refuse(self, p: np.ndarray, g: np.ndarray) -> None:
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, (g @ self._normal) / np.linalg.norm(g)))))
        raise InvalidParameterError(
            f"the pattern reaches (u, v) = {np.round(p, 4).tolist()} m from its centre, where "
            f"the surface's normal is {tilt:.0f}° from the centre's (the map along the centre's "
            f"normal allows {math.degrees(MAX_TILT):.0f}°): make the pattern smaller or move "
            "its centre"
        )

    def describe(self) -> dict[str, Any]:
        """The chart's surface, centre and axes, JSON-serialisable."""
        return {
            "surface": self._surface.describe(),
            "center": self._center.tolist(),
            "u_axis": self._u.tolist(),
            "v_axis": self._v.tolist(),
            "normal": self._normal.tolist(),
        }
