r"""A force loop closed through the measured constraint force: filtered proportional–integral.

Every law of issue #12 (``fnn-smc-pi``, ``hybrid-rc``, ``parallel-cs``, ``impedance``) corrects
its force command with the same dynamic loop on the measured force λ_meas (m,) [N], in the
paper's sign (the surface acts on the tool with −λ∇φ). With e = λ_meas − λ_d, at a control call
h [s] after the previous one,

.. math::

    e_f ← e_f + α (e − e_f), \quad α = \frac{h}{τ_f + h}, \qquad
    I ← I + K_I\, h\, e_f, \qquad u = K_P e_f + I,

(α = 1 for τ_f = 0, and at the first call, which starts the filter on the first measurement).
The law then asks for the force λ_d − u. The filter acts on the measurement, so both terms see
the filtered error: this is exactly the loop whose characteristic polynomial
:func:`hybridctl.controllers.stability.force_loop_polynomial` gives,

.. math:: (z − 1)(z − a) z^{n−1} + α (K_P (z − 1) + g z) = 0, \qquad a = 1 − α, \; g = K_I T,

for a loop delay of n control periods of T [s] (:func:`~hybridctl.controllers.stability.loop_delay`:
n = 1 for the ideal sensor or a sampled sensor without latency at the control rate, n = 2 with
one sample of latency). The loop is stable iff every root is inside the unit circle
(:meth:`ForceLoopGains.radius`). At the defaults (K_P = 0.25, K_I = 250 1/s, no filter) and a
1 kHz control rate, g = 0.25 and the spectral radius is 0.81 (n = 1), 0.77 (n = 2) and 0.71
(n = 3); at a control call every 0.1 ms step, g = 0.025 and the loop is slower and further
inside its bound.

The integral is clamped to ± ``integral_limit`` [N] (anti-windup: where the constraint loses
rank, as the paper's arm does at q1 = 0, the torque has no authority on λ and the integral would
otherwise wind up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from hybridctl.controllers.gains import _gain, _validate, as_vector
from hybridctl.controllers.stability import check_force_loop, force_loop_radius

__all__ = [
    "ForceLoopGains",
    "ForceLoopLaw",
    "ForceLoopMemory",
    "force_loop_correction",
    "force_loop_fields",
]


def force_loop_fields() -> dict[str, Any]:
    """The dataclass fields of the force loop's gains, for a law's gains dataclass to include
    (``k_p_force`` [-], ``k_i_force`` [1/s], ``force_filter`` [s], ``integral_limit`` [N])."""
    return {
        "k_p_force": field(default=0.25, metadata=_gain("-", "constraint")),
        "k_i_force": field(default=250.0, metadata=_gain("1/s", "constraint")),
        "force_filter": field(default=0.0, metadata=_gain("s")),
        "integral_limit": field(default=1e3, metadata=_gain("N", positive=True)),
    }


class ForceLoopLaw(NamedTuple):
    """The force loop's gains, as compiled code reads them."""

    k_p: np.ndarray
    """K_P per constraint (m,) [-]."""
    k_i: np.ndarray
    """K_I per constraint (m,) [1/s]."""
    time_constant: float
    """τ_f of the measurement filter [s] (0: none)."""
    integral_limit: float
    """Bound on |I| [N] (anti-windup)."""


class ForceLoopMemory(NamedTuple):
    """The force loop's state, updated in place."""

    filtered: np.ndarray
    """e_f (m,) [N]."""
    integral: np.ndarray
    """I (m,) [N]."""
    clock: np.ndarray
    """(time of the last call [s], whether there was one) (2,)."""

    @classmethod
    def zeros(cls, m: int) -> ForceLoopMemory:
        """The initial state of m constraints (nothing measured yet)."""
        return cls(np.zeros(m), np.zeros(m), np.zeros(2))

    def reset(self) -> None:
        """Back to the initial state, in place."""
        self.filtered[:] = 0.0
        self.integral[:] = 0.0
        self.clock[:] = 0.0


