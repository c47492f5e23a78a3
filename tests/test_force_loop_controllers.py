"""The force loop through the measurement (force_loop.py) and the paper's law with it
(fnn-smc-pi): the kernel against its recursion, its stability against stability.py's roots, the
law against its textbook form, the object path against the compiled one, short runs."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl import Hardware, SimulationDiverged, SimulationOptions, registry, simulate
from hybridctl.controllers.fnn_smc_pi import FNNSlidingModePIController, FNNSMCPIGains
from hybridctl.controllers.force_loop import (
    ForceLoopGains,
    ForceLoopMemory,
    force_loop_correction,
)
from hybridctl.hardware import SampledForceSensor
from hybridctl.hardware.timing import ControlTiming
from hybridctl.scenarios import get_scenario


def test_the_force_loop_is_its_filtered_pi_recursion():
    gains = ForceLoopGains(k_p_force=0.3, k_i_force=200.0, force_filter=2e-3, integral_limit=5.0)
    law, memory = gains.law(2), ForceLoopMemory.zeros(2)
    rng = np.random.default_rng(0)
    errors = rng.normal(size=(50, 2))
    times = np.cumsum(rng.uniform(1e-4, 2e-3, size=50))
    filtered, integral, last = np.zeros(2), np.zeros(2), None
    for t, e in zip(times, errors, strict=True):
        h = 0.0 if last is None else t - last
        alpha = 1.0 if last is None else h / (2e-3 + h)
        filtered = filtered + alpha * (e - filtered)
        integral = np.clip(integral + 200.0 * h * filtered, -5.0, 5.0)
        last = t
        u = force_loop_correction(law, memory, e, t)
        np.testing.assert_allclose(u, 0.3 * filtered + integral, rtol=1e-13, atol=1e-15)
    memory.reset()
    np.testing.assert_array_equal(memory.integral, 0.0)


@pytest.mark.parametrize("delay", [1, 2, 3])
@pytest.mark.parametrize("filter_time", [0.0, 1e-3])
def test_the_kernel_converges_below_its_bound_and_diverges_above(delay, filter_time):
    """Frozen contact: λ_k = λ_d − u_k + δ with u fed the force n samples old; the kernel's loop
    converges just below stability.py's bound on K_I T and diverges just above it."""
    from hybridctl.controllers.stability import force_loop_bound

    period, k_p = 1e-3, 0.2
    alpha = 1.0 if filter_time == 0 else period / (filter_time + period)
    bound = force_loop_bound(delay, "integral", alpha=alpha, k_p=k_p)
    for factor, converges in ((0.95, True), (1.05, False)):
        gains = ForceLoopGains(k_p_force=k_p, k_i_force=factor * bound / period,
                               force_filter=filter_time, integral_limit=1e12)  # fmt: skip
        law, memory = gains.law(1), ForceLoopMemory.zeros(1)
        radius = gains.radius(delay, period)
        assert (radius < 1.0) == converges
        lam_d, delta = -10.0, 3.0
        forces = [np.array([0.0])] * delay
        for k in range(4000):
            u = force_loop_correction(law, memory, forces[-delay] - lam_d, k * period)
            forces.append(lam_d - u + delta)
        error = abs(forces[-1][0] - lam_d)
        assert (error < 1e-3) == converges, (factor, radius, error)


@pytest.mark.parametrize("period", [1e-4, 1e-3, 2e-3])
@pytest.mark.parametrize("delay", [1, 2, 3])
def test_the_sized_integral_gain_follows_the_control_period_and_the_delay(period, delay):
    """K_I T_c = ½ of the rigid bound at (n, K_P): the same point of the bound at every rate, and
    the loop's spectral radius below 1 (and below 0.9) there."""
    from hybridctl.controllers.sizing import RIGID_FRACTION, force_loop_integral_gain
    from hybridctl.controllers.stability import force_loop_bound

    k_i = force_loop_integral_gain(0.25, period, delay)
    bound = force_loop_bound(delay, "integral", k_p=0.25)
    assert k_i * period == pytest.approx(RIGID_FRACTION * bound, rel=1e-12)
    gains = ForceLoopGains(k_i_force=k_i)
    assert gains.radius(delay, period) < 0.9
    assert gains.check(delay, period) > gains.per_period(period)[1]


