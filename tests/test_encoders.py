r"""Joint encoders (:mod:`hybridctl.hardware.encoders`): the reading, the velocity estimate, and
that the controller reads only the measured state on every stepper.

The reading is checked on the kernel :func:`~hybridctl.hardware.encoders.read_encoders` against the
module docstring's formulas; the wiring through :func:`hybridctl.simulate` by a Python controller
that records what it is given, and by the compiled stepper against the object one. Every bound
here is analytic: Δ/2 for a quantised angle, and for the velocity estimate of a joint at constant
speed ω from v₀,

.. math:: |\hat v_j − ω| ≤ (1 − α)^j |v_0 − ω| + α Δ / T_c,

(the filter is a convex combination of differences of quantisation errors, each ≤ Δ/2, whose
coefficients sum to at most 2 in absolute value).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
import pytest

import robots
from constraints import Plane, SurfaceConstraint
from hybridctl.controllers.base import Command, Controller, ControllerInput
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hardware import Hardware
from hybridctl.hardware.encoders import Encoders, read_encoders
from hybridctl.hardware.timing import ControlTiming
from hybridctl.plant import JointFriction, RigidPlant
from hybridctl.scenarios import SCENARIOS
from hybridctl.scenarios.paper import paper_constraint
from hybridctl.simulation import SimulationOptions, simulate

CONTINUOUS_ARMS = ["kinova", "double_pendulum_continuous"]
"""Arms with continuous joints (tests/test_arms_continuous.py)."""

PERIOD = 1e-3
"""T_c of the kernel-level readings [s]."""

Reader = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _reader(arm: robots.Robot, encoders: Encoders, readings: int, period: float = PERIOD) -> Reader:
    """One run's encoders on ``arm``: each call takes the next reading of (q, v)."""
    state = encoders.state(arm.nv, readings, period)
    layout = arm.joint_layout()

    def read(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q_measured, v_measured = np.full_like(q, np.nan), np.full_like(v, np.nan)
        read_encoders(state, layout, q, v, q_measured, v_measured)
        return q_measured, v_measured

    return read


def _step(resolution: int) -> float:
    return 2.0 * np.pi / resolution


def _random_configuration(arm: robots.Robot, rng: np.random.Generator) -> np.ndarray:
    return arm.configuration_from_coordinates(rng.uniform(-np.pi, np.pi, arm.nv))


def _alpha(velocity_filter: float, period: float = PERIOD) -> float:
    return period / (velocity_filter + period)


# ----------------------------------------------------------------------------------- the reading
@pytest.mark.parametrize("name", ["ur5", *CONTINUOUS_ARMS])
def test_exact_encoders_read_q_and_v_as_they_are(name, rng):
    arm = robots.load(name)
    encoders = Encoders()
    assert encoders.exact
    read = _reader(arm, encoders, 5)
    for _ in range(5):  # the velocity is the one given, never differentiated
        q, v = _random_configuration(arm, rng), rng.normal(size=arm.nv)
        q_measured, v_measured = read(q, v)
        assert np.array_equal(q_measured, q) and np.array_equal(v_measured, v)


@pytest.mark.parametrize("resolution", [2**12, 1000, 7])
@pytest.mark.parametrize("name", ["ur5", *CONTINUOUS_ARMS])
def test_a_quantised_angle_is_a_whole_number_of_counts_within_half_a_count(name, resolution, rng):
    arm = robots.load(name)
    delta = _step(resolution)
    read = _reader(arm, Encoders(resolution), 200)
    for _ in range(200):
        q = _random_configuration(arm, rng)
        q_measured, _ = read(q, np.zeros(arm.nv))
        arm.check_configuration(q_measured)  # a continuous joint's pair stays on the circle
        angles = arm.coordinates(q_measured)  # atan2(s, c) for a continuous joint, else q_i
        counts = angles / delta
        np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-9)
        error = arm.coordinate_differences(q, q_measured)  # wrapped for a continuous joint
        assert np.abs(error).max() <= delta / 2 * (1 + 1e-9)
        assert np.all(np.abs(angles[arm.continuous_mask]) <= np.pi + 1e-12)


