r"""References for the hybrid law: a trajectory of the independent coordinates and a force.

A reference gives, at time t, the desired independent coordinates q_a,d with their first two
derivatives, the desired constraint force λ_d, and, for logging and metrics, the full desired
configuration q_d = (q_a,d, ψ(q_a,d)) on the constraint and its velocity v_d = L q̇_a,d.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from constraints import Constraint
from hybridctl.exceptions import InvalidParameterError

__all__ = [
    "IndependentTrajectory",
    "PaperReference",
    "Reference",
    "ReferenceSample",
    "ReferenceTable",
    "check_fits",
    "no_task_space",
]


class ReferenceSample(NamedTuple):
    """The reference at one instant."""

    q_a: np.ndarray
    """Desired independent coordinates (k,) [rad]."""
    v_a: np.ndarray
    """Their velocity (k,) [rad/s]."""
    a_a: np.ndarray
    """Their acceleration (k,) [rad/s²]."""
    lam: np.ndarray
    """Desired constraint force λ_d (m,) [N]."""
    q: np.ndarray | None
    """Full desired configuration on the constraint (nq,), if known."""
    v: np.ndarray | None
    """Full desired velocity (nv,), if known."""
    x: np.ndarray | None = None
    """The desired tool point x_d (3,) [m], where a task-space law asked for it."""
    xdot: np.ndarray | None = None
    """ẋ_d (3,) [m/s], likewise."""
    xddot: np.ndarray | None = None
    """ẍ_d (3,) [m/s²], likewise."""


class ReferenceTable(NamedTuple):
    """A reference sampled on a run's time grid: row k holds :meth:`Reference.at` (t_k)."""

    q_a: np.ndarray
    """(N, k) [rad]."""
    v_a: np.ndarray
    """(N, k) [rad/s]."""
    a_a: np.ndarray
    """(N, k) [rad/s²]."""
    lam: np.ndarray
    """(N, m) [N]."""
    q: np.ndarray
    """(N, nq); NaN where the reference gives no full configuration."""
    v: np.ndarray
    """(N, nv); NaN where it gives no full velocity."""
    x: np.ndarray
    """The desired tool point x_d (N, 3) [m]; NaN unless a task-space law asked for it
    (:meth:`hybridctl.controllers.base.Controller.reference_table`)."""
    xdot: np.ndarray
    """ẋ_d (N, 3) [m/s]; NaN likewise."""
    xddot: np.ndarray
    """ẍ_d (N, 3) [m/s²]; NaN likewise."""


