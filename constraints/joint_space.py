"""A constraint given directly in joint space, Φ(q) = 0, with or without its Jacobian."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from constraints.constraint import Constraint
from robots import Robot

__all__ = ["JointSpaceConstraint"]


class JointSpaceConstraint(Constraint):
    """Φ(q) = 0 given as a function of the configuration.

    Args:
        robot: the arm.
        phi: Φ, a function of q (nq,) returning (m,) (a float for m = 1).
        jacobian: J_Φ(q) (m, nv), optional; central differences along the tangent directions of
            the configuration space otherwise (step 1e-6).
        name: a label for metadata.
        independent_joints, branch_hint, rank_tolerance: see :class:`Constraint`.

    J̇_Φ v is always obtained by central differences of J_Φ along v (step 1e-6 on an analytic
    Jacobian, 1e-4 on a finite-difference one, to keep the nested round-off near 1e-6).
    """

    def __init__(
        self,
        robot: Robot,
        phi: Callable[[np.ndarray], Any],
        jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
        *,
        name: str = "joint-space",
        independent_joints: Sequence[str] | None = None,
        branch_hint: Any = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        self._phi = phi
        self._jacobian = jacobian
        self.name = name
        m = np.atleast_1d(np.asarray(phi(robot.neutral()), dtype=float)).size
        super().__init__(
            robot,
            m,
            independent_joints=independent_joints,
            branch_hint=branch_hint,
            rank_tolerance=rank_tolerance,
        )

    def phi(self, q: np.ndarray) -> np.ndarray:
        return np.atleast_1d(np.asarray(self._phi(q), dtype=float))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        if self._jacobian is not None:
            return np.asarray(self._jacobian(q), dtype=float).reshape(self.m, self.robot.nv)
        step = 1e-6
        columns = []
        for i in range(self.robot.nv):
            e = np.zeros(self.robot.nv)
            e[i] = step
            plus = self.phi(self.robot.integrate(q, e))
            minus = self.phi(self.robot.integrate(q, -e))
            columns.append((plus - minus) / (2 * step))
        return np.column_stack(columns)

    def jacobian_time_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        step = 1e-6 if self._jacobian is not None else 1e-4
        plus = self.jacobian(self.robot.integrate(q, step * v))
        minus = self.jacobian(self.robot.integrate(q, -step * v))
        return (plus - minus) / (2 * step)

    def jacobian_dot_times_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.jacobian_time_derivative(q, v) @ v

    def describe(self) -> dict[str, Any]:
        return {"kind": "joint-space", "robot": self.robot.name, "name": self.name}