@njit(cache=True)
def force_loop_correction(
    law: ForceLoopLaw, memory: ForceLoopMemory, error: np.ndarray, t: float
) -> np.ndarray:
    """u = K_P e_f + I (m,) [N] after the update of e_f and I at time t [s] with the measured
    error e = λ_meas − λ_d (m,) [N] (the module docstring); the law asks for λ_d − u."""
    clock = memory.clock
    started = clock[1] > 0.0
    h = max(t - clock[0], 0.0) if started else 0.0
    tau = law.time_constant
    alpha = 1.0 if (tau <= 0.0 or not started) else h / (tau + h)
    limit = law.integral_limit
    u = np.empty(error.shape[0])
    for j in range(error.shape[0]):
        memory.filtered[j] += alpha * (error[j] - memory.filtered[j])
        integral = memory.integral[j] + law.k_i[j] * h * memory.filtered[j]
        memory.integral[j] = min(limit, max(-limit, integral))
        u[j] = law.k_p[j] * memory.filtered[j] + memory.integral[j]
    clock[0] = t
    clock[1] = 1.0
    return u


@dataclass(frozen=True)
class ForceLoopGains:
    """The force loop's gains on their own (the laws' gains dataclasses carry the same fields).

    Attributes:
        k_p_force: K_P per constraint [-] (0.25).
        k_i_force: K_I per constraint [1/s] (250: 0.25 per period at 1 kHz).
        force_filter: τ_f of the measurement filter [s] (0: none).
        integral_limit: anti-windup bound on the integral [N] (1000).

    Raises:
        InvalidParameterError: a gain of the wrong type, not finite, or out of its range.
    """

    k_p_force: Any = field(default=0.25, metadata=_gain("-", "constraint"))
    k_i_force: Any = field(default=250.0, metadata=_gain("1/s", "constraint"))
    force_filter: float = field(default=0.0, metadata=_gain("s"))
    integral_limit: float = field(default=1e3, metadata=_gain("N", positive=True))

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def of(cls, gains: Any) -> ForceLoopGains:
        """The force-loop part of a law's gains (any object with these four fields)."""
        return cls(*(getattr(gains, f.name) for f in fields(cls)))

    def law(self, m: int) -> ForceLoopLaw:
        """The compiled record for m constraints."""
        return ForceLoopLaw(
            as_vector(self.k_p_force, m, "k_p_force", "-"),
            as_vector(self.k_i_force, m, "k_i_force", "1/s"),
            float(self.force_filter),
            float(self.integral_limit),
        )

    def per_period(self, control_period: float) -> tuple[float, float, float]:
        """(K_P, g = K_I T, α) of the loop at a control period T [s], the largest entries."""
        k_p = float(np.max(np.asarray(self.k_p_force, dtype=float)))
        g = float(np.max(np.asarray(self.k_i_force, dtype=float))) * control_period
        tau = float(self.force_filter)
        alpha = 1.0 if tau <= 0.0 else control_period / (tau + control_period)
        return k_p, g, alpha

    def radius(self, delay: int, control_period: float) -> float:
        """The spectral radius [-] of the loop (stable below 1) for a delay of ``delay``
        control periods of ``control_period`` [s]
        (:func:`~hybridctl.controllers.stability.force_loop_radius`)."""
        k_p, g, alpha = self.per_period(control_period)
        if g == 0.0:
            return force_loop_radius(delay, k_p, 0.0, alpha)
        return force_loop_radius(delay, k_p, g, alpha)

    def check(self, delay: int, control_period: float, *, strict: bool = True) -> float:
        """Check g = K_I T against its discrete bound at this K_P, delay and filter (the raise-
        or-warn policy of :func:`~hybridctl.controllers.stability.check_force_loop`); returns
        the bound on g [-]."""
        k_p, g, alpha = self.per_period(control_period)
        check_force_loop("k_p_force", k_p, delay, "proportional", alpha=alpha, strict=strict)
        if g == 0.0:
            return math.inf
        return check_force_loop(
            "k_i_force·T", g, delay, "integral", alpha=alpha, k_p=k_p, strict=strict
        )
