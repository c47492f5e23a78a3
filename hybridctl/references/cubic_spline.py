r"""The clamped cubic spline through values sampled on a uniform grid, as piecewise cubics.

On the grid t_i = i h (i = 0 … n), the spline through y_i with zero slope at both ends has, on
[t_i, t_{i+1}) and with τ = t − t_i,

    y(t) = c3 τ³ + c2 τ² + c1 τ + c0,   c0 = y_i,  c1 = s_i,
    c2 = (3 Δ_i / h − 2 s_i − s_{i+1}) / h,   c3 = (s_i + s_{i+1} − 2 Δ_i / h) / h²,

Δ_i = y_{i+1} − y_i, where the slopes s solve the tridiagonal system of C² continuity

    s_{i−1} + 4 s_i + s_{i+1} = 3 (y_{i+1} − y_{i−1}) / h   (i = 1 … n − 1),   s_0 = s_n = 0.

This is :class:`scipy.interpolate.CubicSpline` with ``bc_type="clamped"`` on a uniform grid
(``tests/test_cubic_spline.py`` holds the two together). It is written here, on
:func:`scipy.linalg.solve_banded`, because ``scipy.interpolate`` takes about 0.25 s to import,
a tenth of a warm run's start, for this one fit; ``scipy.linalg`` is loaded by numba anyway.
"""

from __future__ import annotations

import numpy as np

__all__ = ["clamped_cubic_coefficients", "evaluate_cubics"]


def clamped_cubic_coefficients(values: np.ndarray, step: float) -> np.ndarray:
    """The piecewise cubics (n, 4, …) of the clamped spline through ``values`` (n + 1, …)
    sampled every ``step`` [s]: row i holds c3, c2, c1, c0 of [t_i, t_{i+1}) (module
    docstring).

    Raises:
        ValueError: fewer than two samples, or a step that is not positive and finite.
    """
    from scipy.linalg import solve_banded

    values = np.asarray(values, dtype=float)
    if values.shape[0] < 2:
        raise ValueError(f"a spline needs two samples or more; got {values.shape[0]}")
    if not (np.isfinite(step) and step > 0.0):
        raise ValueError(f"the grid's step must be positive and finite; got {step!r}")
    n = values.shape[0] - 1
    flat = values.reshape(n + 1, -1)
    slopes = np.zeros_like(flat)
    if n > 1:
        bands = np.zeros((3, n - 1))
        bands[0, 1:], bands[1], bands[2, :-1] = 1.0, 4.0, 1.0
        slopes[1:-1] = solve_banded((1, 1), bands, 3.0 * (flat[2:] - flat[:-2]) / step)
    rise = (flat[1:] - flat[:-1]) / step
    coefficients = np.stack(
        [
            (slopes[:-1] + slopes[1:] - 2.0 * rise) / step**2,
            (3.0 * rise - 2.0 * slopes[:-1] - slopes[1:]) / step,
            slopes[:-1],
            flat[:-1],
        ],
        axis=1,
    )
    return coefficients.reshape(n, 4, *values.shape[1:])


def evaluate_cubics(
    coefficients: np.ndarray, step: float, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The value, first and second derivatives (N, …) at ``times`` (N,) [s] of the piecewise
    cubics of :func:`clamped_cubic_coefficients`; a time outside the grid is evaluated at the
    end it is nearest (the spline holds its end value, at zero slope, beyond it)."""
    end = step * coefficients.shape[0]
    clamped = np.clip(np.asarray(times, dtype=float), 0.0, end)
    index = np.minimum((clamped / step).astype(int), coefficients.shape[0] - 1)
    h = (clamped - index * step).reshape(-1, *([1] * (coefficients.ndim - 2)))
    c3, c2, c1, c0 = (coefficients[index, i] for i in range(4))
    value = ((c3 * h + c2) * h + c1) * h + c0
    rate = (3.0 * c3 * h + 2.0 * c2) * h + c1
    curvature = 6.0 * c3 * h + 2.0 * c2
    return value, rate, curvature
