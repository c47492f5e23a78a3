"""Compiled inner-loop kernels (numba): the per-step arithmetic on small arrays, and the records
a law and a plant read (:class:`LawInputs`, :class:`PlantInputs`).

On arrays of a few entries numpy spends most of its time in call overhead; these kernels do the
arithmetic in one compiled call, and the object API (``controller(t, state)``,
``plant.evaluate(...)``) calls the same kernels. The tests compare them with independent numpy
references (``tests/reference_numpy.py``). Compiled code is cached on disk (``cache=True``), so
only the first run after installation pays the compilation.

How the compiled step reaches a law's or a plant's kernel through its record is
:mod:`hybridctl.hooks`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints.kernels import particular_solution
from constraints.linalg import mm, mv, solve_small

__all__ = [
    "LawInputs",
    "ModelTerms",
    "PlantInputs",
    "SensorInputs",
    "constrained_dynamics",
    "fnn_adaptation_rates",
    "fnn_euler_update",
    "fnn_firing",
    "fnn_output",
    "fnn_output_and_rates",
    "independent_coordinate",
    "model_terms",
]


class ModelTerms(NamedTuple):
    """A model's terms at one state, as a compiled law or plant reads them: its arm's dynamics,
    its constraint's geometry and tangent basis, and the constrained point."""

    M: np.ndarray
    """M(q) (nv, nv)."""
    M_inv: np.ndarray
    """M(q)⁻¹ (nv, nv)."""
    bias: np.ndarray
    """C v + G (nv,) [N·m]."""
    phi: np.ndarray
    """Φ(q) (m,): where the model puts the point relative to its surfaces."""
    J: np.ndarray
    """J_Φ(q) (m, nv)."""
    Jdot_v: np.ndarray
    """J̇_Φ v (m,)."""
    L: np.ndarray
    """The tangent basis (nv, k)."""
    dependent: np.ndarray
    """Velocity indices of the dependent coordinates (m,) int64."""
    rank_deficient: bool
    """Whether J_Φ has lost rank (L is then the held basis)."""
    point: np.ndarray
    """The constrained (tool) point x (3,) [m] (zeros for a constraint without a point)."""
    point_jacobian: np.ndarray
    """Its world-aligned Jacobian J_x (3, nv)."""
    point_bias: np.ndarray
    """J̇_x v (3,) [m/s²]."""
    normals: np.ndarray
    """∇φ_i at x, one row per surface (m, 3): the surface acts on the point with
    −Σ λ_i ∇φ_i (zeros for a constraint without surfaces)."""


def model_terms(constraint: Any, q: np.ndarray, v: np.ndarray) -> tuple[ModelTerms, Any]:
    """The :class:`ModelTerms` of ``constraint`` at (q, v), and its null-space information
    (σ_min(J_b), the rank-loss flag), from its object API."""
    terms = constraint.terms(q, v)
    info = constraint.nullspace_info(q, terms.J)
    m, nv = constraint.m, constraint.robot.nv
    has_point = terms.point_jacobian is not None
    return (
        ModelTerms(
            terms.M,
            terms.M_inv,
            terms.bias,
            terms.phi,
            terms.J,
            terms.Jdot_v,
            info.L,
            constraint.tangent.dependent.astype(np.int64),
            bool(info.rank_deficient),
            terms.x if has_point else np.zeros(3),
            terms.point_jacobian if has_point else np.zeros((3, nv)),
            terms.point_bias if has_point else np.zeros(3),
            terms.normals if has_point else np.zeros((m, 3)),
        ),
        info,
    )


