"""Compiled inner-loop kernels (numba): the per-step arithmetic on small arrays.

On arrays of a few entries numpy spends most of its time in call overhead; these kernels do the
same arithmetic in one compiled call. Each has a readable numpy counterpart that the tests
compare it with (:mod:`hybridctl.fnn`). Compiled code is cached on disk (``cache=True``), so only
the first run after installation pays the compilation (a few seconds).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "constrained_dynamics",
    "fnn_euler_update",
    "fnn_output_and_rates",
    "fnn_smc_rigid_step",
    "sliding_mode_torque",
]


@njit(cache=True)
def fnn_output_and_rates(
    x: np.ndarray,
    sigma: np.ndarray,
    W: np.ndarray,
    c: np.ndarray,
    b: np.ndarray,
    gamma_w: float,
    gamma_c: float,
    gamma_b: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """FNN output y = Wᵀh(x) and the adaptive-law rates (Ẇ, ċ, ḃ) in one pass.

    Same formulas as :meth:`hybridctl.fnn.FuzzyNeuralNetwork.output` and
    :meth:`~hybridctl.fnn.FuzzyNeuralNetwork.adaptation_rates` (shifted softmax for h).
    """
    n_inputs, n_rules = c.shape
    n_outputs = W.shape[1]
    z = np.empty(n_rules)
    r = np.empty((n_inputs, n_rules))
    for k in range(n_rules):
        acc = 0.0
        for i in range(n_inputs):
            d = x[i] - c[i, k]
            ratio = d / b[i, k]
            r[i, k] = ratio
            acc -= d * ratio
        z[k] = acc
    z_max = z.max()
    h = np.exp(z - z_max)
    h /= h.sum()
    y = np.zeros(n_outputs)
    u = np.zeros(n_rules)
    for k in range(n_rules):
        for j in range(n_outputs):
            y[j] += W[k, j] * h[k]
            u[k] += W[k, j] * sigma[j]
    hu = 0.0
    for k in range(n_rules):
        hu += h[k] * u[k]
    W_dot = np.empty((n_rules, n_outputs))
    c_dot = np.empty((n_inputs, n_rules))
    b_dot = np.empty((n_inputs, n_rules))
    for k in range(n_rules):
        g = h[k] * (u[k] - hu)
        for j in range(n_outputs):
            W_dot[k, j] = -gamma_w * h[k] * sigma[j]
        for i in range(n_inputs):
            c_dot[i, k] = -2.0 * gamma_c * g * r[i, k]
            b_dot[i, k] = -gamma_b * g * r[i, k] * r[i, k]
    return y, W_dot, c_dot, b_dot


@njit(cache=True)
def fnn_euler_update(
    W: np.ndarray,
    c: np.ndarray,
    b: np.ndarray,
    W_dot: np.ndarray,
    c_dot: np.ndarray,
    b_dot: np.ndarray,
    dt: float,
    min_width: float,
) -> bool:
    """In place: W += dt Ẇ, c += dt ċ, b = max(b + dt ḃ, min_width). Returns False on non-finite."""
    finite = True
    for k in range(W.shape[0]):
        for j in range(W.shape[1]):
            W[k, j] += dt * W_dot[k, j]
            finite &= np.isfinite(W[k, j])
    for i in range(c.shape[0]):
        for k in range(c.shape[1]):
            c[i, k] += dt * c_dot[i, k]
            b[i, k] = max(b[i, k] + dt * b_dot[i, k], min_width)
            finite &= np.isfinite(c[i, k]) and np.isfinite(b[i, k])
    return finite


@njit(cache=True)
def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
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
def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B by loops (small matrices, see :func:`_mv`)."""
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
def _solve_small(S: np.ndarray, r: np.ndarray, damped: bool, damping: float) -> np.ndarray:
    """S x = r for a small square S; damped least squares (SᵀS + μ²I) x = Sᵀ r when asked."""
    if S.shape[0] == 1:
        s = S[0, 0]
        out = np.empty(1)
        out[0] = r[0] * s / (s * s + damping * damping) if damped else r[0] / s
        return out
    if damped:
        St = S.T.copy()
        return np.linalg.solve(St @ S + damping * damping * np.eye(S.shape[0]), St @ r)
    return np.linalg.solve(S, r)


