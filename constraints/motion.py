r"""Known rigid motions T(t) = (R(t), p(t)) that carry a surface: x = R(t) y + p(t).

A point y fixed in the moving body is at x = R y + p in the world; the body's world angular
velocity ω ([ω]× = Ṙ Rᵀ) and acceleration α = ω̇, with the origin's ṗ and p̈, give the velocity
of the body's material point at x,

.. math:: u(x, t) = ω × (x − p) + \dot p,

and its rate at fixed x, :math:`∂u/∂t = α × (x − p) − ω × \dot p + \ddot p`
(:mod:`constraints.moving_surface` uses both; docs/moving-surfaces.md derives them).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from constraints.exceptions import InvalidSurface
from constraints.surfaces import _vector3

__all__ = [
    "Motion",
    "MotionState",
    "PoseTrajectory",
    "Rotation",
    "Translation",
    "motion_from_description",
]


class MotionState(NamedTuple):
    """T(t) and its first two rates, all in the world frame."""

    R: np.ndarray
    """Rotation (3, 3)."""
    p: np.ndarray
    """Translation (3,) [m]."""
    omega: np.ndarray
    """ω (3,) [rad/s]."""
    p_dot: np.ndarray
    """ṗ (3,) [m/s]."""
    alpha: np.ndarray
    """α = ω̇ (3,) [rad/s²]."""
    p_ddot: np.ndarray
    """p̈ (3,) [m/s²]."""

    def carry(self, y: np.ndarray) -> np.ndarray:
        """x = R y + p (3,) [m] of a point y given in the body's coordinates."""
        return self.R @ y + self.p

    def material_velocity(self, x: np.ndarray) -> np.ndarray:
        """u(x) = ω × (x − p) + ṗ (3,) [m/s], the velocity of the body's point at x."""
        return np.cross(self.omega, x - self.p) + self.p_dot

    def material_velocity_rate(self, x: np.ndarray) -> np.ndarray:
        """∂u/∂t at fixed x = α × (x − p) − ω × ṗ + p̈ (3,) [m/s²]."""
        return np.cross(self.alpha, x - self.p) - np.cross(self.omega, self.p_dot) + self.p_ddot


def _rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """exp(angle [â]×) by Rodrigues' formula, â a unit vector."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


class Motion(ABC):
    """A known motion T(t) of a body; t in [s]."""

    @abstractmethod
    def state(self, t: float) -> MotionState:
        """T(t) with ω, ṗ, α, p̈ at t."""

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description (kind and parameters)."""


class Translation(Motion):
    r"""p(t) = p₀ + v w(t) + ½ a t², R = I.

    w(t) = t, or with a start-up ``ramp`` T_r > 0 the integral of the quintic
    s ↦ 10s³ − 15s⁴ + 6s⁵ (s = t/T_r), so that the speed rises smoothly from 0 to v over T_r:
    w = T_r (2.5s⁴ − 3s⁵ + s⁶) for t < T_r, t − T_r/2 after (a belt that starts from rest).

    Args:
        velocity: v (3,) [m/s].
        acceleration: a (3,) [m/s²]; zero by default.
        start: p₀ (3,) [m], the displacement at t = 0; zero by default.
        ramp: T_r [s] of the start-up; 0 (at speed from t = 0) by default.
    """

    def __init__(
        self,
        velocity: Any,
        acceleration: Any = (0.0, 0.0, 0.0),
        start: Any = None,
        *,
        ramp: float = 0.0,
    ) -> None:
        self.velocity = _vector3(velocity, "Translation velocity", "m/s")
        self.acceleration = _vector3(acceleration, "Translation acceleration", "m/s²")
        self.start = np.zeros(3) if start is None else _vector3(start, "Translation start", "m")
        ramp = float(ramp)
        if not (np.isfinite(ramp) and ramp >= 0.0):
            raise InvalidSurface(f"Translation ramp must be a number ≥ 0 [s]; got {ramp!r}")
        self.ramp = ramp
        self._eye, self._zero = np.eye(3), np.zeros(3)

    def _profile(self, t: float) -> tuple[float, float, float]:
        """w(t), ẇ, ẅ of the class docstring."""
        T = self.ramp
        if T == 0.0:
            return t, 1.0, 0.0
        if t >= T:
            return t - 0.5 * T, 1.0, 0.0
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        s = t / T
        return (
            T * s**4 * (2.5 - 3.0 * s + s * s),
            s**3 * (10.0 - 15.0 * s + 6.0 * s * s),
            s * s * (30.0 - 60.0 * s + 30.0 * s * s) / T,
        )

    def state(self, t: float) -> MotionState:
        v, a = self.velocity, self.acceleration
        w, w_dot, w_ddot = self._profile(t)
        p = self.start + v * w + 0.5 * a * t * t
        return MotionState(self._eye, p, self._zero, v * w_dot + a * t, self._zero, v * w_ddot + a)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "translation",
            "velocity": self.velocity.tolist(),
            "acceleration": self.acceleration.tolist(),
            "start": self.start.tolist(),
            "ramp": self.ramp,
        }