def _run_on(sensor, dt, control=None, gains=None, name="hybrid-rc"):
    scenario = get_scenario("ur5-plane", t_end=0.01)
    law = registry.controller(name, scenario.constraint, scenario.controller.reference, gains)
    timing = ControlTiming() if control is None else control
    result = simulate(
        scenario.plant, law, scenario.q0, t_end=4 * dt, dt=dt,
        hardware=Hardware(sensor=sensor, control=timing),
    )  # fmt: skip
    return law, result


@pytest.mark.parametrize("name", ["hybrid-rc", "fnn-smc-pi"])
@pytest.mark.parametrize(
    ("dt", "rate", "latency", "delay"),
    [(1e-4, None, 0, 1), (5e-4, 1000.0, 1, 2), (1e-3, 500.0, 3, 4), (1e-3, None, 2, 3)],
)
def test_a_run_sizes_the_left_gains_for_its_rate_and_delay_and_records_them(
    name, dt, rate, latency, delay
):
    from hybridctl.controllers.sizing import force_loop_integral_gain

    control = ControlTiming(rate)
    period = dt * control.period(dt)
    sensor = SampledForceSensor(0.0, 0.0, period=control.period(dt), latency=latency)
    law, result = _run_on(sensor, dt, control, name=name)
    expected = force_loop_integral_gain(0.25, period, delay)  # a rigid contact: ½ of its bound
    assert law.gains.k_i_force == pytest.approx(expected, rel=1e-9)
    assert law.compiled_law().law.force.loop.k_i[0] == pytest.approx(expected, rel=1e-9)
    recorded = result.metadata["controller"]
    assert recorded["gains"]["k_i_force"] == pytest.approx(expected, rel=1e-9)
    assert recorded["sized_for"]["loop_delay"] == delay
    assert recorded["sized_for"]["control_period_s"] == pytest.approx(period)


@pytest.mark.parametrize("name", ["hybrid-rc", "fnn-smc-pi"])
def test_gains_given_explicitly_are_never_resized(name):
    gains = {"k_i_force": 123.0, "k_p_force": 0.1}
    if name == "hybrid-rc":
        gains["omega"] = 17.0
    sensor = SampledForceSensor(0.0, 0.0, latency=2)
    law, result = _run_on(sensor, 1e-4, gains=gains, name=name)
    assert law.gains.k_i_force == 123.0
    assert law.gains.k_p_force == 0.1
    assert result.metadata["controller"]["gains"]["k_i_force"] == 123.0
    assert result.metadata["controller"]["sized_for"]["sized"] == []
    if name == "hybrid-rc":
        assert law.gains.omega == 17.0


def test_an_integral_gain_beyond_its_bound_for_the_runs_delay_is_warned_of(caplog):
    """3000 1/s is 0.3 per period at 0.1 ms (bound 1.5 at n = 1) but 3 at 1 ms: the run's check
    names the gain, its value and the bound."""
    sensor = SampledForceSensor(0.0, 0.0, latency=1)
    with caplog.at_level("WARNING"):
        _run_on(sensor, 1e-4, gains={"k_i_force": 3000.0})
    assert "k_i_force" not in caplog.text
    with caplog.at_level("WARNING"):
        try:
            _run_on(sensor, 1e-3, gains={"k_i_force": 3000.0})
        except SimulationDiverged:  # the run may also stop; the warning came first
            pass
    assert "k_i_force·T_c = 3000 1/s · 0.001 s = 3" in caplog.text


def _paper_gains(**changes):
    paper = {"k_d": (200.0, 80.0), "k_r": (20.0, 10.0), "gamma_w": 5000.0}
    return FNNSMCPIGains(**(paper | {"switching": "boundary-layer"} | changes))


