"""Small linear algebra for the few-by-few matrices of an arm: products, damped solves, and the
velocity projection of a constraint impulse, compiled (numba) where inner loops call them."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "MINIMUM_NORM_DAMPING",
    "assign",
    "damped_minimum_norm",
    "damped_square_solve",
    "impulse_onto",
    "impulse_projection",
    "mm",
    "mv",
    "solve",
    "solve_small",
]


@njit(cache=True)
def assign(target: np.ndarray, source: np.ndarray) -> None:
    """target[...] = source, element by element, for arrays of one shape (any number of
    dimensions; either may be a strided view).

    Compiled code writes arrays into arrays with this, not with slice assignment: numba's slice
    assignment compiles an error path that formats both shapes as text, which took seconds of a
    first run's compilation (``python benchmarks/profile_compilation.py`` lists it as
    ``ol_raise_with_shape_context_cpu`` wherever one is left). Same cost per element once
    compiled.

    Raises:
        ValueError: the shapes differ.
    """
    if target.shape != source.shape:
        raise ValueError("assign: the target and the source differ in shape")
    for index in np.ndindex(target.shape):
        target[index] = source[index]


MINIMUM_NORM_DAMPING = 1e-7
"""The damping factor of :func:`damped_minimum_norm` where none is chosen (a constant passed,
not a default: an omitted argument compiles a specialisation of its own)."""


@njit(cache=True)
def damped_minimum_norm(A: np.ndarray, rhs: np.ndarray, damping: float) -> np.ndarray:
    r"""x = Aᵀ (A Aᵀ + μ² I)⁻¹ rhs for A (m, n): the minimum-norm solution of A x = rhs.

    μ = damping · max(1, ‖A‖_F) keeps x finite where A loses rank.
    """
    A = np.ascontiguousarray(A)
    scale = max(1.0, np.sum(A * A))
    mu2 = damping * damping * scale
    if A.shape[0] == 1:
        row = A[0]
        return row * (rhs[0] / (row @ row + mu2))
    gram = A @ A.T
    return A.T @ solve(gram + mu2 * np.eye(gram.shape[0]), rhs)


@njit(cache=True)
def damped_square_solve(S: np.ndarray, rhs: np.ndarray, damping: float) -> np.ndarray:
    """argmin ‖S x − rhs‖² + damping² ‖x‖² for a small square S (m, m)."""
    if S.shape[0] == 1:
        s = S[0, 0]
        return rhs * (s / (s * s + damping * damping))
    St = S.T.copy()
    return solve(mm(St, S) + damping * damping * np.eye(S.shape[0]), mv(St, rhs))


@njit(cache=True)
def impulse_onto(
    M_inv: np.ndarray,
    J: np.ndarray,
    J_impulse: np.ndarray,
    v: np.ndarray,
    rate: np.ndarray,
    damping: float,
) -> tuple[np.ndarray, np.ndarray]:
    r"""The velocity after a constraint impulse along the normals J_0 that cancels the
    constraint's rate Φ̇ = ``rate`` (J_Φ v, plus ∂Φ/∂t for a moving constraint).

    .. math:: Λ = (J_Φ M^{-1} J_0^T)^{-1} Φ̇, \qquad v^+ = v − M^{-1} J_0^T Λ

    (damped least squares with ``damping`` where J_Φ M⁻¹ J_0ᵀ is singular). Λ [N·s] has the sign
    of λ: the impulse adds Λ/dt to the constraint force of the step.

    Returns:
        v⁺ (nv,) and Λ (m,).
    """
    B = M_inv @ J_impulse.T
    impulse = damped_square_solve(J @ B, rate, damping)
    return v - B @ impulse, impulse


@njit(cache=True)
def impulse_projection(
    M_inv: np.ndarray, J: np.ndarray, J_impulse: np.ndarray, v: np.ndarray, damping: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`impulse_onto` the rate J_Φ v of a constraint that does not move."""
    return impulse_onto(M_inv, J, J_impulse, v, J @ v, damping)


@njit(cache=True)
def mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x by loops: on the few-by-few matrices of an arm, cheaper than a BLAS call."""
    rows, columns = A.shape
    out = np.zeros(rows)
    for i in range(rows):
        acc = 0.0
        for j in range(columns):
            acc += A[i, j] * x[j]
        out[i] = acc
    return out


@njit(cache=True)
def mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B by loops (small matrices, see :func:`mv`)."""
    rows, inner = A.shape
    columns = B.shape[1]
    out = np.zeros((rows, columns))
    for i in range(rows):
        for k in range(inner):
            a = A[i, k]
            for j in range(columns):
                out[i, j] += a * B[k, j]
    return out


@njit(cache=True)
def solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X = A⁻¹ B for a small square A (n, n) and B (n,) or (n, k): Gaussian elimination with
    partial pivoting, then back substitution. A and B are left as they are.

    The compiled code solves with this rather than ``np.linalg.solve``, whose numba form compiles
    LAPACK's calling code and the same shape-formatting error path as slice assignment (see
    :func:`assign`); the same errors as ``np.linalg.solve`` are raised.

    Raises:
        np.linalg.LinAlgError: A or B holds an inf or a NaN, or A is singular (a zero pivot).
    """
    n = A.shape[0]
    if A.shape[1] != n or B.shape[0] != n:
        raise ValueError("solve: A must be square (n, n) and B have n rows")
    LU = A.copy()
    X = B.copy()
    R = X.reshape((n, X.size // n))
    for index in np.ndindex(LU.shape):
        if not np.isfinite(LU[index]):
            raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    for index in np.ndindex(R.shape):
        if not np.isfinite(R[index]):
            raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    columns = R.shape[1]
    for k in range(n):
        pivot, largest = k, abs(LU[k, k])
        for i in range(k + 1, n):
            if abs(LU[i, k]) > largest:
                pivot, largest = i, abs(LU[i, k])
        if largest == 0.0:
            raise np.linalg.LinAlgError("Matrix is singular to machine precision.")
        if pivot != k:
            for j in range(n):
                LU[k, j], LU[pivot, j] = LU[pivot, j], LU[k, j]
            for j in range(columns):
                R[k, j], R[pivot, j] = R[pivot, j], R[k, j]
        inverse = 1.0 / LU[k, k]
        for i in range(k + 1, n):
            factor = LU[i, k] * inverse
            for j in range(k + 1, n):
                LU[i, j] -= factor * LU[k, j]
            for j in range(columns):
                R[i, j] -= factor * R[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(columns):
            total = R[k, j]
            for c in range(k + 1, n):
                total -= LU[k, c] * R[c, j]
            R[k, j] = total / LU[k, k]
    return X


@njit(cache=True)
def solve_small(S: np.ndarray, r: np.ndarray, damping: float) -> np.ndarray:
    """S x = r for a small square S; damped least squares (SᵀS + μ²I) x = Sᵀ r where the
    damping μ > 0. (μ is a number, not a flag beside it: a literal flag would compile a
    specialisation per call site.)"""
    damped = damping > 0.0
    if S.shape[0] == 1:
        s = S[0, 0]
        out = np.empty(1)
        out[0] = r[0] * s / (s * s + damping * damping) if damped else r[0] / s
        return out
    if damped:
        St = S.T.copy()
        return solve(St @ S + damping * damping * np.eye(S.shape[0]), St @ r)
    return solve(S, r)
