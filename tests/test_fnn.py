"""The fuzzy neural network against eqs. (13)-(15), finite differences and a Lyapunov function.

Every public method of :class:`FuzzyNeuralNetwork` runs through the compiled kernels of
``hybridctl.fnn`` (the ones the controller calls); they are compared here with the
independent numpy reference of ``tests/reference_numpy.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_numpy as ref
from fnn_network import FuzzyNeuralNetwork

from hybridctl.exceptions import InvalidParameterError
from hybridctl.fnn import FNNState, FNNStructure
from robots.exceptions import HybridControlError

PAPER_CENTRES = np.arange(-6.0, 7.0, 2.0)

# (n_inputs, n_rules, n_outputs) of the comparisons with the reference
SHAPES = [(1, 1, 1), (1, 7, 1), (2, 7, 2), (3, 4, 2), (4, 1, 3), (6, 5, 6)]
GAINS = (5000.0, 50.0, 20.0)
TOL = 1e-12


def random_state(rng, n_inputs=2, n_rules=5, n_outputs=2):
    return FNNState(
        W=rng.normal(size=(n_rules, n_outputs)),
        c=rng.normal(size=(n_inputs, n_rules)),
        b=rng.uniform(0.5, 2.0, size=(n_inputs, n_rules)),
    )


def inputs(regime, state, rng, count=20):
    """Inputs of one regime for ``state``: near the centres, far from all, at or between them."""
    c, n_inputs = state.c, state.c.shape[0]
    if regime == "near":
        return [rng.normal(scale=2.0, size=n_inputs) for _ in range(count)]
    if regime == "far":  # one rule wins; the other products underflow
        return [
            s * u / np.linalg.norm(u) for s in (1e2, 1e3) for u in rng.normal(size=(5, n_inputs))
        ]
    if regime == "very-far":  # z ~ -1e200: only the shift keeps h finite
        return [1e100 * u / np.linalg.norm(u) for u in rng.normal(size=(5, n_inputs))]
    if regime == "at-centres":
        return [c[:, k].copy() for k in range(c.shape[1])]
    if regime == "between-centres":  # ties between pairs of rules
        return [0.5 * (c[:, k] + c[:, k - 1]) for k in range(1, c.shape[1])] or [c[:, 0] + 1.0]
    raise ValueError(regime)


def assert_close(name, got, expected, scale):
    """``|got - expected| <= TOL * scale``, with ``scale`` the magnitude of the terms summed."""
    assert got.shape == expected.shape, name
    err = np.abs(got - expected).max()
    assert err <= TOL * max(1.0, scale), f"{name}: error {err:.3g} at scale {scale:.3g}"


# ------------------------------------------------------------------ kernels against reference
@pytest.mark.parametrize("regime", ["near", "far", "very-far", "at-centres", "between-centres"])
@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: "x".join(map(str, s)))
def test_kernels_match_the_numpy_reference(shape, regime, rng):
    n_inputs, n_rules, n_outputs = shape
    for trial in range(3):
        state = random_state(rng, n_inputs, n_rules, n_outputs)
        if trial == 2:  # narrow and wide rules together
            state.b = rng.uniform(1e-3, 10.0, size=state.b.shape)
        W, c, b = state.W, state.c, state.b
        net = FuzzyNeuralNetwork(state)
        for x in inputs(regime, state, rng):
            sigma = rng.normal(size=n_outputs)
            h_ref = ref.firing(x, c, b)
            y_ref = ref.output(x, W, c, b)
            rates_ref = ref.adaptation_rates(x, sigma, W, c, b, *GAINS)
            r = (x[:, None] - c) / b
            u = np.abs(W @ sigma).max()
            scales = (
                np.abs(W).max(),  # y = W^T h, h in [0, 1] summing to 1
                GAINS[0] * np.abs(sigma).max(),
                2 * GAINS[1] * u * np.abs(r).max(),
                GAINS[2] * u * (r**2).max(),
            )
            assert_close("h", net.firing(x), h_ref, 1.0)
            assert_close("y", net.output(x), y_ref, scales[0])
            rates = net.adaptation_rates(x, sigma, *GAINS)
            y, rates_joint = net.output_and_rates(x, sigma, *GAINS)
            assert_close("y of output_and_rates", y, y_ref, scales[0])
            for name, got, joint, expected, scale in zip(
                ("W_dot", "c_dot", "b_dot"), rates, rates_joint, rates_ref, scales[1:], strict=True
            ):
                assert_close(name, got, expected, scale)
                assert_close(f"{name} of output_and_rates", joint, expected, scale)


def test_output_and_rates_is_output_and_adaptation_rates_bit_for_bit(rng):
    """The controller's kernel composes the same kernels the separate methods call."""
    for shape in SHAPES:
        net = FuzzyNeuralNetwork(random_state(rng, *shape))
        for _ in range(20):
            x = rng.normal(scale=3.0, size=shape[0])
            sigma = rng.normal(size=shape[2])
            y, rates = net.output_and_rates(x, sigma, *GAINS)
            np.testing.assert_array_equal(y, net.output(x))
            for got, separate in zip(rates, net.adaptation_rates(x, sigma, *GAINS), strict=True):
                np.testing.assert_array_equal(got, separate)


