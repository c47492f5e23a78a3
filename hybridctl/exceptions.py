"""Errors raised by the control, simulation and reporting package."""

from __future__ import annotations

from robots.exceptions import HybridControlError

__all__ = [
    "HybridControlError",
    "InitialStateError",
    "InvalidParameterError",
    "OutputError",
    "ScenarioError",
    "SimulationDiverged",
    "UnsupportedMovingSurface",
]


class InvalidParameterError(HybridControlError, ValueError):
    """A gain or parameter is non-finite, of the wrong shape, or out of its allowed range."""


class SimulationDiverged(HybridControlError, RuntimeError):
    """A simulation produced a non-finite or runaway state; the message says where and why."""

    def __init__(self, message: str, *, time: float, step: int) -> None:
        self.time = time
        self.step = step
        super().__init__(message)


class ScenarioError(HybridControlError, ValueError):
    """A scenario description is invalid: a misspelt key, an unknown value, an unreachable goal."""


class InitialStateError(HybridControlError, ValueError):
    """The initial state is off the constraint or has a velocity across it."""


class OutputError(HybridControlError, RuntimeError):
    """An output folder or a saved run's file cannot be written or read: the message names it
    and says what is wrong."""


class UnsupportedMovingSurface(InvalidParameterError):
    """A component cannot run on a time-dependent constraint (a surface that moves): raised
    before the run.

    Attributes:
        component: what refuses (a controller's name, a plant's class).
        reason: why, and what would be accepted.
    """

    def __init__(self, component: str, reason: str) -> None:
        self.component = component
        self.reason = reason
        super().__init__(f"{component} cannot run on a moving surface: {reason}")
