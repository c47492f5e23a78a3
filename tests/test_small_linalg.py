"""constraints.linalg, the compiled small linear algebra, against numpy (an independent source)."""

from __future__ import annotations

import numpy as np
import pytest

from constraints.linalg import (
    assign,
    damped_minimum_norm,
    damped_square_solve,
    impulse_projection,
    mm,
    mv,
    solve,
    solve_small,
)

RNG = np.random.default_rng(20261215)


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7])
@pytest.mark.parametrize("columns", [None, 1, 4])
def test_solve_matches_numpy(n: int, columns: int | None) -> None:
    for _ in range(20):
        A = RNG.normal(size=(n, n))
        B = RNG.normal(size=n if columns is None else (n, columns))
        A_before, B_before = A.copy(), B.copy()
        X = solve(A, B)
        assert X.shape == B.shape
        np.testing.assert_allclose(X, np.linalg.solve(A, B), rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(A @ X, B, atol=1e-10)
        np.testing.assert_array_equal(A, A_before)  # inputs are left as they were
        np.testing.assert_array_equal(B, B_before)


def test_solve_pivots_and_takes_strided_views() -> None:
    A = np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]])  # a zero first pivot
    B = np.arange(12.0).reshape(3, 4)
    np.testing.assert_allclose(solve(A, B), np.linalg.solve(A, B), rtol=1e-12)
    big = RNG.normal(size=(6, 6))
    A_view, B_view = big[::2, ::2], big[1::2, 1]  # neither is contiguous
    np.testing.assert_allclose(solve(A_view, B_view), np.linalg.solve(A_view, B_view), rtol=1e-9)
    np.testing.assert_allclose(solve(A.T, B[:, 0]), np.linalg.solve(A.T, B[:, 0]), rtol=1e-12)


def test_solve_raises_numpys_errors() -> None:
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        solve(np.zeros((3, 3)), np.ones(3))
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        solve(np.array([[1.0, np.nan], [0.0, 1.0]]), np.ones(2))
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        solve(np.eye(2), np.array([1.0, np.inf]))
    with pytest.raises(ValueError, match="square"):
        solve(np.ones((2, 3)), np.ones(2))
    with pytest.raises(ValueError, match="rows"):
        solve(np.eye(2), np.ones(3))


def test_assign_copies_into_arrays_and_views() -> None:
    target = np.zeros(4)
    assign(target, np.arange(4.0))
    np.testing.assert_array_equal(target, np.arange(4.0))
    matrix = np.zeros((3, 4))
    assign(matrix, np.arange(12.0).reshape(3, 4))
    np.testing.assert_array_equal(matrix, np.arange(12.0).reshape(3, 4))
    assign(matrix[:, 2], np.array([-1.0, -2.0, -3.0]))  # a strided column
    np.testing.assert_array_equal(matrix[:, 2], [-1.0, -2.0, -3.0])
    np.testing.assert_array_equal(matrix[:, 1], [1.0, 5.0, 9.0])  # its neighbours untouched
    assign(matrix[1], np.full(4, 7.0))
    np.testing.assert_array_equal(matrix[1], np.full(4, 7.0))
    with pytest.raises(ValueError, match="differ in shape"):
        assign(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="differ in shape"):
        assign(np.zeros((2, 3)), np.zeros((3, 2)))


def test_products_match_numpy() -> None:
    A, B, x = RNG.normal(size=(3, 5)), RNG.normal(size=(5, 2)), RNG.normal(size=5)
    np.testing.assert_allclose(mm(A, B), A @ B, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(mv(A, x), A @ x, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_solve_small_exact_and_damped(m: int) -> None:
    S, r = RNG.normal(size=(m, m)) + 3.0 * np.eye(m), RNG.normal(size=m)
    np.testing.assert_allclose(solve_small(S, r, 0.0), np.linalg.solve(S, r), rtol=1e-10)
    damping = 0.3
    expected = np.linalg.solve(S.T @ S + damping**2 * np.eye(m), S.T @ r)
    np.testing.assert_allclose(solve_small(S, r, damping), expected, rtol=1e-10)
    np.testing.assert_allclose(damped_square_solve(S, r, damping), expected, rtol=1e-10)


def test_damped_minimum_norm_is_the_minimum_norm_solution() -> None:
    A, rhs = RNG.normal(size=(2, 5)), RNG.normal(size=2)
    x = damped_minimum_norm(A, rhs, 1e-9)
    np.testing.assert_allclose(A @ x, rhs, atol=1e-9)
    np.testing.assert_allclose(x, np.linalg.pinv(A) @ rhs, atol=1e-8)  # in A's row space


def test_impulse_projection_cancels_the_normal_velocity() -> None:
    root = RNG.normal(size=(4, 4))
    M_inv = np.linalg.inv(root @ root.T + 4.0 * np.eye(4))
    J, v = RNG.normal(size=(2, 4)), RNG.normal(size=4)
    v_plus, impulse = impulse_projection(M_inv, J, J, v, 1e-12)
    np.testing.assert_allclose(J @ v_plus, 0.0, atol=1e-10)
    np.testing.assert_allclose(v - v_plus, M_inv @ J.T @ impulse, atol=1e-12)