def test_a_revolute_angle_beyond_a_turn_is_quantised_as_it_is():
    arm = robots.load("ur5")
    delta = _step(2**12)
    q = np.array([2.5 * np.pi, -1.7 * np.pi, 0.3, -6.0, 6.2, 1e-5])
    q_measured, _ = _reader(arm, Encoders(2**12), 1)(q, np.zeros(arm.nv))
    np.testing.assert_allclose(q_measured, delta * np.round(q / delta), rtol=0, atol=1e-12)
    assert q_measured[5] == 0.0  # below half a count


@pytest.mark.parametrize("resolution", [None, 2**12])
def test_noise_has_the_stated_standard_deviation_and_is_reproducible(resolution, rng):
    arm = robots.load("kinova")
    sigma, readings = 2e-4, 4000
    encoders = Encoders(resolution, noise=sigma, seed=11)
    assert not encoders.exact
    q = _random_configuration(arm, rng)
    truth = arm.coordinates(q)
    if resolution is not None:  # the noise is added to the quantised angle
        truth = _step(resolution) * np.round(truth / _step(resolution))
    reference = arm.configuration_from_coordinates(truth)

    def errors(seed: int) -> np.ndarray:
        read = _reader(arm, Encoders(resolution, noise=sigma, seed=seed), readings)
        return np.array(
            [
                arm.coordinate_differences(reference, read(q, np.zeros(arm.nv))[0])
                for _ in range(readings)
            ]
        )

    noise = errors(11)
    # sample std of n normal draws: relative standard error 1/√(2n) (1.1 % per joint, 0.46 %
    # pooled); the bounds are more than 5 standard errors
    np.testing.assert_allclose(noise.std(axis=0), sigma, rtol=0.06)
    assert abs(noise.std() / sigma - 1.0) < 0.025
    assert np.abs(noise.mean(axis=0)).max() < 5.0 * sigma / np.sqrt(readings)
    correlation = np.corrcoef(noise.T)[np.triu_indices(arm.nv, 1)]
    assert np.abs(correlation).max() < 5.0 / np.sqrt(readings)  # joints independent
    assert np.array_equal(errors(11), noise)  # the seed reproduces the readings
    assert not np.allclose(errors(12), noise)  # another seed, other noise


# ------------------------------------------------------------------------ the velocity estimate
@pytest.mark.parametrize("encoders", [Encoders(2**12), Encoders(2**16, 1e-3, 0.01, 3)])
def test_the_first_reading_gives_the_known_initial_velocity(encoders, rng):
    arm = robots.load("kinova")
    read = _reader(arm, encoders, 2)
    v0 = rng.normal(size=arm.nv)
    _, v_measured = read(_random_configuration(arm, rng), v0)
    assert np.array_equal(v_measured, v0)
    _, v_measured = read(_random_configuration(arm, rng), v0)  # now a filtered difference
    assert not np.allclose(v_measured, v0)


def _constant_speed(
    arm: robots.Robot,
    encoders: Encoders,
    theta0: np.ndarray,
    omega: np.ndarray,
    v0: np.ndarray,
    readings: int,
) -> np.ndarray:
    """The velocity estimates (readings, nv) of joints at θ0 + ω t, read every T_c."""
    read = _reader(arm, encoders, readings)
    estimates = []
    for j in range(readings):
        q = arm.configuration_from_coordinates(theta0 + omega * j * PERIOD)
        estimates.append(read(q, v0 if j == 0 else np.full(arm.nv, np.nan))[1])
    return np.array(estimates)


