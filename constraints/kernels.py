r"""Compiled forms of the constraint geometry: surfaces on a point, the tangent basis, the
particular solution. The Python API (:class:`~constraints.surfaces.Plane`, …,
:class:`~constraints.nullspace.TangentBasis`, :meth:`SurfaceConstraint.terms`) calls these same
functions, and so does the compiled simulation step.

Surfaces are described by a kind and a row of parameters (see :data:`PLANE`, :data:`SPHERE`,
:data:`CYLINDER`); with x the point, J_x its Jacobian and J̇_x v its classical acceleration bias,

.. math:: Φ_i = φ_i(x), \qquad J_{Φ,i} = ∇φ_i^T J_x, \qquad
          \dot J_{Φ,i} v = ∇φ_i^T \dot J_x v + \dot x^T ∇^2φ_i \dot x .
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from constraints.linalg import assign, solve

__all__ = [
    "CYLINDER",
    "PLANE",
    "SPHERE",
    "SURFACE_PARAMETERS",
    "TANGENT_AMBIGUOUS",
    "TANGENT_ENTERED_RANK_LOSS",
    "TANGENT_LEFT_RANK_LOSS",
    "PointSurfaces",
    "TangentLayout",
    "TangentMemory",
    "independent_coordinate",
    "particular_solution",
    "smallest_singular_value",
    "surface_curvature",
    "surface_gradient",
    "surface_hessian",
    "surface_normals",
    "surface_terms",
    "surface_value",
    "tangent_basis",
]

PLANE = 0
"""Parameters (n̂ (3), n̂ᵀp): φ = n̂ᵀx − n̂ᵀp."""
SPHERE = 1
"""Parameters (c (3), r): φ = (‖x − c‖² − r²) / 2r."""
CYLINDER = 2
"""Parameters (p (3), r, P = I − â âᵀ (9, row-major)): φ = (‖P (x − p)‖² − r²) / 2r."""
SURFACE_PARAMETERS = 13
"""Length of a surface's parameter row."""

TANGENT_ENTERED_RANK_LOSS = 1
"""Event of :func:`tangent_basis`: J_Φ lost rank at this call (the basis is held from now on)."""
TANGENT_LEFT_RANK_LOSS = 2
"""Event: J_Φ is regular again."""
TANGENT_AMBIGUOUS = 3
"""Event: rank loss with neither a held basis nor a hint (the branch is undetermined)."""


@njit(cache=True)
def _cylinder_offset(params: np.ndarray, x: np.ndarray) -> np.ndarray:
    """P (x − p) for a cylinder's parameter row."""
    return params[4:13].reshape(3, 3) @ (x - params[:3])


@njit(cache=True)
def surface_value(kind: int, params: np.ndarray, x: np.ndarray) -> float:
    """φ(x) [m]."""
    if kind == PLANE:
        return params[:3] @ x - params[3]
    r = params[3]
    d = x - params[:3] if kind == SPHERE else _cylinder_offset(params, x)
    return (d @ d - r**2) / (2.0 * r)


@njit(cache=True)
def surface_gradient(kind: int, params: np.ndarray, x: np.ndarray) -> np.ndarray:
    """∇φ(x) (3,)."""
    if kind == PLANE:
        return params[:3].copy()
    if kind == SPHERE:
        return (x - params[:3]) / params[3]
    return _cylinder_offset(params, x) / params[3]


@njit(cache=True)
def surface_hessian(kind: int, params: np.ndarray, x: np.ndarray) -> np.ndarray:
    """∇²φ(x) (3, 3) [1/m]: 0 for a plane, I/r for a sphere, P/r for a cylinder (each constant:
    ∇³φ = 0)."""
    if kind == PLANE:
        return np.zeros((3, 3))
    if kind == SPHERE:
        return np.eye(3) / params[3]
    return params[4:13].reshape(3, 3) / params[3]


@njit(cache=True)
def surface_curvature(kind: int, params: np.ndarray, x: np.ndarray, xdot: np.ndarray) -> float:
    """ẋᵀ ∇²φ ẋ [m/s²]: 0 for a plane, ‖ẋ‖²/r for a sphere, ẋᵀ (P/r) ẋ for a cylinder."""
    if kind == PLANE:
        return 0.0
    if kind == SPHERE:
        return (xdot @ xdot) / params[3]
    hessian = params[4:13].reshape(3, 3) / params[3]
    return (xdot @ hessian) @ xdot


