"""Sampled-data control: the controller's rate and its computation delay."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridctl.exceptions import InvalidParameterError

__all__ = ["ControlTiming"]


@dataclass(frozen=True)
class ControlTiming:
    """When the controller runs and when its torque acts.

    The controller runs at t = j·T_c; its torque is held between control instants (zero-order
    hold) while the plant integrates at its own step dt; with ``delay`` = 1 the torque computed
    at instant j acts from instant j + 1 (one period of computation delay; zero torque during
    the first period).

    Attributes:
        rate: the control rate 1/T_c [Hz]; None for control at every simulation step.
        delay: 0 or 1 control period of computation delay.
    """

    rate: float | None = None
    delay: int = 0

    def __post_init__(self) -> None:
        if self.rate is not None and not (np.isfinite(self.rate) and self.rate > 0):
            raise InvalidParameterError(f"control rate must be > 0 [Hz]; got {self.rate!r}")
        if self.delay not in (0, 1):
            raise InvalidParameterError(f"control delay must be 0 or 1 period; got {self.delay!r}")

    def period(self, dt: float) -> int:
        """T_c in simulation steps; T_c must be a whole number of steps dt [s]."""
        if self.rate is None:
            return 1
        steps = 1.0 / (self.rate * dt)
        period = round(steps)
        if period < 1 or abs(steps - period) > 1e-6 * steps:
            raise InvalidParameterError(
                f"the control period 1/{self.rate:g} Hz must be a whole number of simulation "
                f"steps dt = {dt:g} s (it is {steps:.4g} steps): choose dt = 1/(n·{self.rate:g})"
            )
        return period

    @property
    def is_every_step(self) -> bool:
        """Control at every step with no delay (the idealised loop)."""
        return self.rate is None and self.delay == 0

    def describe(self, dt: float) -> dict[str, Any]:
        return {
            "rate_hz": None if self.rate is None else float(self.rate),
            "period_steps": self.period(dt),
            "delay_periods": self.delay,
        }
