r"""A force loop closed through the measured constraint force: filtered proportional–integral.

Every law that closes the force loop through a measurement (``fnn-smc-pi``, ``hybrid-rc``,
``parallel-cs``, ``impedance``) corrects its force command with the same dynamic loop on the
measured force λ_meas (m,) [N], in the paper's sign (the surface acts on the tool with −λ∇φ).
With e = λ_meas − λ_d, at a control call h [s] after the previous one,

.. math::

    e_f ← e_f + α (e − e_f), \quad α = \frac{h}{τ_f + h}, \qquad
    I ← I + K_I\, h\, e_f, \qquad u = K_P e_f + I,

(α = 1 for τ_f = 0, and at the first call, which starts the filter on the first measurement).
The law then asks for the force λ_d − u. The filter acts on the measurement, so both terms see
the filtered error: this is exactly the loop whose characteristic polynomial
:func:`hybridctl.controllers.stability.force_loop_polynomial` gives,

.. math:: (z − 1)(z − a) z^{n−1} + α (K_P (z − 1) + g z) = 0, \qquad a = 1 − α, \; g = K_I T,

for a loop delay of n control periods of T [s]
(:func:`~hybridctl.controllers.stability.state_loop_delay`: n = 1 for the ideal sensor, whose
force is the previous step's for a law that closes the loop through its own state, or a sampled
sensor without latency at the control rate; n = 2 with one sample of latency). The loop is
stable iff every root is inside the unit circle (:meth:`ForceLoopGains.radius`).

**Defaults.** K_P = 0.25, no filter, and K_I left at None: sized for the run on the contact the
plant simulates (:func:`hybridctl.controllers.sizing.contact_integral_gain`, called by the laws'
``prepare_run`` with the run's control period T_c, loop delay n and contact): on a rigid
contact K_I T_c = ½ of the rigid bound on g at that n, K_P and filter — 0.75 (n = 1), 0.47
(n = 2) without filter, i.e. K_I = 7500 1/s at T_c = 0.1 ms and n = 1 (the paper's rate,
sampled sensor); on a compliant contact 0.3 of the bound of its sampled mass–spring–damper
(:mod:`hybridctl.controllers.contact_stability`: 0.45–0.54 on the realistic world's contact at
1 kHz and n = 2, so K_I ≈ 140–160 1/s). Before a run (a law built and not yet run) K_I is sized
for T_c = 1 ms, n = 1 and a rigid contact (1500 1/s).

The integral is clamped to ± ``integral_limit`` [N] (where the constraint loses rank, as the
paper's arm does at q1 = 0, the torque has no authority on λ and the integral would otherwise
wind up); the laws that keep contact freeze it while the tool is off a one-sided surface
(:func:`force_loop_update`, :mod:`hybridctl.controllers.force_channel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from hybridctl.controllers.call_clock import called_before, no_call, record_call, since_last_call
from hybridctl.controllers.gains import _gain, _resolved, _validate, as_vector
from hybridctl.controllers.stability import (
    WARN_FRACTION,
    GainCheck,
    check_force_loop,
    force_loop_bound,
    force_loop_radius,
)

__all__ = [
    "ForceLoopGains",
    "ForceLoopLaw",
    "ForceLoopMemory",
    "force_loop_correction",
    "force_loop_update",
]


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
    last_call: np.ndarray
    """The time of the last call (1,) [s], NaN before the first
    (:mod:`~hybridctl.controllers.call_clock`)."""

    @classmethod
    def zeros(cls, m: int) -> ForceLoopMemory:
        """The initial state of m constraints (nothing measured yet)."""
        return cls(np.zeros(m), np.zeros(m), no_call())

    def reset(self) -> None:
        """Back to the initial state, in place."""
        self.filtered[:] = 0.0
        self.integral[:] = 0.0
        self.last_call[:] = np.nan


@njit(cache=True)
def force_loop_update(
    law: ForceLoopLaw, memory: ForceLoopMemory, error: np.ndarray, t: float, integrate: bool
) -> np.ndarray:
    """u = K_P e_f + I (m,) [N] after the update of e_f and, where ``integrate``, of I at time
    t [s] with the measured error e = λ_meas − λ_d (m,) [N] (the module docstring; a frozen
    integral keeps its value: conditional integration)."""
    started = called_before(memory.last_call)
    h = since_last_call(memory.last_call, t)
    tau = law.time_constant
    alpha = 1.0 if (tau <= 0.0 or not started) else h / (tau + h)
    limit = law.integral_limit
    u = np.empty(error.shape[0])
    for j in range(error.shape[0]):
        memory.filtered[j] += alpha * (error[j] - memory.filtered[j])
        if integrate:
            integral = memory.integral[j] + law.k_i[j] * h * memory.filtered[j]
            memory.integral[j] = min(limit, max(-limit, integral))
        u[j] = law.k_p[j] * memory.filtered[j] + memory.integral[j]
    record_call(memory.last_call, t)
    return u


@njit(cache=True)
def force_loop_correction(
    law: ForceLoopLaw, memory: ForceLoopMemory, error: np.ndarray, t: float
) -> np.ndarray:
    """u = K_P e_f + I (m,) [N] after the update of e_f and I at time t [s] with the measured
    error e = λ_meas − λ_d (m,) [N] (the module docstring); the law asks for λ_d − u."""
    return force_loop_update(law, memory, error, t, True)


@dataclass(frozen=True)
class ForceLoopGains:
    """The force loop's gains on their own (the laws' gains dataclasses carry the same fields).

    Attributes:
        k_p_force: K_P per constraint [-] (0.25).
        k_i_force: K_I per constraint [1/s] (None: sized for the run's control period and loop
            delay, :func:`hybridctl.controllers.sizing.force_loop_integral_gain`).
        force_filter: τ_f of the measurement filter [s] (0: none).
        integral_limit: anti-windup bound on the integral [N] (1000).
        force_loop_fraction: the fraction of its discrete bound that a sized ``k_i_force`` puts
            K_I T_c at [-] (None: :data:`~hybridctl.controllers.sizing.RIGID_FRACTION` = 0.5 of
            the rigid bound on a rigid contact, :data:`~hybridctl.controllers.sizing.
            COMPLIANT_FRACTION` = 0.3 of the compliant contact's, the bound of the contact the
            plant simulates). Only read when ``k_i_force`` is sized.

    Raises:
        InvalidParameterError: a gain of the wrong type, not finite, or out of its range.
    """

    k_p_force: Any = field(default=0.25, metadata=_gain("-", "constraint"))
    k_i_force: Any = field(default=None, metadata=_gain("1/s", "constraint", sized=True))
    force_filter: float = field(default=0.0, metadata=_gain("s"))
    integral_limit: float = field(default=1e3, metadata=_gain("N", positive=True))
    force_loop_fraction: float | None = field(
        default=None, metadata=_gain("-", positive=True, sized=True)
    )

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def of(cls, gains: Any) -> ForceLoopGains:
        """The force-loop part of a law's gains (any object with these four fields)."""
        return cls(*(getattr(gains, f.name) for f in fields(cls)))

    def law(self, m: int) -> ForceLoopLaw:
        """The compiled record for m constraints.

        Raises:
            InvalidParameterError: ``k_i_force`` still to be sized (None).
        """
        _resolved(self, "k_i_force")
        return ForceLoopLaw(
            as_vector(self.k_p_force, m, "k_p_force", "-"),
            as_vector(self.k_i_force, m, "k_i_force", "1/s"),
            float(self.force_filter),
            float(self.integral_limit),
        )

    def filter_alpha(self, control_period: float, sensor_alpha: float = 1.0) -> float:
        """α [-] of the loop per control period T [s]: the law's filter,
        T / (τ_f + T), or the sensor's ``sensor_alpha`` where that is smaller (the slower of
        the two filters stands for both: an estimate where both filter)."""
        tau = float(self.force_filter)
        alpha = 1.0 if tau <= 0.0 else control_period / (tau + control_period)
        return min(alpha, float(sensor_alpha))

    def per_period(
        self, control_period: float, sensor_alpha: float = 1.0
    ) -> tuple[float, float, float]:
        """(K_P, g = K_I T, α) of the loop at a control period T [s], the largest entries
        (:meth:`filter_alpha` for α)."""
        _resolved(self, "k_i_force")
        k_p = float(np.max(np.asarray(self.k_p_force, dtype=float)))
        g = float(np.max(np.asarray(self.k_i_force, dtype=float))) * control_period
        return k_p, g, self.filter_alpha(control_period, sensor_alpha)

    def radius(self, delay: int, control_period: float, sensor_alpha: float = 1.0) -> float:
        """The spectral radius [-] of the loop (stable below 1) for a delay of ``delay``
        control periods of ``control_period`` [s]
        (:func:`~hybridctl.controllers.stability.force_loop_radius`)."""
        k_p, g, alpha = self.per_period(control_period, sensor_alpha)
        return force_loop_radius(delay, k_p, g, alpha)

    def check(
        self,
        delay: int,
        control_period: float,
        *,
        strict: bool = True,
        sensor_alpha: float = 1.0,
    ) -> float:
        """Check g = K_I T against its discrete bound at this K_P, delay and filter (the raise-
        or-warn policy of :func:`~hybridctl.controllers.stability.check_force_loop`); returns
        the bound on g [-]."""
        k_p, g, alpha = self.per_period(control_period, sensor_alpha)
        check_force_loop("k_p_force", k_p, delay, "proportional", alpha=alpha, strict=strict)
        if g == 0.0:
            return math.inf
        return check_force_loop(
            "k_i_force·T", g, delay, "integral", alpha=alpha, k_p=k_p, strict=strict
        )

    def integral_check(
        self, delay: int, control_period: float, sensor_alpha: float = 1.0
    ) -> GainCheck | None:
        """g = K_I T_c against its discrete bound at this K_P, delay n ≥ 1 and filter, as a
        :class:`~hybridctl.controllers.stability.GainCheck` (what
        :func:`~hybridctl.controllers.stability.gain_checks` lists for a run); None where there
        is nothing to check (K_I = 0, still to be sized, or K_P unstable on its own, which the
        proportional check reports)."""
        if self.k_i_force is None:
            return None
        k_p, g, alpha = self.per_period(control_period, sensor_alpha)
        if g == 0.0 or force_loop_radius(delay, k_p, 0.0, alpha) >= 1.0:
            return None
        bound = force_loop_bound(delay, "integral", alpha=alpha, k_p=k_p)
        filtered = f" and a filter α = {alpha:.3g}" if alpha < 1.0 else ""
        k_i = g / control_period
        return GainCheck(
            "force loop",
            "k_i_force·T_c",
            g,
            bound,
            f"k_i_force·T_c = {k_i:.4g} 1/s · {control_period:g} s = {g:.4g} "
            f"{'≥' if g >= bound else '<'} {bound:.4g}, the discrete stability bound of the "
            f"integral force loop with k_p_force = {k_p:g} closed through a measurement {delay} "
            f"control period(s) old{filtered} (hybridctl.controllers.stability); take "
            f"k_i_force < {WARN_FRACTION * bound / control_period:.4g} 1/s, a smaller delay or "
            "a faster control rate",
        )
