r"""Discrete stability bounds of the gains: the force loop through a delayed measurement, and the
mechanical mode under the semi-implicit Euler step.

**The force loop.** On a rigid contact the constraint force answers the torque within the step:
with the force feedback :math:`τ = τ_0 − J_Φ^T K λ_{meas}` the plant's solve
λ = (J_Φ M⁻¹ J_Φᵀ)⁻¹(J_Φ M⁻¹ (τ − h) + J̇_Φ q̇) passes −K λ_meas to λ one for one (the
(J_Φ M⁻¹ J_Φᵀ) factors cancel), so the force error e = λ − λ_d [N] obeys a scalar recursion per
constraint, whatever the arm. Its **loop delay** n [samples] is the number of control periods
between a force and the first force it changes: n = 0 for the ideal sensor (the loop solved
jointly with the torque), n = 1 for the sampled sensor that gives the controller the previous
step's λ (the paper's case with a real sensor), more with latency, a slower sensor or a
computation delay (:func:`loop_delay`). With δ_k the part of λ_k that does not depend on the
measurement (the state's, the disturbance's):

- *proportional* (algebraic) feedback, the paper's λ_r = λ_d − A_λ(λ − λ_d), gain K = A_λ [-]:

  .. math:: e_k = −K e_{k−n} + δ_k, \qquad z^n + K = 0 .

  Every root has modulus :math:`|K|^{1/n}`, so the loop is stable iff **|K| < 1, for every
  n ≥ 1** (the delay changes the frequency of the divergence, not its threshold); n = 0 gives
  e = δ / (1 + K), stable for every K > −1 (bound ∞).

- *integral* feedback :math:`u_k = u_{k−1} + g(λ_d − λ_{meas,k})`, λ_k = u_k + δ_k, gain
  g [-] (per sample):

  .. math:: e_k = e_{k−1} − g e_{k−n} + Δδ_k, \qquad z^n − z^{n−1} + g = 0 .

  For 0 < g small the roots are inside the unit circle (one near 1 − g); they leave it where
  z = e^{iθ} solves z^{n−1}(z − 1) = −g: the modulus gives g = |z − 1| = 2 sin(θ/2), the phase
  (n − 1)θ + (π/2 + θ/2) = π gives θ = π / (2n − 1). So the loop is stable iff

  .. math:: 0 < g < 2 \sin\frac{π}{2(2n − 1)},

  i.e. g < 2 (n = 1), 1 (n = 2), 0.618 (n = 3), 0.445 (n = 4). A law whose force also needs one
  step to follow its command (a measurement d samples old, n = d + 1) has the bound
  2 sin(π / (2(2d + 1))): 1 for d = 1.

- *proportional–integral* (K_P, K_I) with the same loop: (z − 1) z^n + K_P (z − 1) + K_I z = 0;
  the bound on K_I at a given K_P is computed from the roots (:func:`force_loop_bound` with
  ``kind="integral"`` and ``k_p``; no closed form is claimed).

A first-order filter y_k = y_{k−1} + α(λ_{k−n} − y_{k−1}) on the measurement (α ∈ (0, 1] per
control period) multiplies the loop by α z / (z − (1 − α)): the characteristic polynomials become
(z − a) z^{n−1} + α K (proportional; n = 1: stable iff K < 2/α − 1) and
(z − 1)(z − a) z^{n−1} + α (K_P (z − 1) + K_I z) (integral), a = 1 − α. The bound is then found
from the roots (the smallest gain > 0 at which the spectral radius reaches 1, by bisection).

**The mechanical mode.** :class:`~hybridctl.controllers.gains.StepLimit` gives the bound
ω dt + κ dt²/2 < 2 of the semi-implicit Euler step on the fastest mode (ω ≈ k_d / M_ii);
:func:`check_step` applies it with the same raise-or-warn policy.

**Policy** (:func:`check_force_loop`, :func:`check_step`): a gain at or beyond its bound raises
:class:`~hybridctl.exceptions.InvalidParameterError` with ``strict=True`` (the default) and is
logged as a warning with ``strict=False`` (what :func:`hybridctl.simulate` does: a run the user
asked for still runs, and its divergence message names the bound); a gain within 10 % of its
bound (≥ :data:`WARN_FRACTION` of it) is logged as a warning in both cases. Every message names
the gain, its value and the bound.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from hybridctl.controllers.gains import STEP_BOUND, StepLimit
from hybridctl.exceptions import InvalidParameterError
from hybridctl.validation import is_integer

__all__ = [
    "FORCE_LOOP_KINDS",
    "WARN_FRACTION",
    "GainCheck",
    "check_force_loop",
    "check_gains",
    "check_step",
    "force_loop_bound",
    "force_loop_polynomial",
    "force_loop_radius",
    "gain_checks",
    "log_checks",
    "loop_delay",
    "stability_edge",
    "state_loop_delay",
]

logger = logging.getLogger(__name__)

FORCE_LOOP_KINDS = ("proportional", "integral")
"""The force-feedback laws covered: λ_r = λ_d − K e (proportional) and u_k = u_{k−1} − g e
(integral, optionally with a proportional part ``k_p``)."""

WARN_FRACTION = 0.9
"""A gain ≥ this fraction of its bound (within 10 % of it) is logged as a warning."""

_SCAN_TOP = 1e4
"""Largest gain [-] searched for a bound; beyond it the bound is reported as ∞."""


def _check_kind(kind: str) -> None:
    if kind not in FORCE_LOOP_KINDS:
        raise InvalidParameterError(
            f"unknown force-loop kind {kind!r}; known: {', '.join(FORCE_LOOP_KINDS)}"
        )


def _check_loop(delay: int, alpha: float) -> None:
    if not is_integer(delay) or delay < 0:
        raise InvalidParameterError(f"the loop delay must be an integer ≥ 0 samples; got {delay!r}")
    if not (math.isfinite(alpha) and 0.0 < alpha <= 1.0):
        raise InvalidParameterError(f"the filter coefficient α must be in (0, 1]; got {alpha!r}")


def force_loop_polynomial(
    delay: int, k_p: float = 0.0, k_i: float = 0.0, alpha: float = 1.0
) -> np.ndarray:
    r"""The characteristic polynomial of the force loop, highest power first.

    With a = 1 − α and n = ``delay`` ≥ 1:

    - k_i = 0 (proportional): :math:`(z − a) z^{n−1} + α K_P`;
    - otherwise (integral, PI): :math:`(z − 1)(z − a) z^{n−1} + α (K_P (z − 1) + K_I z)`.

    Args:
        delay: loop delay n ≥ 1 [samples] (the module docstring).
        k_p: proportional gain K_P [-].
        k_i: integral gain K_I [-] per sample.
        alpha: filter coefficient α ∈ (0, 1] per sample (1: no filter).
    """
    _check_loop(delay, alpha)
    if delay < 1:
        raise InvalidParameterError("a loop with delay 0 (the ideal sensor) has no recursion")
    poly = _monic_part(delay, alpha, integral=k_i != 0.0)
    if k_i == 0.0:
        return np.polyadd(poly, [alpha * k_p])
    return np.polyadd(poly, [alpha * (k_p + k_i), -alpha * k_p])


def _monic_part(delay: int, alpha: float, *, integral: bool) -> np.ndarray:
    """(z − a) z^{n−1}, times (z − 1) for a loop with an integral (a = 1 − α)."""
    shift = np.zeros(delay)
    shift[0] = 1.0  # z^{n−1}
    poly = np.polymul([1.0, -(1.0 - alpha)], shift)  # (z − a) z^{n−1}
    return np.polymul([1.0, -1.0], poly) if integral else poly


def _force_loop_radii(
    delay: int, kind: str, gains: np.ndarray, k_p: float, alpha: float
) -> np.ndarray:
    """:func:`force_loop_radius` at every gain of ``gains`` (K_P for ``"proportional"``, K_I
    at ``k_p`` for ``"integral"``; every gain > 0), in one batched eigenvalue call: the
    polynomials of :func:`force_loop_polynomial` (its monic part, then the gain's terms added
    as there) and the companion matrices of :func:`numpy.roots`."""
    integral = kind == "integral"
    polynomials = np.tile(_monic_part(delay, alpha, integral=integral), (gains.size, 1))
    if integral:
        polynomials[:, -2] += alpha * (k_p + gains)
        polynomials[:, -1] += -alpha * k_p
    else:
        polynomials[:, -1] += alpha * gains
    while polynomials.shape[1] > 2 and not polynomials[:, -1].any():
        polynomials = polynomials[:, :-1]  # roots at 0, which numpy.roots leaves out too
    order = polynomials.shape[1] - 1
    companions = np.zeros((gains.size, order, order))
    companions[:, 0, :] = -polynomials[:, 1:] / polynomials[:, :1]
    companions[:, np.arange(1, order), np.arange(order - 1)] = 1.0
    return np.abs(np.linalg.eigvals(companions)).max(axis=1)  # type: ignore[no-any-return]


def force_loop_radius(delay: int, k_p: float = 0.0, k_i: float = 0.0, alpha: float = 1.0) -> float:
    """The spectral radius [-] of the force loop (stable below 1): the largest modulus of the
    roots of :func:`force_loop_polynomial`; 0 for the ideal sensor (delay 0, no recursion)."""
    _check_loop(delay, alpha)
    if delay == 0:
        return 0.0
    return float(np.max(np.abs(np.roots(force_loop_polynomial(delay, k_p, k_i, alpha)))))


def force_loop_bound(
    delay: int, kind: str = "proportional", *, alpha: float = 1.0, k_p: float = 0.0
) -> float:
    """The largest stable gain of the force loop [-] (stable for gains in [0, bound)).

    Closed forms without a filter (the module docstring): 1 for ``"proportional"`` (any
    n ≥ 1), 2 sin(π / (2(2n − 1))) for ``"integral"`` with k_p = 0. With a filter (α < 1) or a
    proportional part (k_p > 0) the bound is the smallest gain at which the spectral radius
    reaches 1 (a scan and a bisection to 1e-12 relative). ∞ for delay 0 (the ideal sensor) or
    when no gain up to 1e4 destabilises the loop.

    Args:
        delay: loop delay n ≥ 0 [samples] (:func:`loop_delay`).
        kind: ``"proportional"`` (K, the paper's A_λ) or ``"integral"`` (g = K_I per sample).
        alpha: measurement filter coefficient α ∈ (0, 1] per sample (1: no filter).
        k_p: for ``"integral"``, the proportional gain K_P [-] that accompanies it.

    Raises:
        InvalidParameterError: an unknown kind, a negative delay, α outside (0, 1], or an
            integral loop whose k_p alone is already unstable.
    """
    _check_kind(kind)
    _check_loop(delay, alpha)
    if delay == 0:
        return math.inf
    if alpha == 1.0:
        if kind == "proportional":
            return 1.0
        if k_p == 0.0:
            return 2.0 * math.sin(math.pi / (2.0 * (2 * delay - 1)))

    def radius(gain: float) -> float:
        if kind == "proportional":
            return force_loop_radius(delay, gain, 0.0, alpha)
        return force_loop_radius(delay, k_p, gain, alpha)

    if kind == "integral" and k_p > 0.0 and force_loop_radius(delay, k_p, 0.0, alpha) >= 1.0:
        raise InvalidParameterError(
            f"the proportional part k_p = {k_p:g} of the force loop is unstable on its own for a "
            f"delay of {delay} sample(s) (bound {force_loop_bound(delay, alpha=alpha):.4g})"
        )
    bracket = stability_edge(
        radius,
        np.geomspace(1e-9, _SCAN_TOP, 1200),
        1e-12,
        radii=lambda gains: _force_loop_radii(delay, kind, gains, k_p, alpha),
    )
    return math.inf if bracket is None else 0.5 * (bracket[0] + bracket[1])


def stability_edge(
    radius: Callable[[float], float],
    grid: np.ndarray,
    tolerance: float,
    *,
    radii: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[float, float] | None:
    """(low, high): the gains, ``tolerance`` apart relative to high, between which
    ``radius(gain)`` first reaches 1 along the increasing ``grid`` (scanned, then bisected; low
    stable, high not); None where every gain of the grid is stable. ``radii``, the same radius
    at every gain of an array, scans the grid in one call."""
    if radii is None:
        first = next((i for i, gain in enumerate(grid) if radius(float(gain)) >= 1.0), None)
    else:
        unstable = np.flatnonzero(radii(np.asarray(grid, dtype=float)) >= 1.0)
        first = int(unstable[0]) if unstable.size else None
    if first is None:
        return None
    high = float(grid[first])
    low = 0.0 if first == 0 else float(grid[first - 1])
    while high - low > tolerance * high:
        middle = 0.5 * (low + high)
        if radius(middle) >= 1.0:
            high = middle
        else:
            low = middle
    return low, high


def loop_delay(sensor: Any, dt: float, timing: Any = None) -> tuple[int, float]:
    """The force loop's delay n [control periods] and filter coefficient α per control period.

    For the ideal sensor n = 0. For a sampled sensor (``period`` p steps, ``latency`` L samples,
    filter time constant τ_f) under a control period of P steps with a computation delay D
    (:class:`~hybridctl.hardware.timing.ControlTiming`), the measurement used at a control
    instant is at most A = 1 + (p − 1) + L p steps old (the previous step's force, the wait for
    the next sample, the latency), so n = ⌈A / P⌉ + D (an upper bound of a multi-rate loop: the
    exact loop is periodic, and this is its worst case); the filter's decay over one control
    period gives α = 1 − (1 − α_s)^{P/p}, α_s = p dt / (τ_f + p dt).

    Args:
        sensor: a :class:`~hybridctl.hardware.sensors.ForceSensor` (its ``kind``, ``period``,
            ``latency``, ``filter_time_constant``); a sensor of another kind counts as a
            one-sample-old measurement without filter.
        dt: the simulation step [s].
        timing: the control timing (None: control at every step, no delay).
    """
    kind = getattr(sensor, "kind", "ideal")
    delay_periods = int(getattr(timing, "delay", 0) or 0)
    period = 1 if timing is None else int(timing.period(dt))
    if kind == "ideal":
        return 0, 1.0
    p = int(getattr(sensor, "period", 1))
    latency = int(getattr(sensor, "latency", 0))
    age = 1 + (p - 1) + latency * p
    n = -(-age // period) + delay_periods
    tau_f = float(getattr(sensor, "filter_time_constant", 0.0))
    alpha_s = p * dt / (tau_f + p * dt)
    alpha = 1.0 - (1.0 - alpha_s) ** (period / p)
    return max(n, 1), float(min(1.0, max(alpha, 1e-12)))


def state_loop_delay(sensor: Any, dt: float, timing: Any = None) -> tuple[int, float]:
    """:func:`loop_delay` of a force loop closed through the law's own state (T = 0, the laws of
    :mod:`hybridctl.controllers.force_loop`): at least one control period. The ideal sensor
    solves λ jointly with the torque τ₀ + T λ, but a law with T = 0 reads the force of the step
    before its control instant (``ControllerInput.lam``), the delay of a sampled sensor without
    latency: n = 1, α = 1."""
    delay, alpha = loop_delay(sensor, dt, timing)
    return max(delay, 1), alpha


def _gain_value(value: Any) -> float:
    array = np.abs(np.asarray(value, dtype=float))
    return float(array.max()) if array.size else 0.0


def check_force_loop(
    name: str,
    value: Any,
    delay: int,
    kind: str = "proportional",
    *,
    alpha: float = 1.0,
    k_p: float = 0.0,
    strict: bool = True,
) -> float:
    """Check a force-loop gain against its discrete stability bound (the policy of the module
    docstring) and return the bound.

    Args:
        name: the gain's name, as messages write it (``"A_lambda"``).
        value: the gain, a number or one per constraint (the largest is checked) [-].
        delay: loop delay n ≥ 0 [samples] (:func:`loop_delay`).
        kind: ``"proportional"`` or ``"integral"``.
        alpha: measurement filter coefficient per sample (1: none).
        k_p: for an integral gain, its proportional companion [-].
        strict: raise beyond the bound (True) or log a warning (False).

    Raises:
        InvalidParameterError: ``strict`` and the gain ≥ its bound; the message names the gain,
            its value, the bound and the loop (delay, filter).
    """
    bound = force_loop_bound(delay, kind, alpha=alpha, k_p=k_p)
    gain = _gain_value(value)
    if gain < WARN_FRACTION * bound:
        return bound
    loop = (
        f"the {kind} force loop closed through a measurement {delay} sample(s) old"
        + (f" and a filter α = {alpha:.3g}" if alpha < 1.0 else "")
        + (f" with k_p = {k_p:g}" if kind == "integral" and k_p else "")
    )
    if gain >= bound:
        message = (
            f"{name} = {gain:.4g} ≥ {bound:.4g}, the discrete stability bound of {loop}: the "
            f"force error grows every sample (see hybridctl.controllers.stability); take "
            f"{name} < {WARN_FRACTION * bound:.4g}, a smaller delay, or the ideal sensor"
        )
        if strict:
            raise InvalidParameterError(message)
        logger.warning("%s", message)
    else:
        logger.warning(
            "%s = %.4g is within %d %% of %.4g, the discrete stability bound of %s: the force "
            "error decays slowly and rings",
            name,
            gain,
            round(100 * (1 - WARN_FRACTION)),
            bound,
            loop,
        )
    return bound


def check_step(limit: StepLimit, dt: float, *, strict: bool = True) -> float:
    """Check the step dt [s] against the fastest mechanical mode (:class:`StepLimit`) with the
    policy of the module docstring, and return ω dt + κ dt²/2 [-] (stable below 2).

    Raises:
        InvalidParameterError: ``strict`` and ω dt + κ dt²/2 ≥ 2 (the message is
            :meth:`StepLimit.message`: the gain, the inertia, ω dt and the largest step).
    """
    number = limit.step_number(dt)
    if number >= STEP_BOUND:
        if strict:
            raise InvalidParameterError(limit.message(dt))
        logger.warning("%s", limit.message(dt))
    elif number >= WARN_FRACTION * STEP_BOUND:
        logger.warning(
            "dt = %g s is within %d %% of the step bound of the closed loop's fastest mode "
            "(%s): ω·dt + κ·dt²/2 = %.4g, bound %g; the run may ring",
            dt,
            round(100 * (1 - WARN_FRACTION)),
            limit.source,
            number,
            STEP_BOUND,
        )
    return number


class GainCheck(NamedTuple):
    """One gain (or the step) against its discrete stability bound."""

    kind: str
    """``"step"`` (the simulation step dt on the fastest mode), ``"control period"`` (the same
    mode under a torque held over T_c > dt) or ``"force loop"``."""
    name: str
    """The gain, as messages name it (``"A_lambda"``; ``"dt"`` / ``"T_c"`` for the steps)."""
    value: float
    """ω h + κ h²/2 [-] for a step h; the gain's largest entry for a force-loop gain."""
    bound: float
    """The stability bound of ``value``."""
    message: str
    """One line: the gain, its value, the bound and what makes it."""

    @property
    def violated(self) -> bool:
        """value ≥ bound: the loop is unstable."""
        return self.value >= self.bound

    @property
    def near(self) -> bool:
        """Within 10 % of the bound (and below it)."""
        return WARN_FRACTION * self.bound <= self.value < self.bound