def test_apply_rates_matches_the_reference_euler_step(rng):
    for shape in SHAPES:
        state = random_state(rng, *shape)
        net = FuzzyNeuralNetwork(state)
        for _ in range(5):
            before = state.copy()
            x, sigma = rng.normal(size=shape[0]), rng.normal(size=shape[2])
            rates = net.adaptation_rates(x, sigma, *GAINS)
            net.apply_rates(rates, dt=1e-3, min_width=0.4)
            expected = ref.euler_update(before.W, before.c, before.b, rates, 1e-3, 0.4)
            for name, value in zip(("W", "c", "b"), expected, strict=True):
                assert_close(name, getattr(state, name), value, np.abs(value).max())


def test_reference_softmax_is_eqs_13_14_written_out(rng):
    # the reference's log-domain form against the literal formula, where the latter is exact
    for shape in SHAPES:
        state = random_state(rng, *shape)
        for x in inputs("near", state, rng):
            h_direct = ref.firing_direct(x, state.c, state.b)
            assert np.abs(ref.firing(x, state.c, state.b) - h_direct).max() <= TOL


# ------------------------------------------------------------------ forward pass
def test_firing_is_a_partition_of_unity_even_far_away(rng):
    net = FuzzyNeuralNetwork(random_state(rng, n_inputs=3, n_rules=6))
    xs = [rng.normal(size=3) * 3 for _ in range(100)]
    xs += [1e3 * u / np.linalg.norm(u) for u in rng.normal(size=(20, 3))]
    xs += [np.array([1e3, -1e3, 1e3]), np.array([-1e3, 0.0, 0.0])]
    for x in xs:
        h = net.firing(x)
        assert h.shape == (6,)
        assert np.isfinite(h).all()
        assert (h >= 0.0).all()
        assert abs(h.sum() - 1.0) <= 1e-12
        assert np.isfinite(net.output(x)).all()


def test_far_away_input_fires_the_nearest_rule():
    net = FuzzyNeuralNetwork(FNNState.uniform_grid(1, 1, PAPER_CENTRES, 2.0))
    for x, nearest in [(1e3, 6), (-1e3, 0), (40.0, 6), (-25.0, 0)]:
        h = net.firing([x])
        assert np.argmax(h) == nearest
        assert h[nearest] == pytest.approx(1.0, abs=1e-12)


def test_matches_direct_implementation_of_eqs_13_to_15(rng):
    for state in [
        FNNState.uniform_grid(2, 2, PAPER_CENTRES, 2.0, W0=rng.normal(size=(7, 2))),
        random_state(rng, n_inputs=3, n_rules=4, n_outputs=2),
        random_state(rng, n_inputs=1, n_rules=1, n_outputs=1),
    ]:
        net = FuzzyNeuralNetwork(state)
        for _ in range(200):
            x = rng.normal(scale=2.0, size=net.n_inputs)
            h_ref = ref.firing_direct(x, state.c, state.b)
            assert np.abs(net.firing(x) - h_ref).max() <= 1e-12
            y_ref = state.W.T @ h_ref
            assert np.abs(net.output(x) - y_ref).max() <= 1e-12 * max(1.0, np.abs(y_ref).max())


