"""The clamped cubic spline of :mod:`hybridctl.references.cubic_spline` against
:class:`scipy.interpolate.CubicSpline` (``bc_type="clamped"``), and its defining properties:
it passes through the samples, is C² at the knots and at rest at both ends."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from hybridctl.references.cubic_spline import clamped_cubic_coefficients, evaluate_cubics


@pytest.mark.parametrize("samples", [2, 3, 4, 50, 626])
def test_the_spline_is_scipy_s_clamped_cubic_spline(samples: int) -> None:
    rng = np.random.default_rng(samples)
    step = 2e-3
    times = np.arange(samples) * step
    values = rng.normal(size=(samples, 7))
    ours = clamped_cubic_coefficients(values, step)
    theirs = CubicSpline(times, values, axis=0, bc_type="clamped")
    scale = np.abs(theirs.c).max()
    np.testing.assert_allclose(ours, np.transpose(theirs.c, (1, 0, 2)), rtol=0, atol=1e-12 * scale)
    between = np.linspace(-0.01, times[-1] + 0.01, 1001)
    value, rate, curvature = evaluate_cubics(ours, step, between)
    inside = np.clip(between, 0.0, times[-1])
    for derivative, mine in enumerate((value, rate, curvature)):  # outside: at the end
        expected = theirs(inside, derivative)
        span = np.abs(expected).max() or 1.0
        np.testing.assert_allclose(mine, expected, rtol=0, atol=1e-10 * span)


def test_it_passes_through_the_samples_is_c2_and_at_rest_at_the_ends() -> None:
    step = 0.01
    times = np.arange(40) * step
    values = np.stack([np.sin(5 * times), np.cos(3 * times) * times], axis=1)
    coefficients = clamped_cubic_coefficients(values, step)
    at_knots = evaluate_cubics(coefficients, step, times)
    np.testing.assert_allclose(at_knots[0], values, atol=1e-14)
    np.testing.assert_allclose(at_knots[1][[0, -1]], 0.0, atol=1e-12)
    c3, c2, c1, c0 = (coefficients[:, i] for i in range(4))
    end_value = ((c3 * step + c2) * step + c1) * step + c0
    end_rate = (3 * c3 * step + 2 * c2) * step + c1
    end_curvature = 6 * c3 * step + 2 * c2
    np.testing.assert_allclose(end_value[:-1], c0[1:], atol=1e-13)
    np.testing.assert_allclose(end_rate[:-1], c1[1:], atol=1e-10)
    np.testing.assert_allclose(end_curvature[:-1], 2 * c2[1:], atol=1e-7 * np.abs(c2).max())


@pytest.mark.parametrize(
    ("values", "step", "message"),
    [(np.zeros((1, 2)), 0.1, "two samples"), (np.zeros((3, 2)), 0.0, "positive and finite")],
)
def test_bad_grids_are_refused(values: np.ndarray, step: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        clamped_cubic_coefficients(values, step)