def gain_checks(
    controller: Any,
    mass_matrix: np.ndarray,
    dt: float,
    *,
    sensor: Any = None,
    timing: Any = None,
    viscous: Any = 0.0,
) -> list[GainCheck]:
    """Every stability check of a controller's gains at one configuration (no logging).

    The mechanical mode comes from the gains' ``step_limit(M, viscous)``
    (:class:`~hybridctl.controllers.gains.StepLimit`), checked at the step dt and, when the
    controller runs every T_c = P dt with P > 1, at T_c (the torque is held over T_c: the same
    bound, an estimate for the sampled-data loop). The force loop is checked when the controller
    feeds the measured force back (``closes_force_loop``): each gain of the gains'
    ``force_loop_gains()`` (name → (value, kind)) against :func:`force_loop_bound` at the delay
    and filter of :func:`loop_delay`; a gains' ``integral_check(delay, T_c, α)`` (the force loop
    of :mod:`hybridctl.controllers.force_loop`) adds its g = K_I T_c against its bound at the
    delay of :func:`state_loop_delay`. A law's gains declare these methods to be checked; a
    law without them (a user's own) has nothing checked.

    Args:
        controller: a :class:`~hybridctl.controllers.base.Controller` (its ``gains``).
        mass_matrix: M(q) (nv, nv) of the plant at the configuration.
        dt: the simulation step [s].
        sensor: the force sensor (None: the ideal one).
        timing: the :class:`~hybridctl.hardware.timing.ControlTiming` (None: every step).
        viscous: the plant's viscous friction, a scalar or (nv,) [N·m·s/rad].
    """
    gains = getattr(controller, "gains", None)
    checks: list[GainCheck] = []
    step_limit = getattr(gains, "step_limit", None)
    if step_limit is not None:
        try:
            limit = step_limit(mass_matrix, viscous)
        except InvalidParameterError:  # gains sized for a model of other joints than the plant's
            limit = None
        if limit is not None:
            checks.append(
                GainCheck("step", "dt", limit.step_number(dt), STEP_BOUND, limit.message(dt))
            )
            period = 1 if timing is None else int(timing.period(dt))
            if period > 1:
                held = period * dt
                checks.append(
                    GainCheck(
                        "control period",
                        "T_c",
                        limit.step_number(held),
                        STEP_BOUND,
                        "the control period T_c = " + limit.message(held).removeprefix("dt = "),
                    )
                )
    integral_check = getattr(gains, "integral_check", None)
    if integral_check is not None and getattr(controller, "closes_force_loop", False):
        delay, alpha = state_loop_delay(sensor, dt, timing)
        period = 1 if timing is None else int(timing.period(dt))
        check = integral_check(delay, period * dt, alpha)
        if check is not None:
            checks.append(check)
    force_gains = getattr(gains, "force_loop_gains", None)
    if force_gains is not None and getattr(controller, "closes_force_loop", False):
        delay, alpha = loop_delay(sensor, dt, timing)
        if delay > 0:
            for name, (value, kind) in force_gains().items():
                bound = force_loop_bound(delay, kind, alpha=alpha)
                gain = _gain_value(value)
                filtered = f" and a filter α = {alpha:.3g}" if alpha < 1.0 else ""
                checks.append(
                    GainCheck(
                        "force loop",
                        name,
                        gain,
                        bound,
                        f"{name} = {gain:.4g} {'≥' if gain >= bound else '<'} {bound:.4g}, the "
                        "discrete stability bound "
                        f"of the {kind} force loop closed through a measurement {delay} "
                        f"sample(s) old{filtered} (hybridctl.controllers.stability); take "
                        f"{name} < {WARN_FRACTION * bound:.4g}, a smaller delay, or the ideal "
                        "sensor",
                    )
                )
    return checks