def test_fnn_smc_pi_is_the_sliding_mode_law_plus_the_force_pi():
    """τ = −k_d σ − k_r sat(σ/φ) + J_Φᵀ λ_r + Ŵᵀĥ with Ŵ = 0 at the start, σ = L(ė + k1 e),
    λ_r = λ_d − K_P e − m_n k_d,n J_Φ v (first call: no integral yet; the force channel's normal
    damping on a two-sided contact), T = 0."""
    scenario = get_scenario("paper", t_end=0.1)
    constraint = scenario.constraint
    gains = _paper_gains(k_p_force=0.4)
    law = FNNSlidingModePIController(constraint, scenario.controller.reference, gains)
    from hybridctl.controllers.base import ControllerInput

    q = np.array([0.3, np.pi - 0.6])
    v = np.array([0.2, -0.5])
    lam = np.array([1.5])
    command = law(0.3, ControllerInput(q, v, lam))
    reference = scenario.controller.reference.at(0.3)
    L = constraint.nullspace(q)
    J = constraint.jacobian(q)
    s = (v[0] - reference.v_a[0]) + 10.0 * (q[0] - reference.q_a[0])
    sigma = L[:, 0] * s
    M = constraint.robot.mass_matrix(q)
    damping = gains.damping_rate * (J @ v) / (J @ np.linalg.solve(M, J.T))[0]
    lam_r = reference.lam - 0.4 * (lam - reference.lam) - damping
    expected = (
        -np.array([200.0, 80.0]) * sigma
        - np.array([20.0, 10.0]) * np.clip(sigma / 0.05, -1, 1)
        + J.T @ lam_r
    )
    np.testing.assert_allclose(command.tau, expected, rtol=1e-12)
    np.testing.assert_array_equal(command.force_feedback, 0.0)


def test_fnn_smc_pi_compute_is_the_compiled_law():
    scenario = get_scenario("paper", t_end=0.02)
    runs = []
    for stepper in ("object", "compiled"):
        law = registry.controller("fnn-smc-pi", scenario.constraint, scenario.controller.reference)
        sensor = SampledForceSensor(0.0, 0.0, period=1, latency=1)
        runs.append(
            simulate(
                scenario.plant,
                law,
                scenario.q0,
                t_end=0.02,
                dt=1e-4,
                hardware=Hardware(sensor=sensor),
                options=SimulationOptions(stepper=stepper),
            )
        )
    for signal in ("q", "v", "tau", "lam"):
        np.testing.assert_allclose(
            getattr(runs[0], signal), getattr(runs[1], signal), rtol=1e-10, atol=1e-10
        )


# bounds on a 0.2 s run with a measurement two steps old, at the registry's defaults (sized
# k_d, k_r; K_I sized for the run: K_I·dt = ¼ of the bound at n = 2), measured with margin;
# the paper's force
# error after 0.1 s on both (the paper's start is a rank-loss crossing; on ur5 the law, which
# does not cancel gravity along the normal, starts 35 N off until the integral has caught up)
RUNS = {"paper": (0.05, 4.0), "ur5-plane": (3e-3, 1.5)}


@pytest.mark.parametrize("case", sorted(RUNS))
def test_fnn_smc_pi_tracks_for_0_2_s_with_a_sampled_sensor(case):
    scenario = get_scenario(case, t_end=0.2)
    law = registry.controller("fnn-smc-pi", scenario.constraint, scenario.controller.reference)
    result = simulate(
        scenario.plant, law, scenario.q0, scenario.v0, t_end=0.2, dt=scenario.dt,
        hardware=Hardware(sensor=SampledForceSensor(0.0, 0.0, period=1, latency=1)),
    )  # fmt: skip
    position, force = RUNS[case]
    after = result.t >= 0.1
    assert result.is_finite()
    assert result.tool_point_errors(constraint=scenario.constraint)[after].max() < position
    assert np.abs(result.lam - result.lam_d)[after].max() < force
