"""Small damped linear solves, with a scalar fast path for one constraint."""

from __future__ import annotations

import numpy as np

__all__ = ["damped_minimum_norm", "damped_square_solve"]


def damped_minimum_norm(A: np.ndarray, rhs: np.ndarray, damping: float = 1e-7) -> np.ndarray:
    r"""x = Aᵀ (A Aᵀ + μ² I)⁻¹ rhs for A (m, n): the minimum-norm solution of A x = rhs.

    μ = damping · max(1, ‖A‖_F) keeps x finite where A loses rank.
    """
    scale = max(1.0, float(np.sum(A * A)))
    mu2 = damping * damping * scale
    if A.shape[0] == 1:
        row = A[0]
        return row * (rhs[0] / (row @ row + mu2))
    gram = A @ A.T
    return A.T @ np.linalg.solve(gram + mu2 * np.eye(gram.shape[0]), rhs)


def damped_square_solve(S: np.ndarray, rhs: np.ndarray, damping: float) -> np.ndarray:
    """argmin ‖S x − rhs‖² + damping² ‖x‖² for a small square S (m, m)."""
    if S.shape[0] == 1:
        s = S[0, 0]
        return rhs * (s / (s * s + damping * damping))
    St = S.T
    return np.linalg.solve(St @ S + damping * damping * np.eye(S.shape[0]), St @ rhs)