class LawInputs(NamedTuple):
    """What a compiled control law reads at one control instant: the measurement, its own model
    evaluated at the measured state, and the reference."""

    t: float
    """Time [s]."""
    q: np.ndarray
    """Measured configuration (nq,)."""
    v: np.ndarray
    """Measured velocity (nv,) [rad/s]."""
    lam: np.ndarray
    """The measured constraint force (m,) [N]: the sampled sensor's reading, or with the ideal
    sensor the force of the previous step."""
    model: ModelTerms
    """The controller's model at the measured state."""
    reference: Any
    """The reference at the instant: a row of :class:`~hybridctl.references.ReferenceTable`
    (q_a,d (k,), q̇_a,d, q̈_a,d, λ_d (m,), the full q_d (nq,) and q̇_d (nv,), and x_d, ẋ_d, ẍ_d
    (3,)), NaN where the reference gives none (x_d unless the law asks for a task-space
    reference, :meth:`hybridctl.controllers.base.Controller.reference_table`)."""


class PlantInputs(NamedTuple):
    """What a compiled plant reads at one state: the terms of its own model and the torque."""

    model: ModelTerms
    """The plant's model at the state."""
    v: np.ndarray
    """Velocity (nv,) [rad/s]."""
    tau0: np.ndarray
    """τ₀ of the command (nv,) [N·m]."""
    T: np.ndarray
    """Force feedback T of the command (nv, m): τ = τ₀ + T λ_meas."""
    lam_measured: np.ndarray
    """λ_meas (m,) [N]; unused where ``ideal``."""
    ideal: bool
    """Ideal sensor: the force feedback sees the λ being solved (the algebraic loop)."""
    friction: np.ndarray
    """f(q̇) (nv,) [N·m]."""
    disturbance: np.ndarray
    """d(t) (nv,) [N·m]."""


class SensorInputs(NamedTuple):
    """What a compiled force sensor reads at step k (:func:`hybridctl.hooks.compiled_sensor`):
    the last step's forces and the state step k starts from."""

    k: int
    """The step."""
    dt: float
    """The simulation step [s]."""
    lam: np.ndarray
    """λ of step k − 1, with its correction's impulse (m,) [N] (zeros at k = 0)."""
    contact_force: np.ndarray
    """The surfaces' force on the tool over step k − 1, world frame (3,) [N] (unused at
    k = 0)."""
    normals: np.ndarray
    """∇φ_i of step k − 1 (m, 3)."""
    views: Any
    """Pinocchio's data of the plant's arm at state k (:class:`robots.robot.PinocchioViews`)."""


