r"""A surface carried by a known motion: φ_t(x) = φ(T(t)⁻¹ x).

With T(t) = (R, p) (:mod:`constraints.motion`), y = Rᵀ(x − p) the point in the body's
coordinates, g = R ∇φ(y), H = R ∇²φ(y) Rᵀ and u(x, t) = ω × (x − p) + ṗ the velocity of the
body's point at x (docs/moving-surfaces.md derives every line):

.. math::

    φ_t(x) = φ(y), \qquad ∇φ_t = g, \qquad ∇²φ_t = H, \qquad
    \frac{∂φ_t}{∂t} = −g^T u, \qquad \frac{∂∇φ_t}{∂t} = ω × g − H u,

    \frac{∂²φ_t}{∂t²} = u^T H u − (ω × g)^T u − g^T \frac{∂u}{∂t}, \qquad
    \frac{∂u}{∂t} = α × (x − p) − ω × \dot p + \ddot p .

Along a path x(t) of the constrained point, :math:`\ddot φ = g^T \ddot x + b` with the surface's
acceleration bias

.. math:: b = \dot x^T H \dot x + 2 \Big(\frac{∂∇φ_t}{∂t}\Big)^T \dot x + \frac{∂²φ_t}{∂t²},

which reduces to the fixed surface's curvature ẋᵀHẋ when the surface does not move.

The surface is evaluated at its clock :attr:`MovingSurface.time`, which the constraint that
holds it sets (:meth:`constraints.moving_constraint.MovingSurfaceConstraint.set_time`): every
code that reads a :class:`~constraints.surfaces.Surface` (projections onto it, viewers, charts)
then sees it where it is at that time.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from constraints.exceptions import InvalidSurface
from constraints.motion import Motion, MotionState
from constraints.surfaces import Surface

__all__ = ["MovingSurface", "SurfaceRates"]


class SurfaceRates(NamedTuple):
    """A moving surface's terms at one point x and time t."""

    value: float
    """φ_t(x)."""
    gradient: np.ndarray
    """∇φ_t(x) (3,)."""
    hessian: np.ndarray
    """∇²φ_t(x) (3, 3)."""
    phi_t: float
    """∂φ_t/∂t at fixed x [units of φ per s]."""
    gradient_t: np.ndarray
    """∂∇φ_t/∂t at fixed x (3,) [1/s]."""
    phi_tt: float
    """∂²φ_t/∂t² at fixed x [units of φ per s²]."""


class MovingSurface(Surface):
    """``surface`` (given in the body's coordinates y) carried by ``motion``.

    Args:
        surface: any :class:`~constraints.surfaces.Surface`, at its place at T = identity.
        motion: a :class:`~constraints.motion.Motion` (``Translation``, ``Rotation``,
            ``PoseTrajectory``).

    The surface is evaluated at :attr:`time` [s] (0 at construction).
    """

    moving = True

    def __init__(self, surface: Surface, motion: Motion) -> None:
        if not isinstance(surface, Surface) or isinstance(surface, MovingSurface):
            raise InvalidSurface(
                f"MovingSurface carries one fixed Surface (Plane, Sphere, Cylinder, "
                f"ImplicitSurface); got {surface!r}"
            )
        if not isinstance(motion, Motion):
            raise InvalidSurface(
                f"MovingSurface needs a Motion (Translation, Rotation, PoseTrajectory); got "
                f"{motion!r}"
            )
        self.surface = surface
        self.motion = motion
        self.flat = surface.flat
        self._time = 0.0
        self._state = motion.state(0.0)

    @property
    def time(self) -> float:
        """The time t [s] the surface is evaluated at."""
        return self._time

    @time.setter
    def time(self, t: float) -> None:
        t = float(t)
        if t != self._time:
            self._time = t
            self._state = self.motion.state(t)

    @property
    def pose(self) -> MotionState:
        """T(t) and its rates at :attr:`time`."""
        return self._state

    def _body(self, x: np.ndarray) -> np.ndarray:
        state = self._state
        return state.R.T @ (np.asarray(x, dtype=float) - state.p)

    def value(self, x: np.ndarray) -> float:
        return self.surface.value(self._body(x))

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return self._state.R @ self.surface.gradient(self._body(x))

    def hessian(self, x: np.ndarray) -> np.ndarray:
        R = self._state.R
        return R @ self.surface.hessian(self._body(x)) @ R.T

    def rates(self, x: np.ndarray) -> SurfaceRates:
        """φ_t, its gradient and Hessian and their time derivatives at x (the module
        docstring)."""
        x = np.asarray(x, dtype=float)
        state = self._state
        y = state.R.T @ (x - state.p)
        g = state.R @ self.surface.gradient(y)
        H = np.zeros((3, 3)) if self.flat else state.R @ self.surface.hessian(y) @ state.R.T
        u = state.material_velocity(x)
        spin = np.cross(state.omega, g)
        Hu = H @ u
        return SurfaceRates(
            self.surface.value(y),
            g,
            H,
            -float(g @ u),
            spin - Hu,
            float(u @ Hu - spin @ u - g @ state.material_velocity_rate(x)),
        )

    def acceleration_bias(self, x: np.ndarray, xdot: np.ndarray) -> float:
        """b = ẋᵀHẋ + 2 (∂∇φ_t/∂t)ᵀ ẋ + ∂²φ_t/∂t² (the module docstring): φ̈ = gᵀẍ + b."""
        rates = self.rates(x)
        return float(xdot @ rates.hessian @ xdot + 2.0 * rates.gradient_t @ xdot + rates.phi_tt)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "moving",
            "surface": self.surface.describe(),
            "motion": self.motion.describe(),
            "time": self._time,
        }
