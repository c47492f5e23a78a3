r"""Smooth clocks: the quintic ramp 0 → 1, and the ramped traversal of a curve from rest to rest.

The quintic :math:`S(x) = 10x^3 − 15x^4 + 6x^5` on x ∈ [0, 1] has S(0) = 0, S(1) = 1 and zero
first and second derivatives at both ends, so a quantity that moves by S is C² (continuous with
its first two derivatives) where it starts and stops:

.. math::

    S'(x) = 30 x^2 (1 − x)^2, \qquad S''(x) = 60 x (1 − x)(1 − 2x), \qquad
    \int_0^x S = \tfrac52 x^4 − 3 x^5 + x^6 .
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hybridctl.exceptions import InvalidParameterError

__all__ = ["Clock", "check_ramp", "ramped_clock", "smooth_ramp", "smooth_step"]


def smooth_ramp(t: float, duration: float) -> float:
    """0 → 1 over [0, duration] with zero first and second derivatives at both ends (quintic)."""
    if duration <= 0.0 or t >= duration:
        return 1.0
    if t <= 0.0:
        return 0.0
    s = t / duration
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def smooth_step(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S(x), S'(x), S''(x) of the module docstring on an array, x clipped to [0, 1] (S is 0
    before and 1 after, with zero derivatives)."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    value = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
    rate = 30.0 * x * x * (1.0 - x) ** 2
    curvature = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return value, rate, curvature


class Clock(NamedTuple):
    """The nominal time τ of a curve at a time t, with its rates."""

    tau: float
    """τ(t) [s], in [0, nominal]."""
    rate: float
    """dτ/dt [-], 0 at rest and 1 at the cruise speed."""
    acceleration: float
    """d²τ/dt² [1/s]."""


def _rise(x: float) -> tuple[float, float, float]:
    """∫₀ˣ S, S(x), S'(x) for x in [0, 1]."""
    x2 = x * x
    integral = x2 * x2 * (2.5 - 3.0 * x + x2)
    return integral, x2 * x * (10.0 - 15.0 * x + 6.0 * x2), 30.0 * x2 * (1.0 - x) ** 2


def ramped_clock(t: float, ramp: float, nominal: float) -> Clock:
    r"""A curve whose nominal time runs over [0, ``nominal``] [s] at its cruise speed, started
    from rest and stopped at rest: dτ/dt rises from 0 to 1 by the quintic S over the first
    ``ramp`` R [s] and falls back over the last, so the curve lasts D = nominal + R [s].

    .. math::

        τ(t) = R \int_0^{t/R} S \;\; (t < R), \qquad τ = t − R/2 \;\; (R ≤ t ≤ D − R),
        \qquad τ(t) = N − R \int_0^{(D − t)/R} S \;\; (t > D − R),

    held at 0 before t = 0 and at N after D. A point X(τ) of the curve moves with
    ẋ = X'(τ) τ̇ and ẍ = X''(τ) τ̇² + X'(τ) τ̈, both continuous (τ̇ and τ̈ are), and at rest
    with zero acceleration at both ends.

    Raises:
        InvalidParameterError: R ≤ 0, or a curve shorter than its ramp (N < R: the cruise speed
            would never be reached).
    """
    check_ramp(ramp, nominal)
    duration = nominal + ramp
    if t <= 0.0:
        return Clock(0.0, 0.0, 0.0)
    if t >= duration:
        return Clock(nominal, 0.0, 0.0)
    if t < ramp:
        integral, value, slope = _rise(t / ramp)
        return Clock(ramp * integral, value, slope / ramp)
    if t <= duration - ramp:
        return Clock(t - 0.5 * ramp, 1.0, 0.0)
    integral, value, slope = _rise((duration - t) / ramp)
    return Clock(nominal - ramp * integral, value, -slope / ramp)


def check_ramp(ramp: float, nominal: float) -> None:
    """The checks of :func:`ramped_clock` (raises its InvalidParameterError)."""
    if not (math.isfinite(ramp) and ramp > 0.0):
        raise InvalidParameterError(
            f"ramp = {ramp!r} s: the time over which the tool speeds up from rest (and slows "
            "down to rest at the end) must be a finite positive number of seconds"
        )
    if not nominal >= ramp:
        raise InvalidParameterError(
            f"the pattern takes {nominal:.4g} s at its speed, less than its ramp = {ramp:.4g} s: "
            f"give ramp ≤ {nominal:.4g} s, or a larger pattern or a lower speed"
        )