def test_tiny_rule_products_match_direct_implementation():
    # Every rule product lies between 1e-305 and 1e-200: representable, so the literal
    # formula is still exact, though the unshifted sum is tiny.
    state = FNNState(W=np.arange(3.0)[:, None], c=[[0.0, 0.5, 1.0]], b=[[1.0, 1.0, 1.0]])
    net = FuzzyNeuralNetwork(state)
    for x in [22.0, 23.0, 24.0, 25.0]:
        h_ref = ref.firing_direct(np.array([x]), state.c, state.b)
        assert np.abs(net.firing([x]) - h_ref).max() <= 1e-12
    # and h is continuous in x through that range (the winning product is ~1e-200 at x = 22.45)
    xs = np.linspace(21.0, 24.0, 301)
    hs = np.array([net.firing([x]) for x in xs])
    assert np.abs(np.diff(hs, axis=0)).max() < 0.02


def test_evaluation_follows_state_changes(rng):
    state = random_state(rng)
    net = FuzzyNeuralNetwork(state)
    x = rng.normal(size=2)
    h0 = net.firing(x)
    state.c[0, 1] += 0.5  # in-place edit of the state the network holds
    np.testing.assert_allclose(net.firing(x), ref.firing(x, state.c, state.b), atol=1e-14)
    assert np.abs(net.firing(x) - h0).max() > 1e-6
    x_inplace = x.copy()
    net.firing(x_inplace)
    x_inplace[1] += 1.0
    np.testing.assert_allclose(
        net.firing(x_inplace), ref.firing(x_inplace, state.c, state.b), atol=1e-14
    )
    state.W = state.W + 1.0  # rebinding an attribute
    np.testing.assert_allclose(net.output(x), ref.output(x, state.W, state.c, state.b), atol=1e-14)
    # the returned h is a new array: mutating it does not corrupt later evaluations
    h = net.firing(x)
    h[:] = 0.0
    assert net.firing(x).sum() == pytest.approx(1.0)


def test_overflowing_distances_and_rates_are_typed_errors(rng):
    net = FuzzyNeuralNetwork(random_state(rng, n_inputs=2, n_rules=3, n_outputs=2))
    far, sigma = [1e200, 0.0], [1.0, -1.0]
    for evaluate in (
        lambda: net.firing(far),
        lambda: net.output(far),
        lambda: net.adaptation_rates(far, sigma, *GAINS),
        lambda: net.output_and_rates(far, sigma, *GAINS),
    ):
        with pytest.raises(InvalidParameterError, match="so far from every centre"):
            evaluate()
    x, huge = [0.1, 0.2], [1e306, 1e306]
    with pytest.raises(InvalidParameterError, match="W_dot overflows"):
        net.adaptation_rates(x, huge, *GAINS)
    with pytest.raises(InvalidParameterError, match="W_dot overflows"):
        net.output_and_rates(x, huge, *GAINS)


# ------------------------------------------------------------------ Jacobians
def test_reference_jacobians_match_central_differences_of_the_kernel(rng):
    eps = 1e-6
    for _ in range(5):
        state = random_state(rng, n_inputs=2, n_rules=5, n_outputs=1)
        x = rng.normal(size=2)
        h, dh_dc, dh_db = ref.firing_jacobians(x, state.c, state.b)
        np.testing.assert_allclose(h, FuzzyNeuralNetwork(state).firing(x), rtol=0, atol=1e-15)
        assert dh_dc.shape == dh_db.shape == (5, 2, 5)
        for name, analytic in (("c", dh_dc), ("b", dh_db)):
            fd = np.empty_like(analytic)
            for i in range(2):
                for k in range(5):
                    plus, minus = state.copy(), state.copy()
                    getattr(plus, name)[i, k] += eps
                    getattr(minus, name)[i, k] -= eps
                    fd[:, i, k] = (
                        FuzzyNeuralNetwork(plus).firing(x) - FuzzyNeuralNetwork(minus).firing(x)
                    ) / (2 * eps)
            scale = np.abs(analytic).max()
            assert scale > 1e-3  # the check is not vacuous
            assert np.abs(fd - analytic).max() <= 1e-7 * scale, name