@njit(cache=True)
def constrained_dynamics(
    M: np.ndarray,
    M_inv: np.ndarray,
    bias: np.ndarray,
    J: np.ndarray,
    Jdot_v: np.ndarray,
    phi: np.ndarray,
    v: np.ndarray,
    tau0: np.ndarray,
    T: np.ndarray,
    joint_solve: bool,
    friction: np.ndarray,
    disturbance: np.ndarray,
    L: np.ndarray,
    dependent: np.ndarray,
    reduced: bool,
    rank_deficient: bool,
    alpha: float,
    beta: float,
    damping: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q̈, λ and the applied τ of the rigid plant (formulas of :mod:`hybridctl.plant.rigid`).

    W = Jᵀ − T when the force feedback T is solved jointly (ideal sensor), else Jᵀ;
    S λ = J M⁻¹ r + γ with r = τ₀ − b − f − d; "kkt": q̈ = M⁻¹(r − Wλ) with Baumgarte
    γ = J̇v + 2αJv + β²Φ; "reduced": q̈ = L q̈_a + p with M_L q̈_a = Lᵀ(r − M p − Wλ),
    p the particular solution (p_b = −J_b⁻¹ J̇v, zero at rank loss).
    """
    rhs = tau0 - bias - friction - disturbance
    W = J.T - T if joint_solve else J.T.copy()
    a_free = _mv(M_inv, rhs)
    B = _mm(M_inv, W)
    gamma = Jdot_v.copy()
    if not reduced:
        gamma += 2.0 * alpha * _mv(J, v) + beta * beta * phi
    lam = _solve_small(_mm(J, B), _mv(J, a_free) + gamma, rank_deficient, damping)
    if reduced:
        p = np.zeros(M.shape[0])
        if not rank_deficient:
            Jb = np.empty((J.shape[0], dependent.shape[0]))
            for column in range(dependent.shape[0]):
                Jb[:, column] = J[:, dependent[column]]
            p_b = _solve_small(Jb, -Jdot_v, False, 0.0)
            for column in range(dependent.shape[0]):
                p[dependent[column]] = p_b[column]
        Lt = L.T.copy()
        force = _mv(Lt, rhs - _mv(M, p) - _mv(W, lam))
        M_L = _mm(Lt, _mm(M, L))
        a = _mv(L, _solve_small(M_L, force, False, 0.0)) + p
    else:
        a = a_free - _mv(B, lam)
    tau = tau0 + _mv(T, lam) if joint_solve else tau0.copy()
    return a, lam, tau


@njit(cache=True)
def sliding_mode_torque(
    q_a: np.ndarray,
    v_a: np.ndarray,
    q_a_desired: np.ndarray,
    v_a_desired: np.ndarray,
    L: np.ndarray,
    J: np.ndarray,
    lam_desired: np.ndarray,
    k1: np.ndarray,
    k_d: np.ndarray,
    k_r: np.ndarray,
    A: np.ndarray,
    boundary_layer: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sliding-mode part of eq. (19) (formulas of :mod:`hybridctl.controllers.fnn_smc`).

    Returns τ_smc = −k_d σ − k_r sw(σ) + J_Φᵀ (1 + A_λ) λ_d, the joint-space sliding variable
    σ = L (ė + k1 e), and the force feedback T = −J_Φᵀ A_λ; sw = sign for boundary_layer = 0,
    else sat(σ / boundary_layer).
    """
    s = (v_a - v_a_desired) + k1 * (q_a - q_a_desired)
    sigma = _mv(L, s)
    nv = sigma.shape[0]
    tau = np.empty(nv)
    feedforward = (1.0 + A) * lam_desired
    for i in range(nv):
        if boundary_layer > 0.0:
            switching = min(1.0, max(-1.0, sigma[i] / boundary_layer))
        else:
            switching = np.sign(sigma[i])
        tau[i] = -k_d[i] * sigma[i] - k_r[i] * switching
        for j in range(J.shape[0]):
            tau[i] += J[j, i] * feedforward[j]
    T = np.empty((nv, J.shape[0]))
    for i in range(nv):
        for j in range(J.shape[0]):
            T[i, j] = -J[j, i] * A[j]
    return tau, sigma, T


@njit(cache=True)
def fnn_smc_rigid_step(
    k: int,
    q: np.ndarray,
    v: np.ndarray,
    q_indices: np.ndarray,
    v_indices: np.ndarray,
    M: np.ndarray,
    M_inv: np.ndarray,
    bias: np.ndarray,
    J: np.ndarray,
    Jdot_v: np.ndarray,
    phi: np.ndarray,
    L: np.ndarray,
    dependent: np.ndarray,
    rank_deficient: bool,
    q_a_desired: np.ndarray,
    v_a_desired: np.ndarray,
    lam_desired: np.ndarray,
    k1: np.ndarray,
    k_d: np.ndarray,
    k_r: np.ndarray,
    A: np.ndarray,
    boundary_layer: float,
    use_fnn: bool,
    W: np.ndarray,
    c: np.ndarray,
    b: np.ndarray,
    gammas: np.ndarray,
    W_rate: np.ndarray,
    c_rate: np.ndarray,
    b_rate: np.ndarray,
    elapsed: float,
    friction_viscous: np.ndarray,
    friction_coulomb: np.ndarray,
    friction_inverse_smoothing: float,
    disturbance: np.ndarray,
    plant_flags: np.ndarray,
    dt: float,
    logs: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """One closed-loop step of the FNN sliding-mode law on the rigid plant, ideal force sensor.

    The composition of :func:`fnn_euler_update` (the adaptive state over the elapsed time, with
    the rates of the previous call), :func:`sliding_mode_torque`, :func:`fnn_output_and_rates`
    (the new rates go into W_rate, c_rate, b_rate), the friction of
    :class:`~hybridctl.plant.friction.JointFriction` and :func:`constrained_dynamics`, followed by
    the semi-implicit Euler velocity update: exactly what the controller and plant objects do
    step by step (``tests/test_simulation.py`` compares the two).

    ``gammas`` = (γ_w, γ_c, γ_b, min_width); ``plant_flags`` = (reduced, α, β, damping). Row k
    of the logs (q, v, τ, λ, friction, disturbance, Φ) is written here.

    Returns:
        v⁺ = v + dt q̈, λ, ‖v⁺‖², and whether the FNN update stayed finite.
    """
    q_a = np.empty(q_indices.shape[0])
    v_a = np.empty(v_indices.shape[0])
    for i in range(q_indices.shape[0]):
        q_a[i] = q[q_indices[i]]
        v_a[i] = v[v_indices[i]]
    finite = True
    if use_fnn and elapsed > 0.0:
        finite = fnn_euler_update(W, c, b, W_rate, c_rate, b_rate, elapsed, gammas[3])
    tau0, sigma, T = sliding_mode_torque(
        q_a, v_a, q_a_desired, v_a_desired, L, J, lam_desired, k1, k_d, k_r, A, boundary_layer
    )
    if use_fnn:
        y, W_dot, c_dot, b_dot = fnn_output_and_rates(
            sigma, sigma, W, c, b, gammas[0], gammas[1], gammas[2]
        )
        tau0 = tau0 + y
        W_rate[:, :] = W_dot
        c_rate[:, :] = c_dot
        b_rate[:, :] = b_dot
    friction = friction_viscous * v + friction_coulomb * np.tanh(v * friction_inverse_smoothing)
    a, lam, tau = constrained_dynamics(
        M,
        M_inv,
        bias,
        J,
        Jdot_v,
        phi,
        v,
        tau0,
        T,
        True,
        friction,
        disturbance,
        L,
        dependent,
        plant_flags[0] > 0.5,
        rank_deficient,
        plant_flags[1],
        plant_flags[2],
        plant_flags[3],
    )
    log_q, log_v, log_tau, log_lam, log_friction, log_disturbance, log_phi = logs
    log_q[k] = q
    log_v[k] = v
    log_tau[k] = tau
    log_lam[k] = lam
    log_friction[k] = friction
    log_disturbance[k] = disturbance
    log_phi[k] = phi
    v_next = v + dt * a
    return v_next, lam, v_next @ v_next, finite