@njit(cache=True)
def surface_terms(
    kinds: np.ndarray,
    params: np.ndarray,
    x: np.ndarray,
    Jx: np.ndarray,
    acceleration_bias: np.ndarray,
    v: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ (m,), J_Φ (m, nv) and J̇_Φ v (m,) of m surfaces on a point (see the module docstring).

    Args:
        kinds: the surfaces' kinds (m,); params: their parameter rows (m, 13).
        x: the point (3,) [m]; Jx: its Jacobian (3, nv); acceleration_bias: J̇_x v (3,) [m/s²].
        v: the joint velocity (nv,).
    """
    m, nv = kinds.shape[0], Jx.shape[1]
    phi = np.empty(m)
    J = np.empty((m, nv))
    Jdot_v = np.empty(m)
    xdot = Jx @ v
    for i in range(m):
        row = params[i]
        phi[i] = surface_value(kinds[i], row, x)
        gradient = surface_gradient(kinds[i], row, x)
        assign(J[i], gradient @ Jx)
        Jdot_v[i] = gradient @ acceleration_bias + surface_curvature(kinds[i], row, x, xdot)
    return phi, J, Jdot_v


@njit(cache=True)
def surface_normals(kinds: np.ndarray, params: np.ndarray, x: np.ndarray) -> np.ndarray:
    """∇φ_i(x) of m surfaces on a point, one row per surface (m, 3)."""
    normals = np.empty((kinds.shape[0], 3))
    for i in range(kinds.shape[0]):
        assign(normals[i], surface_gradient(kinds[i], params[i], x))
    return normals


class PointSurfaces(NamedTuple):
    """A point of a frame held on m surfaces, as compiled code evaluates it."""

    frame_id: int
    """Pinocchio id of the frame."""
    offset: np.ndarray
    """The point in the frame's coordinates (3,) [m]."""
    has_offset: bool
    """False for the frame's origin."""
    kinds: np.ndarray
    """The surfaces' kinds (m,) int64."""
    params: np.ndarray
    """Their parameter rows (m, 13)."""


class TangentLayout(NamedTuple):
    """The fixed part of a tangent basis: the partition and what serves at rank loss."""

    independent: np.ndarray
    """Velocity indices of the independent coordinates (k,) (int64)."""
    dependent: np.ndarray
    """Velocity indices of the dependent coordinates (m,) (int64)."""
    template: np.ndarray
    """L with its independent rows the identity and the dependent rows zero (nv, k)."""
    rank_tolerance: float
    """σ_min(J_b) below which J_Φ counts as rank deficient."""
    hint: np.ndarray
    """The branch hint as a basis, H (H_a)⁻¹ (nv, k); unused unless ``has_hint``."""
    has_hint: bool
    """Whether a branch hint was given."""


class TangentMemory(NamedTuple):
    """The branch history of a tangent basis, updated in place."""

    held: np.ndarray
    """The last regular basis (nv, k)."""
    flags: np.ndarray
    """(has a held basis, is in rank loss) as 0/1 (2,) int64."""


@njit(cache=True)
def smallest_singular_value(A: np.ndarray) -> float:
    r"""σ_min of an (m, n) matrix with m ≤ n, by one-sided Jacobi (Hestenes) on its rows.

    Plane rotations G of row pairs (G A has A's singular values) until every pair is
    orthogonal to 1e-15 of the product of their norms; the singular values are then the rows'
    norms, to high relative accuracy. The same values as LAPACK's SVD within rounding, without
    its call and workspace: a few µs less per call for m = 3 (``benchmarks/bench_steps.py``).
    """
    m, n = A.shape
    U = A.copy()
    if m > 1:
        for _ in range(60):
            rotated = False
            for i in range(m - 1):
                for j in range(i + 1, m):
                    alpha = beta = gamma = 0.0
                    for k in range(n):
                        alpha += U[i, k] * U[i, k]
                        beta += U[j, k] * U[j, k]
                        gamma += U[i, k] * U[j, k]
                    if gamma == 0.0 or abs(gamma) <= 1e-15 * np.sqrt(alpha * beta):
                        continue
                    rotated = True
                    zeta = (beta - alpha) / (2.0 * gamma)
                    t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                    c = 1.0 / np.sqrt(1.0 + t * t)
                    s = c * t
                    for k in range(n):
                        ui, uj = U[i, k], U[j, k]
                        U[i, k] = c * ui - s * uj
                        U[j, k] = s * ui + c * uj
            if not rotated:
                break
    smallest = np.inf
    for i in range(m):
        norm2 = 0.0
        for k in range(n):
            norm2 += U[i, k] * U[i, k]
        smallest = min(smallest, norm2)
    return np.sqrt(smallest)


@njit(cache=True)
def _sigma_min(J: np.ndarray, dependent: np.ndarray) -> float:
    """σ_min(J_b) of the square block J_b = J[:, dependent] (m, m)."""
    m = dependent.shape[0]
    if m == 1:
        return abs(J[0, dependent[0]])
    Jb = np.empty((m, m))
    for column in range(m):
        for row in range(m):
            Jb[row, column] = J[row, dependent[column]]
    return smallest_singular_value(Jb)


@njit(cache=True, inline="always")
def tangent_basis(
    layout: TangentLayout, memory: TangentMemory, J: np.ndarray
) -> tuple[np.ndarray, float, bool, int]:
    r"""L = P [I; −J_b⁻¹ J_a] where J_b is regular, else the held basis (or the hint).

    Returns:
        L (nv, k), σ_min(J_b), whether J_Φ is rank deficient, and an event
        (0, :data:`TANGENT_ENTERED_RANK_LOSS`, :data:`TANGENT_LEFT_RANK_LOSS` or
        :data:`TANGENT_AMBIGUOUS`, in which case L is meaningless).
    """
    a, b = layout.independent, layout.dependent
    flags = memory.flags
    sigma = _sigma_min(J, b)
    if sigma >= layout.rank_tolerance:
        L = layout.template.copy()
        if b.shape[0] == 1:
            d = b[0]
            scale = -1.0 / J[0, d]
            if a.shape[0] == 1:
                L[d, 0] = -J[0, a[0]] / J[0, d]
            else:
                for column in range(a.shape[0]):
                    L[d, column] = J[0, a[column]] * scale
        else:
            Jb = np.empty((J.shape[0], b.shape[0]))
            for column in range(b.shape[0]):
                assign(Jb[:, column], J[:, b[column]])
            Ja = np.empty((J.shape[0], a.shape[0]))
            for column in range(a.shape[0]):
                assign(Ja[:, column], J[:, a[column]])
            block = solve(Jb, Ja)
            for row in range(b.shape[0]):
                for column in range(a.shape[0]):
                    L[b[row], column] = -block[row, column]
        assign(memory.held, L)
        event = TANGENT_LEFT_RANK_LOSS if flags[1] else 0
        flags[0] = 1
        flags[1] = 0
        return L, sigma, False, event
    event = 0 if flags[1] else TANGENT_ENTERED_RANK_LOSS
    flags[1] = 1
    if flags[0]:
        return memory.held.copy(), sigma, True, event
    if layout.has_hint:
        return layout.hint.copy(), sigma, True, event
    return layout.template.copy(), sigma, True, TANGENT_AMBIGUOUS


@njit(cache=True)
def particular_solution(
    J: np.ndarray, rhs: np.ndarray, dependent: np.ndarray, rank_deficient: bool
) -> np.ndarray:
    """The vector p (nv,) with p_a = 0 and J p = rhs: p_b = J_b⁻¹ rhs; zero at rank loss (where
    the held basis has zero time derivative)."""
    p = np.zeros(J.shape[1])
    if rank_deficient:
        return p
    if dependent.shape[0] == 1:
        p[dependent[0]] = rhs[0] / J[0, dependent[0]]
        return p
    Jb = np.empty((J.shape[0], dependent.shape[0]))
    for column in range(dependent.shape[0]):
        assign(Jb[:, column], J[:, dependent[column]])
    solution = solve(Jb, rhs)
    for row in range(dependent.shape[0]):
        p[dependent[row]] = solution[row]
    return p


@njit(cache=True)
def independent_coordinate(q: np.ndarray, index: int, continuous: bool, near: float) -> float:
    """An independent coordinate read out of q: q[index], or for a continuous joint its angle
    atan2(sin, cos) taken on the turn nearest ``near`` (the reference), so that the error
    q_a − q_a,d is the angle difference in (−π, π]."""
    if not continuous:
        return q[index]
    c, s = q[index], q[index + 1]
    cos_near, sin_near = np.cos(near), np.sin(near)
    return near + np.arctan2(s * cos_near - c * sin_near, c * cos_near + s * sin_near)