def test_adaptation_rates_are_minus_gain_times_gradient_by_central_differences(rng):
    # With u = W sigma held fixed, the laws are rate_theta = -gamma_theta d(sigma^T y)/d theta
    # for theta in (W, c, b), y = W^T h(x; c, b): checked on the kernels alone.
    eps = 1e-6
    for n_inputs, n_rules, n_outputs in [(2, 7, 2), (3, 4, 1), (1, 3, 3)]:
        state = random_state(rng, n_inputs, n_rules, n_outputs)
        net = FuzzyNeuralNetwork(state)
        x = rng.normal(size=n_inputs)
        sigma = rng.normal(size=n_outputs)
        rates = net.adaptation_rates(x, sigma, *GAINS)
        for name, rate, gamma in zip(("W", "c", "b"), rates, GAINS, strict=True):
            fd = np.empty_like(rate)
            for index in np.ndindex(rate.shape):
                plus, minus = state.copy(), state.copy()
                getattr(plus, name)[index] += eps
                getattr(minus, name)[index] -= eps
                fd[index] = (
                    sigma @ FuzzyNeuralNetwork(plus).output(x)
                    - sigma @ FuzzyNeuralNetwork(minus).output(x)
                ) / (2 * eps)
            scale = np.abs(rate).max() / gamma
            assert scale > 1e-3  # the check is not vacuous
            assert np.abs(-gamma * fd - rate).max() <= 1e-7 * gamma * scale, name


def test_adaptation_rates_equal_the_full_jacobian_contraction(rng):
    for n_inputs, n_rules, n_outputs in [(2, 7, 2), (3, 4, 1), (1, 1, 3)]:
        state = random_state(rng, n_inputs, n_rules, n_outputs)
        before = state.copy()
        net = FuzzyNeuralNetwork(state)
        for _ in range(20):
            x = rng.normal(size=n_inputs)
            sigma = rng.normal(size=n_outputs)
            rates = net.adaptation_rates(x, sigma, *GAINS)
            expected = ref.adaptation_rates(x, sigma, state.W, state.c, state.b, *GAINS)
            for name, got, want in zip(("W_dot", "c_dot", "b_dot"), rates, expected, strict=True):
                assert_close(name, got, want, np.abs(want).max())
        for name in ("W", "c", "b"):  # rates do not touch the state
            np.testing.assert_array_equal(getattr(state, name), getattr(before, name))


def test_zero_gains_freeze_parameters(rng):
    net = FuzzyNeuralNetwork(random_state(rng))
    W_dot, c_dot, b_dot = net.adaptation_rates([0.1, 0.2], [1.0, -1.0], 10.0, 0.0, 0.0)
    assert np.abs(W_dot).max() > 0
    assert not c_dot.any()
    assert not b_dot.any()


