"""The discrete stability bounds of hybridctl.controllers.stability against simulation.

The bounds come from the roots of characteristic polynomials (and closed forms); the loops here
are simulated directly as recursions written from their definitions, independently of those
polynomials: just below a bound the force error dies out, just above it grows. One short run of
the paper's case through the sampled sensor checks the same on the real loop.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from hybridctl import Hardware, SimulationDiverged, simulate
from hybridctl.controllers import FNNSlidingModeController, FNNSMCGains
from hybridctl.controllers.gains import StepLimit
from hybridctl.controllers.stability import (
    check_force_loop,
    check_step,
    force_loop_bound,
    force_loop_radius,
    loop_delay,
    state_loop_delay,
)
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hardware import IdealForceSensor, SampledForceSensor
from hybridctl.hardware.timing import ControlTiming
from hybridctl.scenarios import get_scenario


def simulate_loop(delay, *, k_p=0.0, k_i=0.0, alpha=1.0, steps=3000, disturbance=1.0):
    """|λ − λ_d| over a run of the scalar force loop (λ_d = 0): the measurement is the force
    ``delay`` samples old through the filter y ← y + α(λ_{k−n} − y); the command is
    λ_r = u − K_P y with u ← u − K_I y; the rigid contact gives λ_k = λ_r,k + δ (a constant
    disturbance δ, so that the loop starts away from its equilibrium)."""
    lam = np.zeros(steps)
    y = u = 0.0
    for k in range(steps):
        seen = lam[k - delay] if k >= delay else 0.0
        y = y + alpha * (seen - y)
        u = u - k_i * y
        lam[k] = u - k_p * y + disturbance
        if not abs(lam[k]) < 1e12:
            lam[k:] = np.inf
            break
    if k_i > 0:  # integral action: the error goes to 0
        return np.abs(lam)
    equilibrium = disturbance / (1.0 + k_p)  # proportional: λ = δ / (1 + K) at rest
    return np.abs(lam - equilibrium)


def converges(error):
    return bool(np.isfinite(error).all() and error[-100:].max() < 1e-6 * max(error[:100].max(), 1))


def diverges(error):
    return bool(not np.isfinite(error[-1]) or error[-100:].max() > 1e3 * error[:100].max())


@pytest.mark.parametrize("delay", [1, 2, 3, 5])
def test_the_integral_bound_is_the_closed_form(delay):
    """2 sin(π / (2(2n − 1))): 2, 1, 0.618, …; the numerical search (a filter α → 1) finds
    the same, and the roots sit on the unit circle there."""
    expected = 2.0 * math.sin(math.pi / (2.0 * (2 * delay - 1)))
    assert force_loop_bound(delay, "integral") == pytest.approx(expected, rel=1e-12)
    assert force_loop_bound(delay, "integral", alpha=1 - 1e-12) == pytest.approx(expected, 1e-6)
    assert force_loop_radius(delay, k_i=expected) == pytest.approx(1.0, abs=1e-9)
    assert force_loop_bound(2, "integral") == pytest.approx(1.0)  # the d = 1 + one-step case


@pytest.mark.parametrize(
    "delay, kind, alpha",
    [
        (1, "proportional", 1.0),
        (3, "proportional", 1.0),
        (1, "proportional", 0.3),
        (2, "proportional", 0.5),
        (1, "integral", 1.0),
        (2, "integral", 1.0),
        (4, "integral", 1.0),
        (2, "integral", 0.5),
    ],
)
def test_the_force_loop_converges_just_below_its_bound_and_diverges_just_above(delay, kind, alpha):
    bound = force_loop_bound(delay, kind, alpha=alpha)
    assert 0.0 < bound < math.inf
    gains = {"proportional": "k_p", "integral": "k_i"}
    below = simulate_loop(delay, alpha=alpha, **{gains[kind]: 0.97 * bound})
    above = simulate_loop(delay, alpha=alpha, **{gains[kind]: 1.03 * bound})
    assert converges(below) and diverges(above)


def test_the_proportional_bound_is_one_for_any_delay_and_two_over_alpha_minus_one_filtered():
    for delay in (1, 2, 7):
        assert force_loop_bound(delay) == 1.0
    assert force_loop_bound(1, alpha=0.25) == pytest.approx(2 / 0.25 - 1, rel=1e-9)
    assert force_loop_bound(0) == math.inf  # the ideal sensor: the loop is solved jointly


def test_a_pi_loop_bound_on_k_i_matches_simulation():
    bound = force_loop_bound(2, "integral", k_p=0.3)
    assert 0.0 < bound < force_loop_bound(2, "integral") + 1.0
    assert converges(simulate_loop(2, k_p=0.3, k_i=0.97 * bound))
    assert diverges(simulate_loop(2, k_p=0.3, k_i=1.03 * bound))


def test_check_force_loop_raises_beyond_and_warns_near_the_bound(caplog):
    with pytest.raises(InvalidParameterError, match=r"A_lambda = 10 ≥ 1, .*1 sample"):
        check_force_loop("A_lambda", 10.0, 1)
    with caplog.at_level(logging.WARNING, logger="hybridctl.controllers.stability"):
        assert check_force_loop("A_lambda", [0.2, 0.95], 1) == 1.0
        assert "A_lambda = 0.95 is within 10 %" in caplog.text
        caplog.clear()
        check_force_loop("g", 2.0, 2, "integral", strict=False)
        assert "g = 2 ≥ 1" in caplog.text
        caplog.clear()
        check_force_loop("A_lambda", 0.5, 1)
        check_force_loop("A_lambda", 100.0, 0)  # the ideal sensor
        assert caplog.text == ""


def test_check_step_raises_beyond_the_semi_implicit_euler_bound():
    limit = StepLimit(1000.0, 0.0, "a test mode")
    assert check_step(limit, 1e-3) == pytest.approx(1.0)
    with pytest.raises(InvalidParameterError, match="too large for the closed loop"):
        check_step(limit, 2.5e-3)


def test_the_loop_delay_of_a_sensor_and_a_control_rate():
    dt = 1e-4
    assert loop_delay(IdealForceSensor(), dt) == (0, 1.0)
    assert loop_delay(SampledForceSensor(), dt) == (1, 1.0)
    assert loop_delay(SampledForceSensor(latency=2), dt)[0] == 3
    control = ControlTiming(rate=1000.0, delay=1)  # 10 steps, one period of delay
    assert loop_delay(SampledForceSensor(period=10), dt, control)[0] == 2
    delay, alpha = loop_delay(SampledForceSensor(filter_time_constant=dt), dt)
    assert (delay, alpha) == (1, pytest.approx(0.5))


def test_a_loop_through_the_laws_state_is_at_least_one_period_old():
    """The ideal sensor solves λ with τ₀ + T λ, but a law with T = 0 reads the previous step's
    force: its loop has the delay of a sampled sensor without latency."""
    dt = 1e-4
    assert state_loop_delay(IdealForceSensor(), dt) == (1, 1.0)
    assert state_loop_delay(SampledForceSensor(latency=2), dt) == loop_delay(
        SampledForceSensor(latency=2), dt
    )


@pytest.mark.parametrize("factor, stable", [(0.9, True), (1.1, False)])
def test_the_paper_case_through_the_sampled_sensor_follows_the_bound(factor, stable):
    """The paper's law with A_λ just below / above the bound 1 of a one-sample-old measurement:
    the force error's sample-to-sample swing dies out, or the run diverges naming A_λ."""
    scenario = get_scenario("paper", t_end=0.04)
    law = FNNSlidingModeController(
        scenario.constraint,
        scenario.controller.reference,
        FNNSMCGains.paper(A_lambda=factor * force_loop_bound(1)),
    )
    run = lambda: simulate(  # noqa: E731
        scenario.plant, law, scenario.q0, t_end=0.04, dt=1e-4,
        hardware=Hardware(sensor=SampledForceSensor()),
    )  # fmt: skip
    if not stable:
        with pytest.raises(SimulationDiverged, match=r"Likely cause: A_lambda = 1\.1 ≥ 1"):
            run()
        return
    result = run()
    error = result.lam[:, 0] - result.lam_d[:, 0]
    swing = np.abs(np.diff(error))
    assert result.is_finite() and swing[-50:].max() < 1e-3 * swing[:100].max()


@pytest.mark.parametrize(
    ("delay", "kind", "alpha", "k_p"),
    [(1, "proportional", 1.0, 0.0), (2, "proportional", 0.4, 0.0), (1, "integral", 0.3, 0.1),
     (3, "integral", 1.0, 0.3), (4, "integral", 0.7, 0.0)],
)  # fmt: skip
def test_the_batched_scan_is_the_scalar_radius_at_every_gain(delay, kind, alpha, k_p):
    from hybridctl.controllers.stability import _force_loop_radii, force_loop_radius

    gains = np.geomspace(1e-9, 1e4, 300)
    batched = _force_loop_radii(delay, kind, gains, k_p, alpha)
    proportional = kind == "proportional"
    scalar = [
        force_loop_radius(delay, g if proportional else k_p, 0.0 if proportional else g, alpha)
        for g in gains
    ]
    np.testing.assert_array_equal(batched, scalar)
