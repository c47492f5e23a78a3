r"""Compiled forms of the orientation constraints (:mod:`constraints.orientation`): the rows Φ,
J_Φ, J̇_Φ v on the rotation of a frame, and the moving targets they are measured against.

Everything is world-aligned. A rotation that moves is a :class:`RotationMotion` (R, its angular
Jacobian J_ω with ω = J_ω v, ω, and α = J̇_ω v, its angular acceleration at zero q̈); a unit
direction that moves is a :class:`DirectionMotion` (d, J_d with ḋ = J_d v, ḋ, and d̈ at zero q̈).
The tool frame's own motion comes from Pinocchio's frame quantities
(:func:`frame_rotation_motion`); the targets are constant, the unit normal of a surface at the
contact point (:func:`unit_normal`), or the surface's tangent frame there
(:func:`tangent_frame`). The Python classes call these functions, and the compiled step
composes the same ones through :func:`orientation_part_terms`, which reads a part of any kind
from one record (:class:`OrientationParts`) by its kind code (:data:`AXIS_ALIGNMENT`,
:data:`FIXED_AXIS`, :data:`FIXED_ORIENTATION`, :data:`SURFACE_ORIENTATION`), as the surface
kernels read a surface: one compiled form for every kind and combination.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints.kernels import surface_gradient, surface_hessian
from constraints.linalg import mv

__all__ = [
    "AXIS_ALIGNMENT",
    "FIXED_AXIS",
    "FIXED_ORIENTATION",
    "MARGIN",
    "SURFACE_ORIENTATION",
    "DirectionMotion",
    "OrientationParts",
    "RotationMotion",
    "axis_alignment_terms",
    "frame_rotation_motion",
    "orientation_part_terms",
    "orientation_terms",
    "tangent_frame",
    "unit_normal",
]


MARGIN = 1e-9
"""Smallest margin at which a measure is evaluated (1 + cos θ of an axis, 1 + tr E of a
rotation, the sine of a tangent frame's reference to the normal, ‖∇φ‖): at or below it a
function returns NaN rows with its margin, and never divides by it."""


class RotationMotion(NamedTuple):
    """A rotation that moves with the arm, world-aligned."""

    R: np.ndarray
    """The rotation (3, 3) (world ← frame)."""
    J: np.ndarray
    """Its angular Jacobian (3, nv): ω = J v."""
    omega: np.ndarray
    """ω (3,) [rad/s]."""
    bias: np.ndarray
    """J̇ v (3,) [rad/s²]: the angular acceleration at zero q̈."""


class DirectionMotion(NamedTuple):
    """A unit direction that moves with the arm, world axes."""

    d: np.ndarray
    """The direction (3,), ‖d‖ = 1."""
    J: np.ndarray
    """Its Jacobian (3, nv): ḋ = J v [1/rad]."""
    rate: np.ndarray
    """ḋ (3,) [1/s]."""
    bias: np.ndarray
    """d̈ at zero q̈ (3,) [1/s²]."""


@njit(cache=True, inline="always")
def _cross(a: Any, b: Any) -> tuple[float, float, float]:
    """a × b of two 3-vectors (arrays or tuples), as a tuple."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def _vector(a: tuple[float, float, float]) -> np.ndarray:
    out = np.empty(3)
    out[0], out[1], out[2] = a[0], a[1], a[2]
    return out


@njit(cache=True, inline="always")
def _dot(a: Any, b: Any) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


_ZERO3 = (0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def _matvec3(
    A: np.ndarray, x: Any, start: tuple[float, float, float]
) -> tuple[float, float, float]:
    """start + A x for a (3, 3) A and a 3-vector x, as a tuple."""
    return (
        start[0] + A[0, 0] * x[0] + A[0, 1] * x[1] + A[0, 2] * x[2],
        start[1] + A[1, 0] * x[0] + A[1, 1] * x[1] + A[1, 2] * x[2],
        start[2] + A[2, 0] * x[0] + A[2, 1] * x[1] + A[2, 2] * x[2],
    )


@njit(cache=True, inline="always")
def _project(n: np.ndarray, u: tuple[float, float, float]) -> tuple[float, float, float]:
    """(I − n nᵀ) u for a unit n, as a tuple."""
    along = _dot(n, u)
    return (u[0] - n[0] * along, u[1] - n[1] * along, u[2] - n[2] * along)


@njit(cache=True, inline="always")
def _tmatvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Aᵀ x."""
    out = np.zeros(A.shape[1])
    for j in range(A.shape[1]):
        for i in range(A.shape[0]):
            out[j] += A[i, j] * x[i]
    return out


@njit(cache=True)
def frame_rotation_motion(
    placement: np.ndarray, J6: np.ndarray, acceleration: np.ndarray, velocity: np.ndarray
) -> RotationMotion:
    """The frame's :class:`RotationMotion` from its world placement (4, 4), world-aligned
    Jacobian J_6 (6, nv), classical acceleration at zero q̈ (6,) and velocity (6,), as
    :func:`robots.robot.frame_state` gives them (the angular rows and parts are the last 3)."""
    nv = J6.shape[1]
    R = np.empty((3, 3))
    J = np.empty((3, nv))
    omega = np.empty(3)
    bias = np.empty(3)
    for r in range(3):
        for c in range(3):
            R[r, c] = placement[r, c]
        for j in range(nv):
            J[r, j] = J6[3 + r, j]
        omega[r] = velocity[3 + r]
        bias[r] = acceleration[3 + r]
    return RotationMotion(R, J, omega, bias)


@njit(cache=True)
def unit_normal(
    g: np.ndarray,
    H: np.ndarray,
    third: np.ndarray,
    Jx: np.ndarray,
    xdot: np.ndarray,
    x_bias: np.ndarray,
) -> tuple[DirectionMotion, float]:
    r"""The unit normal n = g/‖g‖ of a surface at a moving point x, g = ∇φ(x).

    With s = ‖g‖, P = I − n nᵀ, ġ = H ẋ and g̈ = H ẍ + ∇³φ[ẋ, ẋ]:

    .. math:: \dot n = P \dot g / s, \qquad
              \ddot n = P \ddot g / s − 2 \dot n (n^T \dot g) / s − n (\dot n^T \dot g) / s,

    so J_n = P H J_x / s, and the bias (zero q̈) takes g̈ = H J̇_x v + ∇³φ[ẋ, ẋ].

    Args:
        g: ∇φ(x) (3,); H: ∇²φ(x) (3, 3); third: ∇³φ(x)[ẋ, ẋ] (3,) (zero for a plane, a
            sphere, a cylinder).
        Jx: the point's Jacobian (3, nv); xdot: ẋ (3,) [m/s]; x_bias: J̇_x v (3,) [m/s²].

    Returns:
        The normal's :class:`DirectionMotion`, and s = ‖∇φ‖ (NaNs where s ≤ :data:`MARGIN`).
    """
    s = np.sqrt(_dot(g, g))
    nv = Jx.shape[1]
    if not s > MARGIN:
        nan3 = np.full(3, np.nan)
        return DirectionMotion(nan3, np.full((3, nv), np.nan), nan3.copy(), nan3.copy()), s
    n = g / s
    # P u = u − n (nᵀu); J_n = P H J_x / s = (H J_x − n (nᵀH) J_x) / s
    nH = (
        n[0] * H[0, 0] + n[1] * H[1, 0] + n[2] * H[2, 0],
        n[0] * H[0, 1] + n[1] * H[1, 1] + n[2] * H[2, 1],
        n[0] * H[0, 2] + n[1] * H[1, 2] + n[2] * H[2, 2],
    )
    J = np.empty((3, nv))
    for j in range(nv):
        along = nH[0] * Jx[0, j] + nH[1] * Jx[1, j] + nH[2] * Jx[2, j]
        for r in range(3):
            HJ = H[r, 0] * Jx[0, j] + H[r, 1] * Jx[1, j] + H[r, 2] * Jx[2, j]
            J[r, j] = (HJ - n[r] * along) / s
    g_rate = _matvec3(H, xdot, _ZERO3)
    g_accel = _matvec3(H, x_bias, (third[0], third[1], third[2]))
    Pg_rate, Pg_accel = _project(n, g_rate), _project(n, g_accel)
    rate = np.empty(3)
    for r in range(3):
        rate[r] = Pg_rate[r] / s
    along, across = 2.0 * _dot(n, g_rate) / s, _dot(rate, g_rate) / s
    bias = np.empty(3)
    for r in range(3):
        bias[r] = Pg_accel[r] / s - along * rate[r] - across * n[r]
    return DirectionMotion(n, J, rate, bias), s


@njit(cache=True)
def tangent_frame(normal: DirectionMotion, reference: np.ndarray) -> tuple[RotationMotion, float]:
    r"""The surface's tangent frame F = [t₁ t₂ n] along a moving unit normal n, with t₁ the unit
    reference direction r projected onto the tangent plane and t₂ = n × t₁.

    With μ = nᵀr, ρ = ‖r − μ n‖ = (1 − μ²)^½, c = μ/ρ, a = t₁ᵀṅ and b = t₂ᵀṅ, the frame turns at

    .. math:: ω_F = −b\, t_1 + a\, t_2 − c\, b\, n,

    and its angular acceleration follows by differentiating with ṫ_i = ω_F × t_i,
    ċ = ṅᵀr / ρ³ (the normal's bias n̈ gives the bias of ω̇_F).

    Returns:
        The frame's :class:`RotationMotion` and ρ, the sine of the angle between r and n (the
        frame is undefined where it vanishes, r along the normal: NaNs where ρ ≤ :data:`MARGIN`).
    """
    n, Jn, ndot, nddot = normal.d, normal.J, normal.rate, normal.bias
    mu = _dot(n, reference)
    projected = reference - mu * n
    rho = np.sqrt(_dot(projected, projected))
    nv = Jn.shape[1]
    if not rho > MARGIN:  # also for a NaN normal
        nan3 = np.full(3, np.nan)
        undefined = RotationMotion(
            np.full((3, 3), np.nan), np.full((3, nv), np.nan), nan3, nan3.copy()
        )
        return undefined, rho
    t1 = projected / rho
    t2 = _vector(_cross(n, t1))
    c = mu / rho
    R = np.empty((3, 3))
    for r in range(3):
        R[r, 0], R[r, 1], R[r, 2] = t1[r], t2[r], n[r]
    # ω_F = M ṅ with M = −t₁t₂ᵀ + t₂t₁ᵀ − c n t₂ᵀ, so J_F = M J_n
    M = np.empty((3, 3))
    for r in range(3):
        for k in range(3):
            M[r, k] = -t1[r] * t2[k] + t2[r] * t1[k] - c * n[r] * t2[k]
    J = np.zeros((3, nv))
    for r in range(3):
        for k in range(3):
            for j in range(nv):
                J[r, j] += M[r, k] * Jn[k, j]
    a, b = _dot(t1, ndot), _dot(t2, ndot)
    omega = -b * t1 + a * t2 - (c * b) * n
    t1dot, t2dot = _vector(_cross(omega, t1)), _vector(_cross(omega, t2))
    adot = _dot(t1dot, ndot) + _dot(t1, nddot)
    bdot = _dot(t2dot, ndot) + _dot(t2, nddot)
    cdot = _dot(ndot, reference) / (rho * rho * rho)
    bias = (
        -bdot * t1 - b * t1dot + adot * t2 + a * t2dot - (cdot * b + c * bdot) * n - (c * b) * ndot
    )
    return RotationMotion(R, J, omega, bias), rho


@njit(cache=True, inline="always")
def _undefined_rows(
    m: int, nv: int, margin: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    return np.full(m, np.nan), np.full((m, nv), np.nan), np.full(m, np.nan), margin


@njit(cache=True, inline="always")
def _direction_row(
    c: tuple[float, float, float],
    tool: RotationMotion,
    target: DirectionMotion,
    Jp: np.ndarray,
) -> tuple[float, float, float]:
    r"""p = cᵀd for a direction c = R c_f fixed in the tool (ċ = ω × c) and a target d:

    .. math:: J_p = (c × d)^T J_ω + c^T J_d, \qquad
              \ddot p_{bias} = (α × c + ω × (ω × c))^T d + 2 (ω × c)^T \dot d + c^T \ddot d_{bias}.

    Writes J_p into ``Jp`` (nv,); returns p, ṗ, p̈ at zero q̈ (scalars and 3-tuples: no
    arrays made).
    """
    d = target.d
    cd = _cross(c, d)
    tool_J, target_J = tool.J, target.J
    for j in range(Jp.shape[0]):
        Jp[j] = (tool_J[0, j] * cd[0] + tool_J[1, j] * cd[1] + tool_J[2, j] * cd[2]) + (
            target_J[0, j] * c[0] + target_J[1, j] * c[1] + target_J[2, j] * c[2]
        )
    wc = _cross(tool.omega, c)
    pdot = _dot(wc, d) + _dot(c, target.rate)
    ac, wwc = _cross(tool.bias, c), _cross(tool.omega, wc)
    turn = (ac[0] + wwc[0], ac[1] + wwc[1], ac[2] + wwc[2])
    pddot = _dot(turn, d) + 2.0 * _dot(wc, target.rate) + _dot(c, target.bias)
    return _dot(c, d), pdot, pddot


@njit(cache=True)
def axis_alignment_terms(
    tool: RotationMotion, basis: np.ndarray, target: DirectionMotion
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    r"""Φ (2,), J_Φ (2, nv), J̇_Φ v (2,) of "the tool direction e is along the target d": the
    stereographic coordinates of d seen from the tool,

    .. math:: Φ_i = \frac{2\, p_i}{1 + p_e}, \quad p_i = (R c_i)^T d \; (i = 1, 2), \;
              p_e = (R e)^T d,

    with (c₁, c₂, e) the rows of ``basis``, a right-handed orthonormal triad in the tool frame.
    |Φ| = 2 tan(θ/2), θ the angle from R e to d (dimensionless, θ [rad] to first order); Φ = 0
    only at R e = +d, and J_Φ has full rank wherever J_ω, J_d do, up to θ = π (the antipode
    R e = −d, where Φ is infinite). With k = 2/(1 + p_e):

    .. math:: J_{Φ,i} = k J_{p_i} − \tfrac{k^2}{2} p_i J_{p_e}, \qquad
              \dot J_{Φ,i} v = k \ddot p_i + 2 \dot k \dot p_i + \ddot k p_i,\;
              \dot k = −\tfrac{k^2}{2}\dot p_e,\;
              \ddot k = \tfrac{k^3}{2}\dot p_e^2 − \tfrac{k^2}{2}\ddot p_e

    (the p̈ at zero q̈, :func:`_direction_row`).

    Returns:
        Φ, J_Φ, J̇_Φ v, and the margin 1 + p_e = 1 + cos θ ∈ [0, 2] (Φ is undefined at 0:
        NaNs where the margin is at most :data:`MARGIN`).
    """
    nv = tool.J.shape[1]
    rows = np.empty((3, nv))
    R = tool.R
    p0, pdot0, pddot0 = _direction_row(_matvec3(R, basis[0], _ZERO3), tool, target, rows[0])
    p1, pdot1, pddot1 = _direction_row(_matvec3(R, basis[1], _ZERO3), tool, target, rows[1])
    p2, pdot2, pddot2 = _direction_row(_matvec3(R, basis[2], _ZERO3), tool, target, rows[2])
    values, rates = (p0, p1, p2), (pdot0, pdot1, pdot2)
    accelerations = (pddot0, pddot1, pddot2)
    margin = 1.0 + values[2]
    if not margin > MARGIN:
        return _undefined_rows(2, nv, margin)
    k = 2.0 / margin
    kdot = -0.5 * k * k * rates[2]
    kddot = 0.5 * k * k * k * rates[2] * rates[2] - 0.5 * k * k * accelerations[2]
    phi = np.empty(2)
    J = np.empty((2, nv))
    Jdot_v = np.empty(2)
    for i in range(2):
        phi[i] = k * values[i]
        for j in range(nv):
            J[i, j] = k * rows[i, j] - 0.5 * k * k * values[i] * rows[2, j]
        Jdot_v[i] = k * accelerations[i] + 2.0 * kdot * rates[i] + kddot * values[i]
    return phi, J, Jdot_v, margin


@njit(cache=True)
def orientation_terms(
    tool: RotationMotion, target: RotationMotion
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    r"""Φ (3,), J_Φ (3, nv), J̇_Φ v (3,) of "the tool's rotation R is the target's R_d": twice
    the Gibbs (Rodrigues) vector of the rotation error E = R_dᵀ R,

    .. math:: Φ = \frac{2 \operatorname{vee}(E − E^T)}{1 + \operatorname{tr} E}
              = 2 \tan(θ/2)\, u,

    θ, u the angle and axis of E (the axis in tool coordinates, equally the target's):
    dimensionless, θ [rad] to first order, Φ = 0 only at E = I, smooth for θ < π. With the
    relative angular velocity in tool axes ω_b = Rᵀ(ω − ω_d) and
    G(Φ) = I + ½[Φ]_× + ¼ΦΦᵀ (det G = 1 + ‖Φ‖²/4: J_Φ has the rank of J_ω − J_d),

    .. math:: \dot Φ = G ω_b, \quad J_Φ = G R^T (J_ω − J_d), \quad
              \dot J_Φ v = \dot G ω_b + G R^T (α − α_d − ω × (ω − ω_d)),

    with Ġ = ½[Φ̇]_× + ¼(Φ̇Φᵀ + ΦΦ̇ᵀ) and α, α_d the angular accelerations at zero q̈.

    Returns:
        Φ, J_Φ, J̇_Φ v, and the margin 1 + tr E = 4 cos²(θ/2) ∈ [0, 4] (Φ is undefined at 0:
        NaNs where the margin is at most :data:`MARGIN`).
    """
    R, Rd = tool.R, target.R
    E = np.zeros((3, 3))
    for r in range(3):
        for c in range(3):
            for k in range(3):
                E[r, c] += Rd[k, r] * R[k, c]
    margin = 1.0 + E[0, 0] + E[1, 1] + E[2, 2]
    nv = tool.J.shape[1]
    if not margin > MARGIN:
        return _undefined_rows(3, nv, margin)
    phi = np.empty(3)
    phi[0] = 2.0 * (E[2, 1] - E[1, 2]) / margin
    phi[1] = 2.0 * (E[0, 2] - E[2, 0]) / margin
    phi[2] = 2.0 * (E[1, 0] - E[0, 1]) / margin
    G = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            G[r, c] = 0.25 * phi[r] * phi[c]
        G[r, r] += 1.0
    G[0, 1] -= 0.5 * phi[2]
    G[0, 2] += 0.5 * phi[1]
    G[1, 0] += 0.5 * phi[2]
    G[1, 2] -= 0.5 * phi[0]
    G[2, 0] -= 0.5 * phi[1]
    G[2, 1] += 0.5 * phi[0]
    GRt = np.zeros((3, 3))  # G Rᵀ
    for r in range(3):
        for c in range(3):
            for k in range(3):
                GRt[r, c] += G[r, k] * R[c, k]
    J = np.zeros((3, nv))
    for r in range(3):
        for k in range(3):
            for j in range(nv):
                J[r, j] += GRt[r, k] * (tool.J[k, j] - target.J[k, j])
    relative = tool.omega - target.omega
    omega_b = _tmatvec(R, relative)
    phidot = mv(G, omega_b)
    # Ġ ω_b = ½ Φ̇ × ω_b + ¼ (Φ̇ (Φᵀω_b) + Φ (Φ̇ᵀω_b))
    bias = (
        0.5 * _vector(_cross(phidot, omega_b))
        + (0.25 * _dot(phi, omega_b)) * phidot
        + (0.25 * _dot(phidot, omega_b)) * phi
    )
    bias += mv(GRt, tool.bias - target.bias - _vector(_cross(tool.omega, relative)))
    return phi, J, bias, margin


AXIS_ALIGNMENT = 0
"""Kind code of :class:`~constraints.orientation.AxisAlignment`: the triad's e along the unit
normal of the part's surface at its contact point (m = 2)."""
FIXED_AXIS = 1
"""Kind code of :class:`~constraints.orientation.FixedAxis`: e along the fixed direction d
(m = 2)."""
FIXED_ORIENTATION = 2
"""Kind code of :class:`~constraints.orientation.FixedOrientation`: R on the fixed R_d (m = 3)."""
SURFACE_ORIENTATION = 3
"""Kind code of :class:`~constraints.orientation.SurfaceOrientation`: R on F R_o, F the tangent
frame of the part's surface at its contact point along the reference direction (m = 3)."""


class OrientationParts(NamedTuple):
    """p orientation parts on the rotation of one frame, as compiled code evaluates them (each
    field one entry per part; the entries a kind does not read are zeros)."""

    kinds: np.ndarray
    """The parts' kind codes (p,) int64 (:data:`AXIS_ALIGNMENT`, …)."""
    triads: np.ndarray
    """(c₁, c₂, e) as rows, in the frame's coordinates (p, 3, 3) (the axis kinds)."""
    rotations: np.ndarray
    """R_d (:data:`FIXED_ORIENTATION`) or R_o (:data:`SURFACE_ORIENTATION`) (p, 3, 3)."""
    directions: np.ndarray
    """d (:data:`FIXED_AXIS`) or the reference direction (:data:`SURFACE_ORIENTATION`), unit
    (p, 3)."""
    surface_kinds: np.ndarray
    """The kind of the surface the target is read on (:mod:`constraints.kernels`) (p,) int64."""
    surface_params: np.ndarray
    """Its parameter row (p, 13)."""
    offsets: np.ndarray
    """The contact point in the frame's coordinates (p, 3) [m]."""
    has_offset: np.ndarray
    """False for the frame's origin (p,) bool."""


@njit(cache=True, inline="always")
def orientation_part_terms(
    parts: OrientationParts,
    i: int,
    tool: RotationMotion,
    x: np.ndarray,
    Jx: np.ndarray,
    xdot: np.ndarray,
    x_bias: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ, J_Φ, J̇_Φ v of part i (2 or 3 rows by its kind) from the tool's rotation and the part's
    contact point (x (3,) [m], J_x (3, nv), ẋ (3,) [m/s], J̇_x v (3,) [m/s²]; read by the kinds
    on a surface only): the same kernels as the object API's. NaN rows where the measure or
    its target is undefined (the margins of :func:`axis_alignment_terms`,
    :func:`orientation_terms`, :func:`unit_normal`, :func:`tangent_frame`)."""
    kind = parts.kinds[i]
    nv = tool.J.shape[1]
    zero = np.zeros(3)
    if kind == FIXED_AXIS:
        fixed = DirectionMotion(parts.directions[i], np.zeros((3, nv)), zero, zero)
        phi, J, Jdot_v, _ = axis_alignment_terms(tool, parts.triads[i], fixed)
        return phi, J, Jdot_v
    if kind == FIXED_ORIENTATION:
        held = RotationMotion(parts.rotations[i], np.zeros((3, nv)), zero, zero)
        phi, J, Jdot_v, _ = orientation_terms(tool, held)
        return phi, J, Jdot_v
    surface, row = parts.surface_kinds[i], parts.surface_params[i]
    g = surface_gradient(surface, row, x)
    H = surface_hessian(surface, row, x)
    normal, _ = unit_normal(g, H, zero, Jx, xdot, x_bias)  # ∇³φ = 0 on the compiled surfaces
    if kind == AXIS_ALIGNMENT:
        phi, J, Jdot_v, _ = axis_alignment_terms(tool, parts.triads[i], normal)
        return phi, J, Jdot_v
    frame, _ = tangent_frame(normal, parts.directions[i])
    R = np.zeros((3, 3))
    relative = parts.rotations[i]
    for r in range(3):
        for c in range(3):
            for k in range(3):
                R[r, c] += frame.R[r, k] * relative[k, c]
    phi, J, Jdot_v, _ = orientation_terms(tool, RotationMotion(R, frame.J, frame.omega, frame.bias))
    return phi, J, Jdot_v