@pytest.mark.parametrize("velocity_filter", [0.0, 0.005])
@pytest.mark.parametrize("name", ["ur5", "kinova"])
def test_constant_speed_is_estimated_within_the_quantisation_bound(name, velocity_filter, rng):
    arm = robots.load(name)
    resolution, readings = 2**16, 400
    delta, alpha = _step(resolution), _alpha(velocity_filter)
    omega = rng.uniform(-3.0, 3.0, arm.nv)
    v0 = np.zeros(arm.nv)
    estimates = _constant_speed(
        arm,
        Encoders(resolution, velocity_filter=velocity_filter),
        rng.uniform(-1.0, 1.0, arm.nv),
        omega,
        v0,
        readings,
    )
    j = np.arange(readings)[:, None]
    bound = (1.0 - alpha) ** j * np.abs(v0 - omega) + alpha * delta / PERIOD
    assert np.all(np.abs(estimates - omega) <= bound * (1 + 1e-9) + 1e-9)
    settled = estimates[200:]  # (1 − α)^200 |ω| < 1e-15 rad/s
    assert np.abs(settled - omega).max() <= alpha * delta / PERIOD * (1 + 1e-9)
    assert np.abs(settled - omega).max() > 0.0  # the quantisation is seen: the bound is not void
    if velocity_filter == 0.0:  # raw differences telescope: their mean is exact to Δ/(n T_c)
        mean = estimates[1:].mean(axis=0)
        assert np.abs(mean - omega).max() <= delta / ((readings - 1) * PERIOD) * (1 + 1e-6)


