r"""A reduced-order FNN sliding-mode law for sampled-data control that keeps contact.

The paper's law (:mod:`hybridctl.controllers.fnn_smc`) has no model term and feeds its FNN with
σ alone: through a sensor one sample old and a compliant table it leaves the surface, and its
FNN cannot represent a gravity error that depends on the configuration. This law keeps the
paper's structure (a sliding surface on the reduced coordinates, an FNN that compensates what the
model misses, a switching term) on the controller's nominal model (docs/controllers.md derives
it). With e = q_a − q_a,d, Λ the slope and ω the sliding rate [1/s],

.. math::

    s = \dot e + Λ e, \qquad \ddot q_r = L(\ddot q_{a,d} − Λ \dot e) + p, \qquad
    τ = \hat M\big(\ddot q_r − L z\big) + \hat C \dot q + \hat G + J_Φ^T λ_c,

    z = \hat M_L^{-1} \hat W^T h(ξ) + ω s + η\, \mathrm{sat}(s / φ), \qquad \hat M_L = L^T \hat M L,

with p the particular solution of J_Φ p = −J̇_Φ q̇ (so that q̈_r is on the constraint) and λ_c the
force channel of :mod:`hybridctl.controllers.force_channel`. The correction M̂ L z makes no
constraint force (J_Φ M̂⁻¹ M̂ L z = J_Φ L z = 0) and on the reduced dynamics it is the reduced
torque M̂_L z: the issue's M̂ L M̂_L⁻¹ [Ŵᵀh + K_D s + K_s sat(s/φ)] with K_D = ω M̂_L and
K_s = η M̂_L, so that every reduced coordinate's s decays at the same rate ω on the model.

**The FNN.** Its input is the configuration and velocity of the reduced coordinates,
ξ = (q_a, q̇_a), so that it can learn the reduced torque the model misses (mass, gravity and
friction errors, which depend on the configuration). Its rules are Gaussian, normalised
(h = softmax, :func:`~hybridctl.fnn.fnn_firing`), placed along the reference at a spacing of
δ_q [rad] and δ_v [rad/s] (:func:`place_rules`), with widths b = δ² and fixed centres. The
weights adapt by

.. math:: \dot{\hat W} = γ\, h\, (\hat M_L s)^T − σ_m \hat W, \qquad \|\hat W\|_F ≤ W_{max},

the gradient of V = ½ sᵀ M_L s + ½ tr(W̃ᵀ W̃)/γ' with σ-modification σ_m [1/s] and a projection on
the Frobenius ball; the adaptation is frozen while the tool is out of contact or a joint's torque
is at its effort limit. With Γ = γ M̂_L the learned torque acts on s as an integral of rate γ‖h‖²:
s̈ + ω ṡ + γ‖h‖² s = 0, critically damped for γ‖h‖² = ω²/4; γ is sized so at the rules' mean
overlap ‖h‖² along the reference. Its sampled form at a period T is stable for γ‖h‖²T² < ωT,
which this keeps at (ωT)²/4.

**Sampled data.** ω = Λ is sized to the control period as the task-space laws' bandwidth
(:func:`~hybridctl.controllers.sizing.task_space_bandwidth`: 40 1/s at 1 kHz), so that ωT ≪ 1;
the boundary layer φ = η/ω doubles the rate inside the layer at most (the switching term is a
saturated proportional, it does not chatter at 1 kHz). The force channel's integral is sized on
the contact that is simulated (:mod:`hybridctl.controllers.contact_stability`).

**The branch hold.** The reduced law steers q_a only: the dependent coordinates follow from
Φ = 0. Where J_Φ loses rank (the paper's fold, where two branches of Φ = 0 cross) they no
longer do, and a compliant plant can leave the reference's branch for the other one, on which
the surface exerts no force to bring it back. There the law adds a joint-space PD on the part
of the error across L (:func:`branch_hold`), faded in over σ < ε of J_Φ's conditioning and
absent elsewhere.

``use_fnn=False`` gives the ablation ``smc-sampled``: the same law with Ŵᵀh ≡ 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints import Constraint, tool_point
from constraints.exceptions import InvalidConstraint
from constraints.kernels import (
    independent_coordinate,
    particular_solution,
    smallest_singular_value,
)
from constraints.linalg import MINIMUM_NORM_DAMPING, damped_minimum_norm, mm, mv, solve
from hybridctl.controllers.base import CompiledController
from hybridctl.controllers.call_clock import called_before, no_call, record_call, since_last_call
from hybridctl.controllers.force_channel import (
    ForceChannelGains,
    ForceChannelLaw,
    ForceChannelMemory,
    force_channel_command,
)
from hybridctl.controllers.force_loop import ForceLoopLaw
from hybridctl.controllers.gains import _gain, _validate, as_vector
from hybridctl.controllers.sizing import (
    COMPLIANT_FRACTION,
    RIGID_FRACTION,
    contact_integral_gain,
    normal_mass,
    task_space_bandwidth,
)
from hybridctl.controllers.stability import state_loop_delay
from hybridctl.exceptions import InvalidParameterError
from hybridctl.fnn import fnn_firing
from hybridctl.hooks import compiled_law
from hybridctl.references import Reference
from hybridctl.step_inputs import LawInputs

__all__ = [
    "SampledSMCController",
    "SampledSMCGains",
    "SampledSMCLaw",
    "SampledSMCMemory",
    "place_rules",
    "reference_shift",
    "sampled_smc_command",
    "tangent_directions",
]


@dataclass(frozen=True)
class SampledSMCGains(ForceChannelGains):
    """Gains of the sampled-data reduced-order law (the module docstring). Fields left at None
    are sized for the arm and the run (:meth:`SampledSMCController.prepare_run`).

    Attributes:
        omega: ω = Λ, the sliding rate and the surface's slope [1/s] (None: 0.04 / T_c, at
            most 60).
        switching_gain: η of the switching term [rad/s²] (0.5).
        boundary_layer: φ [rad/s] (None: η / ω).
        gamma: γ of the adaptation [1/s²] (None: ω² / (4 ‖h‖²), ‖h‖² the rules' mean overlap
            Σ h_r² along the reference: the learned torque's loop critically damped there).
        leakage: σ_m of the σ-modification [1/s] (0.02).
        weight_limit: W_max, the bound on ‖Ŵ‖_F [N·m] (None: √(rules) · max(1 N·m, ½‖Lᵀ Ĝ‖)
            at the reference's start).
        rule_spacing: δ_q between rules along the reference [rad] (0.05).
        rule_velocity_spacing: δ_v [rad/s] (0.25).
        max_rules: the most rules placed (64; the spacing grows until they fit).
        rule_horizon: the stretch of the reference the rules are placed along [s] (8; at most
            the reference's own horizon).
        k_p_force: K_P of the force PI [-] (0.25).
        k_i_force: K_I [1/s] (None: a fraction of the discrete bound on the run's contact).
        force_loop_fraction: that fraction [-] (None: 0.5 rigid, 0.3 compliant).
        integral_limit: I_max [N] (None: ½ (|λ_g| + max |λ_d|) + 5 N, λ_g the normal force of
            the model's gravity at the start: the mismatch it must absorb).
        preload, contact_threshold, damping_rate, approach_rate, approach_speed: the force
            channel (:class:`~hybridctl.controllers.force_channel.ForceChannelGains`).
        surface_estimate: ``"contact"`` (default): where the tool touches, the model's Φ at the
            measured state is the surface's offset from the model's, low-passed with
            ``surface_time_constant``, and the reference of the independent coordinates is
            moved so that the tool's tangential position is the reference's on that surface
            (:func:`reference_shift`); ``"model"``: the model's surface is trusted.
        surface_time_constant: τ_Δ of that estimate [s] (0.05).
        branch_conditioning: ε of the branch hold [m/rad] (0.2; 0: none): the conditioning of
            J_Φ below which the law holds the dependent coordinates on the reference's branch
            (:func:`branch_hold`).
        held_servo: s_h, the servo of the angles of the rows held with the tool point's
            surfaces (an orientation's) [-] (1; 0: their torque's force channel alone, the
            ablation): their constrained acceleration in the particular solution is
            J_h a = −γ_h − s_h (ω² Φ_h + 2ω Φ̇_h), so that a pad on a contact that rocks is
            brought back flat at the sliding rate ω (a rigid constraint keeps Φ_h = 0, and the
            servo is idle there).

    Raises:
        InvalidParameterError: a gain of the wrong type, not finite, or out of its range.
    """

    omega: float | None = field(default=None, metadata=_gain("1/s", positive=True, sized=True))
    switching_gain: float = field(default=0.5, metadata=_gain("rad/s²"))
    boundary_layer: float | None = field(
        default=None, metadata=_gain("rad/s", positive=True, sized=True)
    )
    gamma: float | None = field(default=None, metadata=_gain("1/s²", sized=True))
    leakage: float = field(default=0.02, metadata=_gain("1/s"))
    weight_limit: float | None = field(
        default=None, metadata=_gain("N·m", positive=True, sized=True)
    )
    rule_spacing: float = field(default=0.05, metadata=_gain("rad", positive=True))
    rule_velocity_spacing: float = field(default=0.25, metadata=_gain("rad/s", positive=True))
    max_rules: int = field(default=64, metadata=_gain("-", positive=True))
    rule_horizon: float = field(default=8.0, metadata=_gain("s", positive=True))
    k_p_force: float = field(default=0.25, metadata=_gain("-"))
    k_i_force: float | None = field(default=None, metadata=_gain("1/s", sized=True))
    force_loop_fraction: float | None = field(
        default=None, metadata=_gain("-", positive=True, sized=True)
    )
    integral_limit: float | None = field(
        default=None, metadata=_gain("N", positive=True, sized=True)
    )
    surface_estimate: str = field(
        default="contact", metadata=_gain("-", "choice", choices=("contact", "model"))
    )
    surface_time_constant: float = field(default=0.05, metadata=_gain("s", positive=True))
    branch_conditioning: float = field(default=0.2, metadata=_gain("m/rad"))
    held_servo: float = field(default=1.0, metadata=_gain("-"))

    def __post_init__(self) -> None:
        _validate(self)
        if int(self.max_rules) != self.max_rules:
            raise InvalidParameterError(f"max_rules must be a whole number; got {self.max_rules!r}")
        fraction = self.force_loop_fraction
        if fraction is not None and not fraction < 1.0:
            raise InvalidParameterError(
                f"force_loop_fraction must be in (0, 1) (the fraction of the force loop's "
                f"stability bound that K_I·T_c is sized at); got {fraction!r}"
            )

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable gains."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def force_loop_gains(self) -> dict[str, tuple[Any, str]]:
        """The proportional gain that closes the force loop through the measurement (checked by
        :func:`~hybridctl.controllers.stability.gain_checks`; the integral is sized on the
        contact by the law itself)."""
        return {"k_p_force": (self.k_p_force, "proportional")}


class SampledSMCLaw(NamedTuple):
    """The law's record."""

    q_index: np.ndarray
    """Configuration index of each independent coordinate (k,) int64."""
    continuous: np.ndarray
    """Whether each is a continuous joint's angle (k,) bool."""
    v_index: np.ndarray
    """Their velocity indices (k,) int64."""
    omega: float
    """ω = Λ [1/s]."""
    switching_gain: float
    """η [rad/s²]."""
    boundary_layer: float
    """φ [rad/s]."""
    use_fnn: bool
    """Whether Ŵᵀh is added (False: the ablation)."""
    gamma: float
    """γ [1/s²]."""
    leakage: float
    """σ_m [1/s]."""
    weight_limit: float
    """W_max [N·m]."""
    torque_limit: np.ndarray
    """The model's effort limits (nv,) [N·m] (inf: none); the adaptation freezes at them."""
    surface_time_constant: float
    """τ_Δ of the surface-offset estimate [s]; 0: the model's surface is trusted."""
    joint_q_index: np.ndarray
    """Configuration index of every joint's coordinate (nv,) int64 (the branch hold's)."""
    joint_continuous: np.ndarray
    """Whether each joint is continuous (nv,) bool."""
    branch_conditioning: float
    """ε of the branch hold [m/rad] (:func:`branch_hold`); 0: none."""
    force: ForceChannelLaw
    """The force channel."""
    held: np.ndarray
    """The rows of Φ off the tool point's surfaces (an orientation's) (h,) int64."""
    held_servo: float
    """s_h, the share of the servo of those rows' angles [-] (:class:`SampledSMCGains`)."""


class SampledSMCMemory(NamedTuple):
    """The law's state, updated in place."""

    W: np.ndarray
    """Ŵ (rules, k) [N·m]."""
    c: np.ndarray
    """Rule centres (2k, rules) [rad, rad/s] (fixed)."""
    b: np.ndarray
    """Rule widths (2k, rules) [rad², (rad/s)²] (fixed)."""
    W_rate: np.ndarray
    """Ẇ of the last call (rules, k), integrated to the next call."""
    output: np.ndarray
    """−Ŵᵀh of the last call (k,) [N·m]: the reduced torque the FNN adds to Lᵀτ (its term of τ
    is −M̂ L M̂_L⁻¹ Ŵᵀh)."""
    last_call: np.ndarray
    """The time of the last call (1,) [s], NaN before the first
    (:mod:`~hybridctl.controllers.call_clock`)."""
    force: ForceChannelMemory
    """The force channel's."""
    surface_offset: np.ndarray
    """Δ̂ (m,): the model's Φ where the tool touches the real surface."""
    reference_shift: np.ndarray
    """δq_a of the last call (k,) [rad]: the independent coordinates' reference moved onto the
    estimated surface."""

    def reset(self) -> None:
        """Ŵ = 0 and no call yet, in place."""
        self.surface_offset[:] = 0.0
        self.reference_shift[:] = 0.0
        self.W[:] = 0.0
        self.W_rate[:] = 0.0
        self.output[:] = 0.0
        self.last_call[:] = np.nan
        self.force.reset()


@njit(cache=True)
def tangent_directions(normals: np.ndarray) -> np.ndarray:
    """Orthonormal directions (3 − m, 3) perpendicular to the m surface gradients (m, 3) at the
    point (none for m ≥ 3 or a zero gradient). Rows of zeros (the rows of a combined
    constraint that are not the point's surfaces: an orientation) are left out."""
    surface = 0
    for j in range(normals.shape[0]):
        if normals[j, 0] != 0.0 or normals[j, 1] != 0.0 or normals[j, 2] != 0.0:
            surface += 1
    if 0 < surface < normals.shape[0]:
        kept = np.empty((surface, 3))
        r = 0
        for j in range(normals.shape[0]):
            if normals[j, 0] != 0.0 or normals[j, 1] != 0.0 or normals[j, 2] != 0.0:
                for i in range(3):
                    kept[r, i] = normals[j, i]
                r += 1
        normals = kept
    m = normals.shape[0]
    if m >= 3:
        return np.zeros((0, 3))
    n = normals[0] / max(np.linalg.norm(normals[0]), 1e-300)
    if m == 2:
        t = np.cross(n, normals[1])
        size = np.linalg.norm(t)
        return (t / size).reshape(1, 3) if size > 0.0 else np.zeros((0, 3))
    if np.linalg.norm(normals[0]) == 0.0:
        return np.zeros((0, 3))
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = a - (a @ n) * n
    t1 /= np.linalg.norm(t1)
    out = np.empty((2, 3))
    out[0] = t1
    out[1] = np.cross(n, t1)
    return out


@njit(cache=True)
def reference_shift(
    offset: np.ndarray,
    J: np.ndarray,
    L: np.ndarray,
    point_jacobian: np.ndarray,
    normals: np.ndarray,
    dependent: np.ndarray,
    rank_deficient: bool,
) -> np.ndarray:
    r"""δq_a (k,) [rad] that moves the reference onto the surface Φ = Δ̂ without moving the
    tool along it, to first order.

    A configuration change δq = L δq_a + p with J_Φ p = Δ̂ (p_a = 0,
    :func:`~constraints.kernels.particular_solution`) reaches Φ = Δ̂; its tangential tool motion
    is T J_x δq (T the tangent directions, :func:`tangent_directions`). The minimum-norm δq_a
    with T J_x L δq_a = −T J_x p keeps the tool's tangential position. Zero at rank loss or
    without a tool point.
    """
    k = L.shape[1]
    tangents = tangent_directions(normals)
    if rank_deficient or tangents.shape[0] == 0:
        return np.zeros(k)
    p = particular_solution(J, offset, dependent, rank_deficient)
    TJ = mm(tangents, point_jacobian)
    return damped_minimum_norm(mm(TJ, L), -mv(TJ, p), MINIMUM_NORM_DAMPING)


@njit(cache=True)
def branch_hold(law: SampledSMCLaw, inputs: LawInputs) -> np.ndarray:
    r"""The acceleration (nv,) [rad/s²] that holds the dependent coordinates on the reference's
    branch where J_Φ nears a rank loss (the module docstring's branch hold):

    .. math:: −w\,(I − P_L)(2ω \dot e_q + ω^2 e_q), \qquad P_L = L (L^T L)^{-1} L^T, \qquad
        w = \big(1 − \min(1, σ^2/ε^2)\big)^2,

    with e_q = q ⊖ q_d the joint-space error to the reference's full configuration and σ² the
    smallest eigenvalue of J_Φ J_Φᵀ: w = 1 at the rank loss, 0 for σ ≥ ε, so that away from it
    the law is the reduced one alone (where the error across L is the normal's, the force
    channel's). Zero where ε = 0 or the reference gives no full configuration."""
    nv = inputs.v.shape[0]
    epsilon = law.branch_conditioning
    if epsilon == 0.0 or not np.isfinite(inputs.reference.q).all():
        return np.zeros(nv)
    J = inputs.model.J
    smallest = smallest_singular_value(J) if J.shape[0] <= J.shape[1] else 0.0
    conditioning = smallest * smallest  # λ_min(J_Φ J_Φᵀ)
    weight = (1.0 - min(1.0, conditioning / (epsilon * epsilon))) ** 2
    if weight == 0.0:
        return np.zeros(nv)
    e = np.empty(nv)
    for j in range(nv):
        index, continuous = law.joint_q_index[j], law.joint_continuous[j]
        desired = inputs.reference.q[index]
        if continuous:
            desired = math.atan2(inputs.reference.q[index + 1], inputs.reference.q[index])
        e[j] = independent_coordinate(inputs.q, index, continuous, desired) - desired
    drive = law.omega * law.omega * e + 2.0 * law.omega * (inputs.v - inputs.reference.v)
    L = inputs.model.L
    off_tangent = drive - mv(L, solve(mm(L.T.copy(), L), mv(L.T.copy(), drive)))
    return -weight * off_tangent


@compiled_law(SampledSMCLaw)
@njit(cache=True, inline="always")
def sampled_smc_command(
    law: SampledSMCLaw, memory: SampledSMCMemory, inputs: LawInputs
) -> tuple[np.ndarray, np.ndarray, bool]:
    """τ₀ (nv,) of the module docstring, T = 0 (nv, m), and whether τ₀ and Ŵ are finite.

    Ŵ is first advanced over the time since the last call with that call's rate, and projected
    on ‖Ŵ‖_F ≤ W_max; the new rate is stored for the next call."""
    q, v, L, M, J = inputs.q, inputs.v, inputs.model.L, inputs.model.M, inputs.model.J
    k = law.q_index.shape[0]
    nv = v.shape[0]
    t = inputs.t
    h_step = since_last_call(memory.last_call, t)
    W = memory.W
    if law.use_fnn and h_step > 0.0:
        norm = 0.0
        for r in range(W.shape[0]):
            for i in range(k):
                W[r, i] += h_step * memory.W_rate[r, i]
                norm += W[r, i] * W[r, i]
        norm = math.sqrt(norm)
        if norm > law.weight_limit:
            W *= law.weight_limit / norm
    shift = memory.reference_shift
    if law.surface_time_constant > 0.0:
        offset = memory.surface_offset
        if not called_before(memory.last_call):
            for j in range(offset.shape[0]):
                offset[j] = inputs.model.phi[j]
        elif memory.force.contact[0] > 0.0 and h_step > 0.0:
            beta = h_step / (law.surface_time_constant + h_step)
            for j in range(offset.shape[0]):
                offset[j] += beta * (inputs.model.phi[j] - offset[j])
        shift = reference_shift(
            offset, J, L, inputs.model.point_jacobian, inputs.model.normals, inputs.model.dependent,
            inputs.model.rank_deficient,
        )  # fmt: skip
        for i in range(k):
            memory.reference_shift[i] = shift[i]
    xi = np.empty(2 * k)
    s = np.empty(k)
    a_a = np.empty(k)
    for i in range(k):
        q_a_desired = inputs.reference.q_a[i] + shift[i]
        q_a = independent_coordinate(q, law.q_index[i], law.continuous[i], q_a_desired)
        e = q_a - q_a_desired
        e_dot = v[law.v_index[i]] - inputs.reference.v_a[i]
        s[i] = e_dot + law.omega * e
        a_a[i] = inputs.reference.a_a[i] - law.omega * e_dot
        xi[i] = q_a
        xi[k + i] = v[law.v_index[i]]
    constrained = -inputs.model.Jdot_v
    if law.held.shape[0] > 0:  # the held rows' angles servoed (SampledSMCGains.held_servo)
        constrained = constrained.copy()
        for row in law.held:
            rate = J[row] @ v + inputs.model.phi_t[row]
            constrained[row] -= (
                law.held_servo * law.omega * (law.omega * inputs.model.phi[row] + 2.0 * rate)
            )
    a_r = (
        mv(L, a_a)
        + particular_solution(J, constrained, inputs.model.dependent, inputs.model.rank_deficient)
        + branch_hold(law, inputs)
    )
    Lt = L.T.copy()
    M_L = mm(Lt, mm(M, L))
    y = np.zeros(k)
    h = np.zeros(W.shape[0])
    if law.use_fnn:
        h, _ = fnn_firing(xi, memory.c, memory.b)
        for r in range(W.shape[0]):
            for i in range(k):
                y[i] += W[r, i] * h[r]
    z = solve(M_L, y)
    for i in range(k):
        z[i] += law.omega * s[i] + law.switching_gain * min(
            1.0, max(-1.0, s[i] / law.boundary_layer)
        )
    tau = mv(M, a_r - mv(L, z)) + inputs.model.bias
    lam_c = force_channel_command(
        law.force, memory.force, inputs.lam, inputs.reference.lam, J, M, v, inputs.model.phi_t, t
    )
    for i in range(nv):
        for j in range(J.shape[0]):
            tau[i] += J[j, i] * lam_c[j]
    saturated = False
    for i in range(nv):
        if abs(tau[i]) >= law.torque_limit[i]:
            saturated = True
    learning = law.use_fnn and memory.force.contact[0] > 0.0 and not saturated
    Ms = mv(M_L, s)
    for r in range(W.shape[0]):
        for i in range(k):
            memory.W_rate[r, i] = (
                law.gamma * h[r] * Ms[i] - law.leakage * W[r, i] if learning else 0.0
            )
    for i in range(k):
        memory.output[i] = -y[i]
    record_call(memory.last_call, t)
    finite = bool(np.isfinite(tau).all()) and bool(np.isfinite(W).all())
    return tau, np.zeros((nv, J.shape[0])), finite


def _held_rows(constraint: Constraint) -> np.ndarray:
    """The rows of ``constraint`` off its tool point's surfaces (int64): an orientation's held
    with them; none for a constraint of surfaces alone or without a tool point."""
    try:
        _, held = tool_point(constraint)
    except InvalidConstraint:
        return np.zeros(0, dtype=np.int64)
    return held.astype(np.int64)


def place_rules(
    configurations: np.ndarray,
    velocities: np.ndarray,
    spacing: float,
    velocity_spacing: float,
    max_rules: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Rule centres c (2k, R) and widths b (2k, R) along a reference's samples.

    Walking along the samples (q_a (N, k), q̇_a (N, k)), a sample becomes a new centre where its
    scaled distance Σ((q − c_q)/δ_q)² + ((q̇ − c_v)/δ_v)² to every centre so far exceeds 1; the
    widths are δ_q² and δ_v². Where more than ``max_rules`` centres would be needed, the spacings
    grow by 25 % until they fit (so a periodic reference revisits its rules, and a long one is
    covered more coarsely).

    Raises:
        InvalidParameterError: no samples, or samples that are not finite.
    """
    samples = np.hstack([configurations, velocities]).astype(float)
    if samples.shape[0] == 0 or not np.isfinite(samples).all():
        raise InvalidParameterError(
            "the FNN's rules are placed along the reference: it gave no finite samples"
        )
    k = configurations.shape[1]
    while True:
        scale = np.concatenate([np.full(k, spacing), np.full(k, velocity_spacing)])
        scaled = samples / scale
        centres = [scaled[0]]
        for sample in scaled[1:]:
            if np.min(np.sum((np.asarray(centres) - sample) ** 2, axis=1)) > 1.0:
                centres.append(sample)
                if len(centres) > max_rules:
                    break
        if len(centres) <= max_rules:
            break
        spacing, velocity_spacing = 1.25 * spacing, 1.25 * velocity_spacing
    c = (np.asarray(centres) * scale).T.copy()
    b = np.repeat((scale**2)[:, None], c.shape[1], axis=1)
    return c, b


class SampledSMCController(CompiledController):
    """The reduced-order FNN sliding-mode law for sampled data (the module docstring).

    Args:
        constraint: the controller's model of the constraint.
        reference: desired independent coordinates (with full configurations where the
            constraint has a point) and force.
        gains: :class:`SampledSMCGains` (the defaults when None).
        use_fnn: False gives the ablation (``smc-sampled``).
        name: the name results use (``fnn-smc-sampled`` or ``smc-sampled`` by default).

    Raises:
        InvalidParameterError: gains of another type.
    """

    closes_force_loop = True

    def __init__(
        self,
        constraint: Constraint,
        reference: Reference,
        gains: SampledSMCGains | None = None,
        *,
        use_fnn: bool = True,
        name: str | None = None,
    ) -> None:
        given = SampledSMCGains() if gains is None else gains
        if not isinstance(given, SampledSMCGains):
            raise InvalidParameterError(
                f"the sampled-data law takes SampledSMCGains; got {type(given).__name__}"
            )
        self.name = name or ("fnn-smc-sampled" if use_fnn else "smc-sampled")
        self.constraint = constraint
        self.reference = reference
        self.use_fnn = bool(use_fnn)
        self._given_gains = given
        robot = constraint.robot
        horizon = min(float(given.rule_horizon), float(getattr(reference, "horizon", np.inf)))
        table = reference.sample(np.arange(0.0, horizon, 5e-3), robot.nq, robot.nv)
        c, b = place_rules(
            table.q_a,
            table.v_a,
            given.rule_spacing,
            given.rule_velocity_spacing,
            int(given.max_rules),
        )
        xi = np.hstack([table.q_a, table.v_a])
        self._overlap = float(np.mean([np.sum(fnn_firing(x, c, b)[0] ** 2) for x in xi]))
        k = constraint.n_independent
        self._memory = SampledSMCMemory(
            np.zeros((c.shape[1], k)),
            c,
            b,
            np.zeros((c.shape[1], k)),
            np.zeros(k),
            no_call(),
            ForceChannelMemory.zeros(constraint.m),
            np.zeros(constraint.m),
            np.zeros(k),
        )
        self._start = self._start_terms(table)
        self.prepare_run(dt=1e-3, control_period=1, sensor=None)

    def _start_terms(self, table: Any) -> dict[str, float]:
        """The model at the reference's start: the normal's effective mass [kg]
        (:func:`~hybridctl.controllers.sizing.normal_mass`), the normal force of gravity |λ_g|
        [N] and ‖Lᵀ Ĝ‖ [N·m], and max |λ_d| over the rule horizon."""
        constraint, robot = self.constraint, self.constraint.robot
        q0 = table.q[0] if np.isfinite(table.q[0]).all() else constraint.project(robot.neutral())
        M = robot.mass_matrix(q0)
        G = robot.gravity_torques(q0)
        J = constraint.jacobian(q0)
        L = constraint.nullspace_info(q0, J).L
        mobility = J @ np.linalg.solve(M, J.T)
        lam_gravity = np.linalg.solve(mobility, J @ np.linalg.solve(M, G))
        return {
            "mass": normal_mass(constraint, self.reference),
            "gravity_force": float(np.abs(lam_gravity).max()),
            "reduced_gravity": float(np.linalg.norm(L.T @ G)),
            "max_force": float(np.abs(table.lam).max(initial=0.0)),
        }

    @property
    def rules(self) -> int:
        """The number of the FNN's rules."""
        return int(self._memory.c.shape[1])

    @property
    def memory(self) -> SampledSMCMemory:
        """The law's state (Ŵ, the rules, the force channel's)."""
        return self._memory

    def prepare_run(
        self,
        *,
        dt: float,
        control_period: int,
        sensor: Any,
        timing: Any = None,
        contact: Any = None,
    ) -> None:
        """Size the gains left at None for this run (the fields' docstrings): ω to T_c, K_I on
        the simulated contact's discrete loop at the run's delay, the contact threshold to the
        sensor's noise, the push sign from the contact (two-sided where it is None)."""
        given, start = self._given_gains, self._start
        period = float(dt) * int(control_period)
        delay, alpha = state_loop_delay(sensor, dt, timing) if sensor is not None else (1, 1.0)
        m = self.constraint.m
        omega = given.omega if given.omega is not None else task_space_bandwidth(period)
        stiffness = math.inf if contact is None else float(contact.stiffness)
        fraction = given.force_loop_fraction
        if fraction is None:
            fraction = RIGID_FRACTION if math.isinf(stiffness) else COMPLIANT_FRACTION
        sized_k_i, bound = contact_integral_gain(
            contact,
            start["mass"],
            float(given.k_p_force),
            period,
            delay,
            alpha=alpha,
            normal_damping=start["mass"] * given.damping_rate,
            fraction=fraction,
        )
        k_i = given.k_i_force if given.k_i_force is not None else sized_k_i
        loop = ForceLoopLaw(
            as_vector(given.k_p_force, m, "k_p_force", "-"),
            as_vector(k_i, m, "k_i_force", "1/s"),
            0.0,
            float(
                0.5 * (start["gravity_force"] + start["max_force"]) + 5.0
                if given.integral_limit is None
                else given.integral_limit
            ),
        )
        channel, channel_sized = given.channel(loop, contact, sensor, m, start["mass"])
        rules = self.rules
        sized = {
            "omega": omega,
            "boundary_layer": given.switching_gain / omega
            if given.boundary_layer is None
            else given.boundary_layer,
            "gamma": omega * omega / (4.0 * self._overlap) if given.gamma is None else given.gamma,
            "weight_limit": math.sqrt(rules) * max(1.0, 0.5 * start["reduced_gravity"])
            if given.weight_limit is None
            else given.weight_limit,
            "k_i_force": k_i,
            "force_loop_fraction": fraction,
            "integral_limit": loop.integral_limit,
            **channel_sized,
        }
        self.gains = replace(given, **sized)
        self._sized_for = {
            "control_period_s": period,
            "loop_delay": delay,
            "alpha": alpha,
            "contact": None if contact is None else contact.describe(),
            "effective_mass_kg": start["mass"],
            "k_i_bound_per_period": bound,
            "rules": rules,
            "rule_overlap": self._overlap,
            "sized": [name for name in sized if getattr(given, name) is None],
        }
        g = self.gains
        q_index, continuous = self.constraint.independent_layout
        robot = self.constraint.robot
        joint_q_index, joint_continuous = robot.coordinate_layout(np.arange(robot.nv))
        self._law = SampledSMCLaw(
            q_index,
            continuous,
            self.constraint.independent_indices.astype(np.int64),
            float(g.omega),
            float(g.switching_gain),
            float(g.boundary_layer),
            self.use_fnn,
            float(g.gamma),
            float(g.leakage),
            float(g.weight_limit),
            self.constraint.robot.effort_limits,
            float(g.surface_time_constant) if g.surface_estimate == "contact" else 0.0,
            joint_q_index,
            joint_continuous,
            float(g.branch_conditioning),
            channel,
            _held_rows(self.constraint),
            float(g.held_servo),
        )

    def reset(self) -> None:
        self._memory.reset()

    def law_record(self) -> SampledSMCLaw:
        return self._law

    def law_memory(self) -> SampledSMCMemory:
        return self._memory

    def learned_output(self) -> np.ndarray:
        """−Ŵᵀh of the last call (k,) [N·m], the reduced torque the FNN added to Lᵀτ (empty
        for the ablation)."""
        return self._memory.output.copy() if self.use_fnn else np.zeros(0)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "gains": self.gains.as_dict(),
            "use_fnn": self.use_fnn,
            "model": "nominal",
            "sized_for": self._sized_for,
            "reference": self.reference.describe(),
        }