def no_task_space(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The x, ẋ, ẍ columns of a :class:`ReferenceTable` of n rows without a task-space
    reference (NaN)."""
    return np.full((n, 3), np.nan), np.full((n, 3), np.nan), np.full((n, 3), np.nan)


class Reference(ABC):
    """A desired motion in the independent coordinates and a desired constraint force."""

    @abstractmethod
    def at(self, t: float) -> ReferenceSample:
        """The reference at time t [s]."""

    def sample(self, times: np.ndarray, nq: int, nv: int) -> ReferenceTable:
        """The reference at every time of ``times`` (N,) [s], in time order (references that
        warm-start from their last sample stay on their branch); one :meth:`at` per time, unless
        a subclass evaluates the grid at once."""
        samples = [self.at(float(t)) for t in times]
        return ReferenceTable(
            np.array([s.q_a for s in samples], dtype=float),
            np.array([s.v_a for s in samples], dtype=float),
            np.array([s.a_a for s in samples], dtype=float),
            np.array([s.lam for s in samples], dtype=float),
            np.array([np.full(nq, np.nan) if s.q is None else s.q for s in samples], dtype=float),
            np.array([np.full(nv, np.nan) if s.v is None else s.v for s in samples], dtype=float),
            *no_task_space(len(samples)),
        )

    @property
    def horizon(self) -> float:
        """The time up to which the reference is defined [s] (``inf``: a closed form, defined
        for every t)."""
        return math.inf

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description."""
        return {"kind": type(self).__name__}


class IndependentTrajectory(Reference):
    r"""Any trajectory of the independent coordinates and any force profile.

    Args:
        position: q_a,d(t) (k,) [rad].
        velocity: q̇_a,d(t) (k,) [rad/s].
        acceleration: q̈_a,d(t) (k,) [rad/s²].
        force: λ_d(t) (m,) [N]; a constant array or a function of t.
        constraint: when given, q_d is completed on the constraint by Newton with the
            independent coordinates held, started from the previous sample moved along the
            tangent basis (so that it stays on the branch it started on), and
            v_d = L(q_d) q̇_a,d.
        start: configuration (nq,) on the wanted branch near q_d(0) (the robot's neutral
            configuration when None, which may lie near another branch).
    """

    def __init__(
        self,
        position: Callable[[float], Any],
        velocity: Callable[[float], Any],
        acceleration: Callable[[float], Any],
        force: Any,
        *,
        constraint: Constraint | None = None,
        start: np.ndarray | None = None,
    ) -> None:
        self._position, self._velocity, self._acceleration = position, velocity, acceleration
        constant = np.atleast_1d(np.asarray(force, dtype=float)) if not callable(force) else None
        self._force = force if constant is None else (lambda t: constant)
        self._constraint = constraint
        self._guess = None if start is None else np.asarray(start, dtype=float).copy()

    def at(self, t: float) -> ReferenceSample:
        q_a = np.atleast_1d(np.asarray(self._position(t), dtype=float))
        v_a = np.atleast_1d(np.asarray(self._velocity(t), dtype=float))
        a_a = np.atleast_1d(np.asarray(self._acceleration(t), dtype=float))
        lam = np.atleast_1d(np.asarray(self._force(t), dtype=float))
        q = v = None
        if self._constraint is not None:
            constraint = self._constraint
            robot, independent = constraint.robot, constraint.independent_indices
            if self._guess is None:
                guess = robot.with_coordinates(robot.neutral(), independent, q_a)
            else:
                previous = self._guess
                step = constraint.nullspace(previous) @ (
                    q_a - constraint.independent_coordinates(previous, q_a)
                )
                guess = robot.integrate(previous, step)
                guess = robot.with_coordinates(guess, independent, q_a)
            q = constraint.project(guess, hold_independent=True)
            v = constraint.nullspace(q) @ v_a
            self._guess = q
        return ReferenceSample(q_a, v_a, a_a, lam, q, v)


class PaperReference(Reference):
    r"""The paper's reference: q_d1 = sin t, λ_d = 10 sin t, on the branch q2 = π − 2 q1.

    q_d = (sin t, π − 2 sin t) and v_d = (cos t, −2 cos t) follow from ψ(q1) = π − 2 q1
    (section 4.1, eq. 27). With a force offset λ_0, λ_d = λ_0 + A sin ωt.

    Args:
        amplitude: of q_d1 [rad] (1 in the paper).
        force_amplitude: A of λ_d [N] (10 in the paper).
        frequency: angular frequency ω of both [rad/s] (1 in the paper).
        force_offset: λ_0 [N] (0 in the paper), in the sign of eq. (1).
    """

    def __init__(
        self,
        amplitude: float = 1.0,
        force_amplitude: float = 10.0,
        frequency: float = 1.0,
        force_offset: float = 0.0,
    ) -> None:
        self.amplitude, self.force_amplitude, self.frequency = amplitude, force_amplitude, frequency
        self.force_offset = force_offset

    def at(self, t: float) -> ReferenceSample:
        w = self.frequency
        s, c = math.sin(w * t), math.cos(w * t)
        q1, v1, a1 = self.amplitude * s, self.amplitude * w * c, -self.amplitude * w * w * s
        force = self.force_offset + self.force_amplitude * s
        values = np.array([q1, v1, a1, force, q1, math.pi - 2.0 * q1, v1, -2.0 * v1])
        return ReferenceSample(
            values[0:1], values[1:2], values[2:3], values[3:4], values[4:6], values[6:8]
        )

    def sample(self, times: np.ndarray, nq: int, nv: int) -> ReferenceTable:
        """The grid at once: the same formulas as :meth:`at`, on arrays."""
        w = self.frequency
        s, c = np.sin(w * times), np.cos(w * times)
        q1, v1, a1 = self.amplitude * s, self.amplitude * w * c, -self.amplitude * w * w * s
        return ReferenceTable(
            q1[:, None],
            v1[:, None],
            a1[:, None],
            (self.force_offset + self.force_amplitude * s)[:, None],
            np.stack([q1, math.pi - 2.0 * q1], axis=1),
            np.stack([v1, -2.0 * v1], axis=1),
            *no_task_space(times.shape[0]),
        )

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "paper",
            "q_d1": f"{self.amplitude} sin({self.frequency} t)",
            "lambda_d": (f"{self.force_offset} + " if self.force_offset else "")
            + f"{self.force_amplitude} sin({self.frequency} t)",
            "branch": "q2 = pi - 2 q1",
        }