@pytest.mark.parametrize("velocity_filter", [0.0, 0.002, 0.02])
def test_the_step_response_of_the_estimate_is_one_minus_one_minus_alpha_to_the_j(velocity_filter):
    arm = robots.load("kinova")
    resolution, readings = 2**12, 60
    delta, alpha = _step(resolution), _alpha(velocity_filter)
    counts_per_period = np.array([3, -1, 2, 5, -4, 1])  # whole counts: no quantisation error
    omega = counts_per_period * delta / PERIOD
    theta0 = np.array([-7, 100, -300, 12, 900, -2047]) * delta
    estimates = _constant_speed(
        arm, Encoders(resolution, velocity_filter=velocity_filter), theta0, omega, 0 * omega, 60
    )
    j = np.arange(readings)[:, None]
    np.testing.assert_allclose(estimates, omega * (1.0 - (1.0 - alpha) ** j), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("velocity_filter", [0.0, 0.002])
@pytest.mark.parametrize("omega", [2.0, -2.0])
@pytest.mark.parametrize("name", CONTINUOUS_ARMS)
def test_a_continuous_joint_crossing_pi_gives_no_spike(name, omega, velocity_filter):
    arm = robots.load(name)
    joint = int(np.flatnonzero(arm.continuous_mask)[0])
    resolution, readings = 2**16, 80
    delta, alpha = _step(resolution), _alpha(velocity_filter)
    speeds = np.zeros(arm.nv)
    speeds[joint] = omega
    theta0 = np.zeros(arm.nv)
    theta0[joint] = np.pi - np.sign(omega) * 0.3 * readings * abs(omega) * PERIOD
    q_path = [
        arm.configuration_from_coordinates(theta0 + speeds * j * PERIOD) for j in range(readings)
    ]
    angles = np.array([arm.coordinates(q)[joint] for q in q_path])
    assert np.abs(np.diff(angles)).max() > np.pi  # the reading wraps from ±π to ∓π
    estimates = _constant_speed(
        arm,
        Encoders(resolution, velocity_filter=velocity_filter),
        theta0,
        speeds,
        speeds.copy(),
        readings,
    )
    assert np.abs(estimates[:, joint] - omega).max() <= alpha * delta / PERIOD * (1 + 1e-9)


# ------------------------------------------------------------ the controller reads the measurement
class _Recorder(Controller):
    """A plain-Python controller that records the (q, v) it is given; its command is ``inner``'s
    (the law it wraps) or a joint damping."""

    name = "recorder"

    def __init__(self, constraint: SurfaceConstraint, inner: Controller | None = None) -> None:
        self.constraint = constraint
        self.inner = inner
        self.q: list[np.ndarray] = []
        self.v: list[np.ndarray] = []

    def reset(self) -> None:
        self.q, self.v = [], []
        if self.inner is not None:
            self.inner.reset()

    def compute(self, t: float, state: ControllerInput) -> Command:
        self.q.append(state.q.copy())
        self.v.append(state.v.copy())
        if self.inner is not None:
            return self.inner(t, state)
        return Command(-0.5 * state.v)


def _filtered_differences(
    angles: np.ndarray, v0: np.ndarray, alpha: float, period: float, wrap: np.ndarray
) -> np.ndarray:
    """The module docstring's estimate from a sequence of read angles (readings, nv)."""
    estimate = [v0]
    for previous, current in itertools.pairwise(angles):
        change = current - previous
        change = np.where(wrap, np.arctan2(np.sin(change), np.cos(change)), change)
        estimate.append(estimate[-1] + alpha * (change / period - estimate[-1]))
    return np.array(estimate)


def test_a_python_controller_reads_quantised_angles_and_their_filtered_differences():
    scenario = SCENARIOS["ur5-plane"](t_end=0.3)
    resolution, velocity_filter = 2**12, 0.004
    recorder = _Recorder(scenario.controller.constraint, scenario.controller)
    timing = ControlTiming(rate=1000.0)
    period = timing.period(scenario.dt)
    assert period == 2
    result = simulate(
        scenario.plant,
        recorder,
        scenario.q0,
        scenario.v0,
        t_end=scenario.t_end,
        dt=scenario.dt,
        hardware=Hardware(
            scenario.sensor, Encoders(resolution, velocity_filter=velocity_filter), control=timing
        ),
    )
    assert result.metadata["stepper"] == "object"
    assert result.metadata["encoders"]["resolution"] == resolution
    delta = _step(resolution)
    read_q, read_v = np.array(recorder.q), np.array(recorder.v)
    true_q = result.q[::period]  # the control instants
    assert read_q.shape == true_q.shape
    np.testing.assert_allclose(read_q, delta * np.round(true_q / delta), rtol=0, atol=1e-12)
    assert np.abs(read_q - true_q).max() > 0.1 * delta  # not the true state
    v0 = np.zeros(6) if scenario.v0 is None else scenario.v0
    expected_v = _filtered_differences(
        read_q,
        v0,
        _alpha(velocity_filter, period * scenario.dt),
        period * scenario.dt,
        np.zeros(6, dtype=bool),
    )
    np.testing.assert_allclose(read_v, expected_v, rtol=1e-9, atol=1e-9)


def test_a_python_controller_on_a_continuous_arm_reads_quantised_angles():
    arm = robots.load("double_pendulum_continuous")
    wall = SurfaceConstraint(
        arm, Plane([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]), independent_joints=["joint1"]
    )
    q0 = wall.project(
        arm.configuration_from_coordinates(np.array([2.5, 1.0])), hold_independent=True
    )
    recorder = _Recorder(wall)
    resolution = 2**10
    result = simulate(
        RigidPlant(wall, JointFriction(0.1), formulation="reduced"),
        recorder,
        q0,
        t_end=0.3,
        dt=1e-3,
        hardware=Hardware(encoders=Encoders(resolution)),
    )
    assert result.metadata["stepper"] == "object" and result.is_finite()
    delta = _step(resolution)
    read_q = np.array(recorder.q)
    assert read_q.shape == result.q.shape
    angles = np.array([arm.coordinates(q) for q in read_q])
    np.testing.assert_allclose(angles / delta, np.round(angles / delta), rtol=0, atol=1e-9)
    error = np.array(
        [arm.coordinate_differences(t, r) for t, r in zip(result.q, read_q, strict=True)]
    )
    assert np.abs(error).max() <= delta / 2 * (1 + 1e-9)
    assert np.abs(error).max() > 0.1 * delta
    expected_v = _filtered_differences(angles, np.zeros(2), 1.0, 1e-3, arm.continuous_mask)
    np.testing.assert_allclose(np.array(recorder.v), expected_v, rtol=1e-9, atol=1e-9)


def _runs(scenario, encoders: Encoders, control: ControlTiming | None = None):
    timing = ControlTiming() if control is None else control

    def run(stepper: str, chosen: Encoders | None):
        return simulate(
            scenario.plant,
            scenario.controller,
            scenario.q0,
            scenario.v0,
            t_end=scenario.t_end,
            dt=scenario.dt,
            hardware=Hardware(scenario.sensor, chosen, control=timing),
            options=SimulationOptions(scenario.integrator, stepper),
        )

    return run("compiled", encoders), run("object", encoders), run("compiled", None)


def _assert_same_run(a, b, rtol: float) -> None:
    for field in ("q", "v", "tau", "lam"):
        np.testing.assert_allclose(
            getattr(a, field), getattr(b, field), rtol=rtol, atol=1e-9, err_msg=field
        )


@pytest.mark.parametrize(
    ("name", "t_end", "options"),
    [
        ("ur5-plane", 0.5, {}),
        ("paper", 0.1, {}),
    ],
)
def test_compiled_encoders_equal_the_object_stepper_and_differ_from_exact(name, t_end, options):
    scenario = SCENARIOS[name](t_end=t_end)
    compiled, by_object, exact = _runs(scenario, Encoders(2**12), **options)
    assert compiled.metadata["stepper"] == "compiled" and by_object.metadata["stepper"] == "object"
    _assert_same_run(compiled, by_object, 1e-9)
    assert np.abs(compiled.tau - exact.tau).max() > 1e-3
    assert np.abs(compiled.q - exact.q).max() > 1e-6


def test_the_paper_case_with_its_own_controller_model_is_the_same_on_both_steppers():
    """The paper case with the controller holding a separate (equal) constraint object: the
    branch histories cannot mix, and the two steppers agree."""
    scenario = SCENARIOS["paper"](t_end=0.1)
    scenario.controller.constraint = paper_constraint()
    compiled, by_object, exact = _runs(scenario, Encoders(2**12))
    assert compiled.metadata["stepper"] == "compiled"
    _assert_same_run(compiled, by_object, 1e-9)
    assert np.abs(compiled.tau - exact.tau).max() > 1e-3


def test_noisy_filtered_encoders_under_sampled_control_are_the_same_on_both_steppers():
    scenario = SCENARIOS["ur5-plane"](t_end=0.5)
    encoders = Encoders(2**14, noise=1e-4, velocity_filter=0.002, seed=5)
    compiled, by_object, exact = _runs(scenario, encoders, control=ControlTiming(rate=1000.0))
    _assert_same_run(compiled, by_object, 1e-9)
    assert np.abs(compiled.tau - exact.tau).max() > 1e-3


def test_exact_encoders_are_the_run_without_encoders():
    scenario = SCENARIOS["ur5-plane"](t_end=0.2)
    compiled, by_object, without = _runs(scenario, Encoders())
    for field in ("q", "v", "tau", "lam"):
        assert np.array_equal(getattr(compiled, field), getattr(without, field)), field
    _assert_same_run(compiled, by_object, 1e-9)


# ------------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("arguments", "key"),
    [
        ({"resolution": 0}, "resolution"),
        ({"resolution": -1}, "resolution"),
        ({"resolution": 1.5}, "resolution"),
        ({"resolution": 4096.0}, "resolution"),
        ({"resolution": True}, "resolution"),
        ({"resolution": "4096"}, "resolution"),
        ({"noise": -1e-3}, "noise"),
        ({"noise": float("nan")}, "noise"),
        ({"noise": float("inf")}, "noise"),
        ({"velocity_filter": -0.002}, "velocity_filter"),
    ],
)
def test_bad_encoder_parameters_raise_naming_the_key(arguments, key):
    with pytest.raises(InvalidParameterError, match=key) as info:
        Encoders(**arguments)
    assert repr(next(iter(arguments.values()))) in str(info.value)  # and what was given


def test_a_numpy_integer_resolution_is_a_whole_number_of_counts():
    assert Encoders(np.int64(4096)).describe()["step_rad"] == pytest.approx(2 * np.pi / 4096)
