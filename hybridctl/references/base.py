r"""What a reference is for the hybrid law: a sample at time t, a table on a grid, and the checks
that a reference fits its constraint and its arm.

A reference gives, at time t, the desired independent coordinates q_a,d with their first two
derivatives, the desired constraint force λ_d, and, for logging and metrics, the full desired
configuration q_d = (q_a,d, ψ(q_a,d)) on the constraint and its velocity v_d = L q̇_a,d.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np

from hybridctl.exceptions import InvalidParameterError

__all__ = [
    "Reference",
    "ReferenceSample",
    "ReferenceTable",
    "check_fits",
    "check_within_limits",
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
