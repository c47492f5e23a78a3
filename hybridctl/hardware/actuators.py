r"""The actuators between the controller's torque and the joints: a first-order lag and limits.

.. math:: u_k = u_{k-1} + α (τ_{cmd} − u_{k-1}), \quad α = \frac{dt}{τ_a + dt}, \qquad
          τ_k = \operatorname{clip}(u_k, −τ_{max}, τ_{max})

(no lag: u = τ_cmd). The torque limits default to the URDF's ``effort`` of each joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from numba import njit

from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import compiled_actuators

__all__ = ["ActuatorModel", "ActuatorState", "Actuators", "actuate"]


class ActuatorModel(Protocol):
    """Actuators as a run takes them: ``state(robot, dt)``, a fresh record whose kernel is
    linked by :func:`hybridctl.hooks.compiled_actuators` (the compiled step and the object path
    both call it), and a JSON-serialisable description."""

    def state(self, robot: Any, dt: float) -> Any: ...

    def describe(self, robot: Any) -> dict[str, Any]: ...


class ActuatorState(NamedTuple):
    """The actuators as the compiled step runs them."""

    alpha: float
    """Lag coefficient α (1: no lag)."""
    limit: np.ndarray
    """|τ| ≤ limit (nv,) [N·m]; +inf where a joint has none."""
    output: np.ndarray
    """u, the lagged torque (nv,) [N·m], updated in place."""


@compiled_actuators(ActuatorState)
@njit(cache=True)
def actuate(state: ActuatorState, command: np.ndarray) -> np.ndarray:
    """The torque the joints receive for a commanded torque (see the module docstring)."""
    output, limit, alpha = state.output, state.limit, state.alpha
    tau = np.empty(command.shape[0])
    for i in range(command.shape[0]):
        output[i] = command[i] if alpha >= 1.0 else output[i] + alpha * (command[i] - output[i])
        tau[i] = min(limit[i], max(-limit[i], output[i]))
    return tau


@dataclass(frozen=True)
class Actuators:
    """Torque limits and an optional first-order lag.

    Attributes:
        torque_limit: |τ_i| ≤ limit [N·m]: a scalar, one per joint, ``"urdf"`` (each joint's
            ``effort`` limit, +inf where the URDF gives none) or None (no limit).
        lag: τ_a, the actuator's time constant [s]; 0 for none.
    """

    torque_limit: Any = "urdf"
    lag: float = 0.0
    _checked: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lag) and self.lag >= 0):
            raise InvalidParameterError(f"actuator lag must be ≥ 0 [s]; got {self.lag!r}")
        limit = self.torque_limit
        if limit is None or (isinstance(limit, str) and limit == "urdf"):
            return
        values = np.asarray(limit, dtype=float)
        if values.ndim > 1 or not (values > 0).all() or np.isnan(values).any():
            raise InvalidParameterError(
                f"torque_limit must be 'urdf', None, or positive numbers [N·m]; got {limit!r}"
            )

    def limits(self, robot: Any) -> np.ndarray:
        """The limit of every joint of ``robot`` (nv,) [N·m]."""
        nv = robot.nv
        if self.torque_limit is None:
            return np.full(nv, np.inf)
        if isinstance(self.torque_limit, str):
            effort = np.asarray(robot.model.effortLimit, dtype=float)
            return np.where(effort > 0, effort, np.inf)
        try:
            return np.broadcast_to(np.asarray(self.torque_limit, dtype=float), (nv,)).copy()
        except ValueError:
            raise InvalidParameterError(
                f"torque_limit must be a scalar or have {nv} entries; got {self.torque_limit!r}"
            ) from None

    def state(self, robot: Any, dt: float) -> ActuatorState:
        """The actuators' compiled state for a run at step dt [s]."""
        alpha = 1.0 if self.lag == 0 else dt / (self.lag + dt)
        return ActuatorState(alpha, self.limits(robot), np.zeros(robot.nv))

    def describe(self, robot: Any) -> dict[str, Any]:
        limits = self.limits(robot)
        return {
            "torque_limit_Nm": [None if not np.isfinite(x) else float(x) for x in limits],
            "lag_s": self.lag,
        }
