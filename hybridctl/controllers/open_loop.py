"""Open-loop torque τ(t) from a function of time (zero by default), for passive motion and tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hybridctl.controllers.base import Command, Controller, ControllerInput

__all__ = ["OpenLoopController"]


class OpenLoopController(Controller):
    """τ = tau(t), no feedback.

    Args:
        nv: number of joints.
        tau: a function of t [s] returning (nv,) [N·m]; τ = 0 when None.
    """

    name = "open-loop"
    moving_surfaces = True  # it reads no constraint

    def __init__(self, nv: int, tau: Callable[[float], np.ndarray] | None = None) -> None:
        self._zero = np.zeros(nv)
        self._tau = tau

    def compute(self, t: float, state: ControllerInput) -> Command:
        return Command(self._zero if self._tau is None else np.asarray(self._tau(t), dtype=float))

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "torque": "zero" if self._tau is None else "function of t"}