class Rotation(Motion):
    r"""A turn at a constant rate about the line through ``centre`` along ``axis``.

    .. math:: R(t) = \exp(r t [â]_×), \qquad p(t) = c − R(t) c,

    so that x = R (y − c) + c: points of the axis stay put. ω = r â, α = 0,
    ṗ = −ω × R c, p̈ = −ω × (ω × R c).

    Args:
        axis: â (3,), normalised.
        rate: r [rad/s].
        centre: c (3,) [m], a point of the axis.
    """

    def __init__(self, axis: Any, rate: float, centre: Any) -> None:
        axis = _vector3(axis, "Rotation axis", "-")
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise InvalidSurface(f"Rotation axis must be a non-zero vector; got {axis.tolist()}")
        self.axis = axis / norm
        rate = float(rate)
        if not np.isfinite(rate):
            raise InvalidSurface(f"Rotation rate must be a finite number [rad/s]; got {rate!r}")
        self.rate = rate
        self.centre = _vector3(centre, "Rotation centre", "m")
        self._zero = np.zeros(3)

    def state(self, t: float) -> MotionState:
        R = _rotation_about(self.axis, self.rate * t)
        omega = self.rate * self.axis
        arm = R @ self.centre
        p_dot = -np.cross(omega, arm)
        return MotionState(
            R, self.centre - arm, omega, p_dot, self._zero, -np.cross(omega, np.cross(omega, arm))
        )

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "rotation",
            "axis": self.axis.tolist(),
            "rate": self.rate,
            "centre": self.centre.tolist(),
        }