# ------------------------------------------------------------------ Lyapunov sign test
def simulate_lyapunov(flip: bool, rng) -> np.ndarray:
    """Scalar plant m s' = u - W*^T h(x), u = W^T h(x) - k_d s, x = [s, sin 3t]; return V(t).

    Integrated with RK4 (its energy error is O(dt^5), far below the slack) so that the
    discrete V inherits the sign of the continuous dV/dt = -k_d s^2.
    """
    m, k_d, gamma_w, dt, steps = 0.5, 2.0, 20.0, 1e-4, 20_000
    grid = np.linspace(-1.5, 1.5, 7)
    W_star = rng.normal(scale=2.0, size=(7, 1))
    plant = FuzzyNeuralNetwork(FNNState.uniform_grid(2, 1, grid, 0.5, W0=W_star))
    net = FuzzyNeuralNetwork(FNNState.uniform_grid(2, 1, grid, 0.5, W0=0.0))
    sign = -1.0 if flip else 1.0

    def rhs(t: float, s: float, W: np.ndarray) -> tuple[float, np.ndarray]:
        net.state.W = W
        x = np.array([s, np.sin(3.0 * t)])
        s_dot = (net.output(x)[0] - k_d * s - plant.output(x)[0]) / m
        W_dot = net.adaptation_rates(x, np.array([s]), gamma_w, 0.0, 0.0)[0]
        return s_dot, sign * W_dot

    def lyapunov(s: float, W: np.ndarray) -> float:
        return 0.5 * m * s**2 + 0.5 * float(np.sum((W_star - W) ** 2)) / gamma_w

    s, W, t = 1.0, np.zeros((7, 1)), 0.0
    V = [lyapunov(s, W)]
    for _ in range(steps):
        k1s, k1W = rhs(t, s, W)
        k2s, k2W = rhs(t + dt / 2, s + dt / 2 * k1s, W + dt / 2 * k1W)
        k3s, k3W = rhs(t + dt / 2, s + dt / 2 * k2s, W + dt / 2 * k2W)
        k4s, k4W = rhs(t + dt, s + dt * k3s, W + dt * k3W)
        s += dt / 6 * (k1s + 2 * k2s + 2 * k3s + k4s)
        W = W + dt / 6 * (k1W + 2 * k2W + 2 * k3W + k4W)
        t += dt
        V.append(lyapunov(s, W))
    return np.array(V)


def test_adaptive_law_makes_lyapunov_function_non_increasing():
    V = simulate_lyapunov(flip=False, rng=np.random.default_rng(7))
    increase = np.diff(V) / V[:-1]
    assert increase.max() <= 1e-9
    assert V[-1] < 0.5 * V[0]


def test_flipped_adaptive_law_makes_lyapunov_function_grow():
    V = simulate_lyapunov(flip=True, rng=np.random.default_rng(7))
    assert V[-1] > 2.0 * V[0]


# ------------------------------------------------------------------ apply_rates
def test_apply_rates_is_an_euler_step_with_width_projection(rng):
    state = random_state(rng, n_inputs=2, n_rules=3, n_outputs=2)
    before = state.copy()
    net = FuzzyNeuralNetwork(state)
    W_dot = rng.normal(size=(3, 2))
    c_dot = rng.normal(size=(2, 3))
    b_dot = np.zeros((2, 3))
    b_dot[1, 2] = -1e6  # would drive b negative
    net.apply_rates((W_dot, c_dot, b_dot), dt=1e-3, min_width=1e-4)
    np.testing.assert_allclose(state.W, before.W + 1e-3 * W_dot, rtol=0, atol=1e-15)
    np.testing.assert_allclose(state.c, before.c + 1e-3 * c_dot, rtol=0, atol=1e-15)
    expected_b = before.b.copy()
    expected_b[1, 2] = 1e-4
    np.testing.assert_array_equal(state.b, expected_b)
    assert net.state is state
    # the evaluation follows the update
    x = rng.normal(size=2)
    np.testing.assert_allclose(net.firing(x), ref.firing(x, state.c, state.b), atol=1e-14)