def check_gains(
    controller: Any,
    mass_matrix: np.ndarray,
    dt: float,
    *,
    sensor: Any = None,
    timing: Any = None,
    viscous: Any = 0.0,
    strict: bool = True,
    skip: tuple[str, ...] = (),
) -> list[GainCheck]:
    """:func:`gain_checks` with the policy of the module docstring: raise (``strict``) or warn
    for a violated bound, warn within 10 % of one; checks whose kind is in ``skip`` are left
    out. Returns the checks made.

    Raises:
        InvalidParameterError: ``strict`` and a bound violated (the message names every one).
    """
    checks = [
        c
        for c in gain_checks(
            controller, mass_matrix, dt, sensor=sensor, timing=timing, viscous=viscous
        )
        if c.kind not in skip
    ]
    violated = [c.message for c in checks if c.violated]
    if violated and strict:
        raise InvalidParameterError("; ".join(violated))
    log_checks(checks)
    return checks


def log_checks(checks: list[GainCheck], log: logging.Logger = logger) -> None:
    """Log a warning on ``log`` for each violated check (its message) and for each within
    ``1 - WARN_FRACTION`` of its bound (name, value, bound and kind)."""
    for check in checks:
        if check.violated:
            log.warning("%s", check.message)
        elif check.near:
            log.warning(
                "%s = %.4g is within %d %% of its stability bound %.4g (%s)",
                check.name,
                check.value,
                round(100 * (1 - WARN_FRACTION)),
                check.bound,
                check.kind,
            )