@njit(cache=True)
def fnn_firing(x: np.ndarray, c: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FNN rule layer (eqs. 13–14): firing strengths h (n_rules,) and r = (x − c)/b.

    h = softmax(z) with z_k = −Σ_i (x_i − c_ik)²/b_ik ≤ 0, shifted by max z (so h is finite
    however far x is from the centres, as long as the squared distances do not overflow);
    r (n_inputs, n_rules) is the scaled distance the adaptive laws use.
    """
    n_inputs, n_rules = c.shape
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
    return h, r


@njit(cache=True)
def fnn_output(W: np.ndarray, h: np.ndarray) -> np.ndarray:
    """FNN output (eq. 15): y = Wᵀh (n_outputs,), from the firing strengths h (n_rules,)."""
    n_rules, n_outputs = W.shape
    y = np.zeros(n_outputs)
    for k in range(n_rules):
        for j in range(n_outputs):
            y[j] += W[k, j] * h[k]
    return y


@njit(cache=True)
def fnn_adaptation_rates(
    h: np.ndarray,
    r: np.ndarray,
    sigma: np.ndarray,
    W: np.ndarray,
    gamma_w: float,
    gamma_c: float,
    gamma_b: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The FNN's adaptive laws (Ẇ, ċ, ḃ), from (h, r) of :func:`fnn_firing` and σ (n_outputs,).

    With u = Wσ and g_k = h_k (u_k − hᵀu): Ẇ = −γ_w h σᵀ, ċ_ik = −2 γ_c g_k r_ik,
    ḃ_ik = −γ_b g_k r_ik² (:meth:`hybridctl.fnn.FuzzyNeuralNetwork.adaptation_rates` derives
    them).
    """
    n_inputs, n_rules = r.shape
    n_outputs = W.shape[1]
    u = np.zeros(n_rules)
    for k in range(n_rules):
        for j in range(n_outputs):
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
    return W_dot, c_dot, b_dot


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

    The composition of :func:`fnn_firing`, :func:`fnn_output` and :func:`fnn_adaptation_rates`
    (the controller's inner loop; :meth:`hybridctl.fnn.FuzzyNeuralNetwork.output_and_rates` is
    its validated form).
    """
    h, r = fnn_firing(x, c, b)
    y = fnn_output(W, h)
    W_dot, c_dot, b_dot = fnn_adaptation_rates(h, r, sigma, W, gamma_w, gamma_c, gamma_b)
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
def independent_coordinate(q: np.ndarray, index: int, continuous: bool, near: float) -> float:
    """An independent coordinate read out of q: q[index], or for a continuous joint its angle
    atan2(sin, cos) taken on the turn nearest ``near`` (the reference), so that the error
    q_a − q_a,d is the angle difference in (−π, π]."""
    if not continuous:
        return q[index]
    c, s = q[index], q[index + 1]
    cos_near, sin_near = np.cos(near), np.sin(near)
    return near + np.arctan2(s * cos_near - c * sin_near, c * cos_near + s * sin_near)


@njit(cache=True, inline="always")
def constrained_dynamics(
    inputs: PlantInputs,
    tau0: np.ndarray,
    joint_solve: bool,
    reduced: bool,
    baumgarte: tuple[float, float],
    damping: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q̈, λ and the applied τ of the rigid plant (formulas of :mod:`hybridctl.plant.rigid`).

    W = Jᵀ − T when the force feedback T is solved jointly (ideal sensor), else Jᵀ;
    S λ = J M⁻¹ r + γ with r = τ₀ − b − f − d; "kkt": q̈ = M⁻¹(r − Wλ) with Baumgarte
    γ = J̇v + 2αJv + β²Φ (``baumgarte`` = (α, β)); "reduced": q̈ = L q̈_a + p with
    M_L q̈_a = Lᵀ(r − M p − Wλ), p the particular solution (p_b = −J_b⁻¹ J̇v, zero at rank
    loss). ``damping`` regularises S at rank loss.
    """
    M, M_inv, J, T = inputs.model.M, inputs.model.M_inv, inputs.model.J, inputs.T
    rank_deficient = inputs.model.rank_deficient
    bias, friction, disturbance = inputs.model.bias, inputs.friction, inputs.disturbance
    m, nv = J.shape
    rhs = np.empty(nv)
    for i in range(nv):
        rhs[i] = tau0[i] - bias[i] - friction[i] - disturbance[i]
    W = np.empty((nv, m))
    for i in range(nv):
        for j in range(m):
            W[i, j] = J[j, i] - T[i, j] if joint_solve else J[j, i]
    a_free = mv(M_inv, rhs)
    B = mm(M_inv, W)
    gamma = inputs.model.Jdot_v.copy()
    if not reduced:
        alpha, beta = baumgarte
        normal_velocity = mv(J, inputs.v)
        for j in range(m):
            gamma[j] += 2.0 * alpha * normal_velocity[j] + beta * beta * inputs.model.phi[j]
    lam = solve_small(mm(J, B), mv(J, a_free) + gamma, rank_deficient, damping)
    if reduced:
        p = particular_solution(J, -inputs.model.Jdot_v, inputs.model.dependent, rank_deficient)
        L = inputs.model.L
        Lt = L.T.copy()
        force = mv(Lt, rhs - mv(M, p) - mv(W, lam))
        M_L = mm(Lt, mm(M, L))
        a = mv(L, solve_small(M_L, force, False, 0.0)) + p
    else:
        a = a_free - mv(B, lam)
    tau = tau0 + mv(T, lam) if joint_solve else tau0.copy()
    return a, lam, tau