def test_apply_rates_rejects_bad_input_and_leaves_state_unchanged(rng):
    state = random_state(rng, n_inputs=2, n_rules=3, n_outputs=2)
    before = state.copy()
    net = FuzzyNeuralNetwork(state)
    good = (np.zeros((3, 2)), np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(InvalidParameterError, match="c_dot"):
        net.apply_rates((good[0], np.zeros((3, 2)), good[2]), dt=1e-3)
    with pytest.raises(InvalidParameterError, match="b_dot"):
        net.apply_rates((good[0], good[1], np.full((2, 3), np.nan)), dt=1e-3)
    with pytest.raises(InvalidParameterError, match="W_dot"):
        net.apply_rates((np.full((3, 2), np.inf), good[1], good[2]), dt=1e-3)
    with pytest.raises(InvalidParameterError, match="rates"):
        net.apply_rates(good[:2], dt=1e-3)  # type: ignore[arg-type]
    for dt in (0.0, -1e-3, np.nan, np.inf):
        with pytest.raises(InvalidParameterError, match="dt"):
            net.apply_rates(good, dt=dt)
    with pytest.raises(InvalidParameterError, match="min_width"):
        net.apply_rates(good, dt=1e-3, min_width=0.0)
    for name in ("W", "c", "b"):
        np.testing.assert_array_equal(getattr(state, name), getattr(before, name))


# ------------------------------------------------------------------ construction
def test_uniform_grid_builds_the_papers_network():
    state = FNNState.uniform_grid(2, 2, PAPER_CENTRES, 2.0)
    assert state.c.shape == state.b.shape == (2, 7)
    assert state.W.shape == (7, 2)
    np.testing.assert_array_equal(state.c, [[-6, -4, -2, 0, 2, 4, 6]] * 2)
    np.testing.assert_array_equal(state.b, np.full((2, 7), 2.0))
    np.testing.assert_array_equal(state.W, np.zeros((7, 2)))
    net = FuzzyNeuralNetwork(state)
    assert (net.n_inputs, net.n_rules, net.n_outputs) == (2, 7, 2)
    assert net.structure == FNNStructure(n_inputs=2, n_rules=7, n_outputs=2)
    # at a centre of the grid, on both inputs, mu = 1 there and exp(-2) next door
    h = net.firing([0.0, 0.0])
    assert np.argmax(h) == 3
    assert h[2] / h[3] == pytest.approx(np.exp(-4.0))  # exp(-2^2/2) per input, two inputs
    W0 = np.arange(14.0).reshape(7, 2)
    np.testing.assert_array_equal(FNNState.uniform_grid(2, 2, PAPER_CENTRES, 2.0, W0=W0).W, W0)


def test_state_copies_its_inputs_and_copy_is_deep(rng):
    W = rng.normal(size=(3, 1))
    state = FNNState(W=W, c=np.array([[0.0, 1.0, 2.0], [0.0, 1.0, 2.0]]), b=np.ones((2, 3)))
    W[0, 0] = 99.0
    assert state.W[0, 0] != 99.0
    clone = state.copy()
    clone.c[0, 0] = 5.0
    assert state.c[0, 0] == 0.0


def test_errors_are_value_errors_of_the_library():
    assert issubclass(InvalidParameterError, ValueError)
    assert issubclass(InvalidParameterError, HybridControlError)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_inputs": 2, "n_rules": 0, "n_outputs": 1}, "n_rules"),
        ({"n_inputs": 0, "n_rules": 3, "n_outputs": 1}, "n_inputs"),
        ({"n_inputs": 2, "n_rules": 3, "n_outputs": -1}, "n_outputs"),
        ({"n_inputs": 2.5, "n_rules": 3, "n_outputs": 1}, "n_inputs"),
        ({"n_inputs": True, "n_rules": 3, "n_outputs": 1}, "n_inputs"),
    ],
)
def test_structure_validation(kwargs, field):
    with pytest.raises(InvalidParameterError, match=field):
        FNNStructure(**kwargs)


def _arrays(**override):
    arrays = {
        "W": np.zeros((3, 2)),
        "c": np.array([[0.0, 1.0, 2.0], [0.0, 1.0, 2.0]]),
        "b": np.ones((2, 3)),
    }
    arrays.update(override)
    return arrays


@pytest.mark.parametrize(
    ("override", "pattern"),
    [
        ({"W": np.zeros((4, 2))}, "FNNState.W"),
        ({"W": np.zeros(3)}, "FNNState.W"),
        ({"W": np.zeros((3, 0))}, "FNNState.W"),
        ({"c": np.zeros((2, 3, 1))}, "FNNState.c"),
        ({"b": np.ones((3, 2))}, "FNNState.b"),
        ({"W": np.zeros((0, 2)), "c": np.zeros((2, 0)), "b": np.ones((2, 0))}, "n_rules"),
        ({"W": [[0.0, np.nan]] * 3}, "FNNState.W"),
        ({"c": [[0.0, 0.0, np.inf], [0.0] * 3]}, "FNNState.c"),
        ({"b": [[1.0, 1.0, np.nan], [1.0] * 3]}, "FNNState.b"),
        ({"b": [[1.0, 1.0, 1.0], [1.0, -0.5, 1.0]]}, "FNNState.b must be > 0"),
        ({"b": np.zeros((2, 3))}, "FNNState.b must be > 0"),
        ({"c": [["a", "b", "c"]] * 2}, "FNNState.c"),
    ],
)
def test_state_validation(override, pattern):
    with pytest.raises(InvalidParameterError, match=pattern):
        FNNState(**_arrays(**override))