def _pose(value: Any, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of a pose given as a pin.SE3 (``rotation``, ``translation``) or a pair."""
    if hasattr(value, "rotation") and hasattr(value, "translation"):
        R, p = value.rotation, value.translation
    else:
        try:
            R, p = value
        except (TypeError, ValueError):
            raise InvalidSurface(
                f"a PoseTrajectory's pose(t) must return a pin.SE3 or a pair (R (3, 3), p (3,)); "
                f"at t = {t:g} s it returned {value!r}"
            ) from None
    R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float).reshape(-1)
    if R.shape != (3, 3) or p.shape != (3,) or not (np.isfinite(R).all() and np.isfinite(p).all()):
        raise InvalidSurface(
            f"a PoseTrajectory's pose(t) must return a finite rotation (3, 3) and translation "
            f"(3,); at t = {t:g} s it returned shapes {R.shape} and {p.shape}"
        )
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9):
        raise InvalidSurface(
            f"a PoseTrajectory's rotation must be orthonormal (RᵀR = I); at t = {t:g} s "
            f"‖RᵀR − I‖ = {np.abs(R.T @ R - np.eye(3)).max():.3g}"
        )
    return R, p


def _vee(S: np.ndarray) -> np.ndarray:
    """ω of the skew part of S ([ω]× = (S − Sᵀ)/2)."""
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


class PoseTrajectory(Motion):
    r"""Any pose trajectory T(t), with its rates given or by central differences.

    Args:
        pose: t ↦ pin.SE3, or (R (3, 3), p (3,)) [m].
        velocity: t ↦ (ω (3,) [rad/s], ṗ (3,) [m/s]) in the world frame; optional.
        acceleration: t ↦ (α (3,) [rad/s²], p̈ (3,) [m/s²]); optional (differences of
            ``velocity`` when it is given, else second differences of ``pose``).
        step: h [s] of the central differences. With h = 1e-4 s (the default) the rates have
            a truncation error ≈ h²/6 times the next derivative and a round-off of about
            ε‖p‖/h for ṗ and ε‖p‖/h² for p̈ (ε = 2.2e-16): ~1e-8 relative for a motion of
            metres and seconds, far below what a controller feels.
    """

    def __init__(
        self,
        pose: Callable[[float], Any],
        velocity: Callable[[float], Any] | None = None,
        acceleration: Callable[[float], Any] | None = None,
        *,
        step: float = 1e-4,
    ) -> None:
        for what, function in (
            ("pose", pose),
            ("velocity", velocity),
            ("acceleration", acceleration),
        ):
            if function is not None and not callable(function):
                raise InvalidSurface(f"PoseTrajectory needs a callable {what}; got {function!r}")
        if pose is None:
            raise InvalidSurface("PoseTrajectory needs a callable pose(t); got None")
        step = float(step)
        if not (np.isfinite(step) and step > 0.0):
            raise InvalidSurface(f"PoseTrajectory step must be a positive number [s]; got {step!r}")
        self._pose, self._velocity, self._acceleration = pose, velocity, acceleration
        self.step = step

    def _rates(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self._velocity is not None:
            omega, p_dot = self._velocity(t)
            return (
                _vector3(omega, "PoseTrajectory ω", "rad/s"),
                _vector3(p_dot, "PoseTrajectory ṗ", "m/s"),
            )
        h = self.step
        (R_plus, p_plus), (R_minus, p_minus) = (
            _pose(self._pose(t + h), t + h),
            _pose(self._pose(t - h), t - h),
        )
        R, _ = _pose(self._pose(t), t)
        return _vee((R_plus - R_minus) @ R.T) / (2.0 * h), (p_plus - p_minus) / (2.0 * h)

    def state(self, t: float) -> MotionState:
        R, p = _pose(self._pose(t), t)
        omega, p_dot = self._rates(t)
        h = self.step
        if self._acceleration is not None:
            alpha, p_ddot = self._acceleration(t)
            alpha = _vector3(alpha, "PoseTrajectory α", "rad/s²")
            p_ddot = _vector3(p_ddot, "PoseTrajectory p̈", "m/s²")
        elif self._velocity is not None:
            (w_plus, v_plus), (w_minus, v_minus) = self._rates(t + h), self._rates(t - h)
            alpha, p_ddot = (w_plus - w_minus) / (2.0 * h), (v_plus - v_minus) / (2.0 * h)
        else:
            w_plus, w_minus = self._rates(t + h)[0], self._rates(t - h)[0]
            _, p_plus = _pose(self._pose(t + h), t + h)
            _, p_minus = _pose(self._pose(t - h), t - h)
            alpha = (w_plus - w_minus) / (2.0 * h)
            p_ddot = (p_plus - 2.0 * p + p_minus) / (h * h)
        return MotionState(R, p, omega, p_dot, alpha, p_ddot)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "pose-trajectory",
            "rates": "given" if self._velocity is not None else "central differences",
            "step": self.step,
        }


def motion_from_description(description: dict[str, Any]) -> Motion:
    """Rebuild a motion from its ``describe()`` output: a translation or a rotation.

    Raises:
        InvalidSurface: a pose trajectory (Python code, not data) or an unknown kind.
    """
    kind = description.get("kind")
    if kind == "translation":
        return Translation(
            description["velocity"],
            description["acceleration"],
            description["start"],
            ramp=description["ramp"],
        )
    if kind == "rotation":
        return Rotation(description["axis"], description["rate"], description["centre"])
    raise InvalidSurface(
        f"a motion of kind {kind!r} cannot be rebuilt from its description (known: translation, "
        "rotation; a pose trajectory is Python code: pass it explicitly)"
    )