def check_fits(reference: Any, constraint: Any) -> None:
    """The reference's sizes at t = 0 are those of the constraint it is tracked on: k
    independent coordinates, m forces, and the arm's nq where it gives the joints.

    Raises:
        InvalidParameterError: a size differs (the message names it, the reference and the arm).
    """
    sample = reference.at(0.0)
    robot, k, m = constraint.robot, constraint.n_independent, constraint.m
    expected = [("independent coordinates q_a", np.size(sample.q_a), k)]
    expected.append(("forces λ_d", np.size(sample.lam), m))
    if sample.q is not None:
        expected.append(("joint coordinates q_d", np.size(sample.q), robot.nq))
    for what, given, wanted in expected:
        if given != wanted:
            raise InvalidParameterError(
                f"the reference {type(reference).__name__} gives {given} {what}, and the "
                f"controller's model ('{robot.name}' on {m} surface(s), {k} independent "
                f"coordinates) needs {wanted}: give a reference built for this arm and constraint"
            )


LIMIT_CHECK_SAMPLES = 20_001
"""The most times of a run at which :func:`check_within_limits` reads the reference (its
velocities; the torques on every tenth of them)."""


def check_within_limits(
    reference: Any, robot: Any, times: np.ndarray, constraint: Any = None
) -> None:
    """The arm can follow the reference over ``times`` (N,) [s]: no joint faster than its
    URDF velocity limit, and the reference's inverse dynamics with its contact force,
    τ_d = M(q_d) q̈_d + C q̇_d + G + J_Φ(q_d)ᵀ λ_d (eq. 1; q̈_d by finite differences of q̇_d on
    the grid; the contact term where ``constraint`` is given and the reference has λ_d), within
    each joint's effort limit. A reference without full joint coordinates is not checked.

    Raises:
        InvalidParameterError: the first joint over a limit, with the time, the demand, the
            limit and what to change: a slower path where the motion asks for it (a period of
            1 µs asks for 10⁵ m/s), another posture or a smaller force where the arm's weight
            and the push alone, G + J_Φᵀ λ_d, already exceed the limit.
    """
    first = reference.at(0.0)
    if times.shape[0] < 2 or first.q is None or first.v is None:
        return
    grid = times
    table = reference.sample(grid, robot.nq, robot.nv)
    if not (np.isfinite(table.q).all() and np.isfinite(table.v).all()):
        return
    names = robot.velocity_joint_names
    over = np.argwhere(np.abs(table.v) > robot.velocity_limits)
    if over.size:
        k, i = over[0]
        raise InvalidParameterError(
            f"the reference asks joint '{names[i]}' for a speed of {abs(table.v[k, i]):.4g} "
            f"rad/s at t = {grid[k]:.4g} s, beyond its limit {robot.velocity_limits[i]:.4g} "
            "rad/s (URDF): the arm cannot follow it; slow the path (a longer period or ramp)"
        )
    rows = slice(None, None, 10)
    q_d, v_d = table.q[rows], table.v[rows]
    accelerations = np.gradient(table.v, grid, axis=0)[rows]
    torques = robot.inverse_dynamics_along(q_d, v_d, accelerations)
    contact = np.zeros_like(torques)
    pushes = constraint is not None and np.isfinite(table.lam).all()
    if pushes:
        contact = np.einsum("kmi,km->ki", constraint.jacobians(q_d), table.lam[rows])
        torques += contact
    limits = robot.effort_limits
    over = np.argwhere(np.abs(torques) > limits)
    if over.size:
        k, i = over[0]
        rest = np.zeros((1, robot.nv))
        static = robot.inverse_dynamics_along(q_d[k : k + 1], rest, rest)[0] + contact[k]
        what = "M q̈_d + C q̇_d + G + J_Φᵀ λ_d" if pushes else "M q̈_d + C q̇_d + G"
        change = (
            f"the arm's weight{' and the push' if pushes else ''} alone need "
            f"{abs(static[i]):.4g} N·m there: choose another posture"
            f"{' or a smaller force' if pushes else ''}"
            if abs(static[i]) > limits[i]
            else "slow the path (a longer period or ramp)"
        )
        raise InvalidParameterError(
            f"the reference asks joint '{names[i]}' for an effort ({what}) of "
            f"{abs(torques[k, i]):.4g} N·m at t = {grid[rows][k]:.4g} s, beyond its limit "
            f"{limits[i]:.4g} N·m (URDF): the arm cannot follow it; {change}"
        )
