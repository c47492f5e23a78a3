"""Sampled-data control: a zero-order hold at the control rate, a computation delay, a sampled
force sensor with latency and bias, torque limits and an actuator lag, on both steppers."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl import Hardware, InvalidParameterError, SimulationOptions, simulate
from hybridctl.controllers import FNNSlidingModeController, FNNSMCGains
from hybridctl.hardware import SampledForceSensor
from hybridctl.hardware.actuators import Actuators
from hybridctl.hardware.timing import ControlTiming
from hybridctl.scenarios import get_scenario

DT, T_END, PERIOD = 1e-4, 0.05, 10


def _run(stepper, *, control=None, actuators=None, sensor=None):
    """The paper's case at 1 kHz control with a law whose force loop survives a sampled sensor
    (A_λ = 0.5 < 1, boundary layer)."""
    scenario = get_scenario("paper", t_end=T_END)
    gains = FNNSMCGains.paper(A_lambda=0.5, switching="boundary-layer", boundary_layer=0.05)
    law = FNNSlidingModeController(scenario.constraint, scenario.controller.reference, gains)
    hardware = Hardware(
        SampledForceSensor() if sensor is None else sensor,
        actuators=actuators,
        control=ControlTiming(rate=1.0 / (PERIOD * DT)) if control is None else control,
    )
    return simulate(
        scenario.plant, law, scenario.q0, t_end=T_END, dt=DT, hardware=hardware,
        options=SimulationOptions(stepper=stepper),
    )  # fmt: skip


@pytest.mark.parametrize("stepper", ["compiled", "object"])
def test_the_torque_is_held_over_each_control_period(stepper):
    result = _run(stepper)
    blocks = result.tau[: (len(result.tau) // PERIOD) * PERIOD].reshape(-1, PERIOD, 2)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], PERIOD, axis=1))
    assert np.abs(np.diff(blocks[:, 0], axis=0)).max() > 1e-3  # it changes between periods


def test_both_steppers_take_the_same_sampled_data_steps():
    limits = Actuators(torque_limit=[30.0, 15.0], lag=2e-3)
    timing = ControlTiming(rate=1000.0, delay=1)
    sensor = lambda: SampledForceSensor(0.05, 1e-3, seed=3, period=10, latency=1, bias=0.2)  # noqa: E731
    a = _run("compiled", control=timing, actuators=limits, sensor=sensor())
    b = _run("object", control=timing, actuators=limits, sensor=sensor())
    for signal in ("q", "v", "tau", "lam"):
        np.testing.assert_allclose(a.__dict__[signal], b.__dict__[signal], rtol=1e-12, atol=1e-12)


def test_a_delay_of_one_period_applies_nothing_in_the_first_period():
    result = _run("compiled", control=ControlTiming(rate=1000.0, delay=1))
    np.testing.assert_array_equal(result.tau[:PERIOD], 0.0)
    assert np.abs(result.tau[PERIOD]).max() > 0


@pytest.mark.parametrize("stepper", ["compiled", "object"])
def test_the_torque_limits_are_never_exceeded(stepper):
    limit = np.array([4.0, 2.0])
    result = _run(stepper, actuators=Actuators(torque_limit=limit))
    assert (np.abs(result.tau) <= limit).all()
    assert np.isclose(np.abs(result.tau).max(axis=0), limit).any()  # the limit is reached


def test_urdf_effort_limits_are_the_default():
    robot = get_scenario("ur5-plane", t_end=0.01).constraint.robot
    np.testing.assert_array_equal(
        Actuators().limits(robot), np.asarray(robot.model.effortLimit, dtype=float)
    )


def test_the_measurement_is_the_force_delayed_by_the_latency():
    """Sampled every p steps, L samples late, with a bias: the measurement after the sample of
    λ_k is λ_(k − L p) + bias (no noise, no filter)."""
    p, latency, bias = 10, 2, 0.25
    sensor = SampledForceSensor(period=p, latency=latency, bias=bias)
    sensor.reset(1, DT)
    forces = np.sin(np.arange(200) * 0.1)[:, None]
    for k, lam in enumerate(forces):
        sensor.update(lam)
        if k % p == 0 and k >= latency * p:
            np.testing.assert_allclose(sensor.measure(), forces[k - latency * p] + bias)


def test_a_first_order_lag_smooths_a_step_of_torque():
    from hybridctl.hardware.actuators import actuate

    robot = get_scenario("paper", t_end=0.01).constraint.robot
    state = Actuators(torque_limit=None, lag=1e-3).state(robot, 1e-4)
    command = np.array([1.0, -1.0])
    outputs = np.array([actuate(state, command) for _ in range(200)])
    alpha = 1e-4 / (1e-3 + 1e-4)
    np.testing.assert_allclose(outputs[:, 0], 1.0 - (1.0 - alpha) ** np.arange(1, 201))


def test_the_ideal_sensor_refuses_limits_and_delays():
    with pytest.raises(InvalidParameterError, match="need a sampled sensor"):
        Hardware(actuators=Actuators())
    with pytest.raises(InvalidParameterError, match="need a sampled sensor"):
        Hardware(control=ControlTiming(rate=1000.0, delay=1))


def test_a_control_period_must_be_whole_steps():
    with pytest.raises(InvalidParameterError, match="whole number of simulation steps"):
        ControlTiming(rate=3000.0).period(1e-4)