def test_width_error_says_where():
    b = np.ones((2, 4))
    b[1, 3] = 0.0
    with pytest.raises(InvalidParameterError, match=r"got min 0\.0 at input 1, rule 3"):
        FNNState(W=np.zeros((4, 1)), c=np.zeros((2, 4)), b=b)


def test_validate_catches_later_assignment():
    state = FNNState(**_arrays())
    state.b = -np.ones((2, 3))
    with pytest.raises(InvalidParameterError, match=r"FNNState\.b"):
        state.validate()
    with pytest.raises(InvalidParameterError, match=r"FNNState\.b"):
        FuzzyNeuralNetwork(state)
    with pytest.raises(InvalidParameterError, match="state"):
        FuzzyNeuralNetwork("not a state")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((2, 1, [], 1.0), "n_rules"),
        ((2, 1, [[0.0, 1.0]], 1.0), "centres"),
        ((2, 1, [0.0, np.nan], 1.0), "centres"),
        ((2, 1, [0.0, 1.0], 0.0), "width"),
        ((2, 1, [0.0, 1.0], np.inf), "width"),
        ((0, 1, [0.0, 1.0], 1.0), "n_inputs"),
        ((2, 0, [0.0, 1.0], 1.0), "n_outputs"),
    ],
)
def test_uniform_grid_validation(args, field):
    with pytest.raises(InvalidParameterError, match=field):
        FNNState.uniform_grid(*args)


def test_uniform_grid_rejects_unbroadcastable_weights():
    with pytest.raises(InvalidParameterError, match="W0"):
        FNNState.uniform_grid(2, 2, PAPER_CENTRES, 2.0, W0=np.zeros((3, 2)))


def test_evaluation_input_validation(rng):
    net = FuzzyNeuralNetwork(random_state(rng, n_inputs=2, n_rules=3, n_outputs=2))
    sigma = [1.0, 2.0]
    for method in (
        net.firing,
        net.output,
        lambda x: net.adaptation_rates(x, sigma, 1.0, 1.0, 1.0),
        lambda x: net.output_and_rates(x, sigma, 1.0, 1.0, 1.0),
    ):
        for wrong in (np.zeros(3), np.zeros((2, 1)), 0.5):
            with pytest.raises(InvalidParameterError, match="x must have shape"):
                method(wrong)
        with pytest.raises(InvalidParameterError, match="x must contain only finite"):
            method([np.nan, 0.0])
        with pytest.raises(InvalidParameterError, match="x must contain only finite"):
            method([0.0, np.inf])
        with pytest.raises(InvalidParameterError, match="x must be a real array"):
            method(["a", "b"])
    x = [0.1, 0.2]
    for rates in (net.adaptation_rates, net.output_and_rates):
        with pytest.raises(InvalidParameterError, match="sigma must have shape"):
            rates(x, [1.0], 1.0, 1.0, 1.0)
        with pytest.raises(InvalidParameterError, match="sigma must contain only finite"):
            rates(x, [np.nan, 1.0], 1.0, 1.0, 1.0)
        with pytest.raises(InvalidParameterError, match="sigma must be a real array"):
            rates(x, ["a", "b"], 1.0, 1.0, 1.0)
        for bad in (-1.0, np.nan, np.inf, "fast"):
            with pytest.raises(InvalidParameterError, match="gamma_w"):
                rates(x, sigma, bad, 1.0, 1.0)
            with pytest.raises(InvalidParameterError, match="gamma_c"):
                rates(x, sigma, 1.0, bad, 1.0)
            with pytest.raises(InvalidParameterError, match="gamma_b"):
                rates(x, sigma, 1.0, 1.0, bad)
    # after a rejected gain, valid gains work again
    W_dot, _, _ = net.adaptation_rates(x, sigma, 2.0, 1.0, 1.0)
    np.testing.assert_allclose(W_dot, -2.0 * np.outer(net.firing(x), sigma))
