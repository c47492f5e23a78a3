r"""References given in the independent coordinates: any trajectory with any force profile, and
the paper's."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from constraints import Constraint
from hybridctl.references.base import Reference, ReferenceSample, ReferenceTable, no_task_space

__all__ = ["IndependentTrajectory", "PaperReference"]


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
