r"""The force channel of a law that closes its force loop through the measurement and keeps contact.

What a law asks of the constraint force, λ_c (m,) [N] in eq. (1)'s sign (the surface acts on the
tool with −λ∇φ; the law's torque carries J_Φᵀ λ_c). It is built on the filtered PI loop of
:mod:`hybridctl.controllers.force_loop` and adds what a one-sided contact needs:

- **Pre-load.** On a one-sided contact the push is λ of sign s_p = −s (s the tool's side,
  :mod:`hybridctl.world.sign`); the reference is clipped so that it never asks for less push
  than the pre-load P [N]: λ_ref = s_p max(s_p λ_d, P).
- **Contact, read from the measurement.** The tool is taken to touch while the measured push
  s_p λ_meas exceeds the threshold ε [N] (above the sensor's noise); a two-sided contact
  (s_p = 0) always touches.
- **In contact**, with e = λ_meas − λ_ref, u = K_P e_f + I (the PI of
  :func:`~hybridctl.controllers.force_loop.force_loop_update`, the integral clamped to ±I_max)
  and φ̇ = J_Φ v the normal velocity,

  .. math:: λ_c = λ_{ref} − u − m_n k_{d,n} \dot φ, \qquad m_n = (J_Φ \hat M^{-1} J_Φ^T)^{-1},

  the last term an active normal damping D_n = m_n k_d,n [N·s/m] (rate k_d,n [1/s]).
- **Out of contact** the measurement carries nothing: the force error stops driving the
  integral (conditional integration), and the law adds a servo of the normal velocity to an
  approach at v_a [m/s] toward the surface, e_v = φ̇ − s_p v_a:

  .. math::

      λ_c = λ_{ref} − u − m_n k_n e_v, \qquad \dot I = m_n \tfrac{k_n^2}{4} e_v ,

  which, with the inverse dynamics that cancels the arm's own normal acceleration, gives
  ë_v + k_n ė_v + (k_n²/4) e_v = 0 under a constant normal disturbance: a critically damped
  approach however large the normal force the model misses (a gravity error that lifts the tool
  is what makes it leave). The integral is the one state that estimates that missing force in
  both phases: the approach starts from the value contact left and hands its value back at
  re-entry, so λ_c is continuous (bumpless).

A law whose force loop moves a position reference instead (``parallel-cs``, ``impedance``) takes
the pre-load and the contact test (:func:`contact_reference`), and out of contact moves its
reference toward the surface at v_a (:func:`position_force_correction`) rather than integrating
a force error the measurement cannot see.

For a law whose inverse dynamics makes the plant's λ equal λ_c on the nominal model (the
reduced-order law of :mod:`hybridctl.controllers.fnn_smc_sampled`), λ_ref is also the model's
feed-forward: the gravity share of the normal force is in the model term, not in the integral.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints.linalg import mm, mv, solve
from hybridctl.controllers.call_clock import called_before, since_last_call
from hybridctl.controllers.force_loop import ForceLoopLaw, ForceLoopMemory, force_loop_update
from hybridctl.controllers.gains import _gain

__all__ = [
    "ForceChannelGains",
    "ForceChannelLaw",
    "ForceChannelMemory",
    "contact_reference",
    "force_channel_command",
    "position_force_correction",
]


class ForceChannelLaw(NamedTuple):
    """The force channel's settings, as compiled code reads them."""

    loop: ForceLoopLaw
    """The PI on the measured force."""
    push_sign: np.ndarray
    """s_p per constraint (m,): the sign of λ that is a push where the contact is one-sided
    (±1), 0 where it is two-sided."""
    preload: float
    """P, the smallest push asked for on a one-sided contact [N]."""
    threshold: float
    """ε, the measured push above which the tool touches [N]."""
    damping_rate: float
    """k_d,n of the active normal damping in contact [1/s] (D_n = m_n k_d,n)."""
    approach_rate: float
    """k_n of the approach servo out of contact [1/s]."""
    approach_speed: float
    """v_a, the approach speed toward the surface out of contact [m/s]."""
    mobility_floor: float
    """The least mean eigenvalue (trace/m) W = J_Φ M̂⁻¹ J_Φᵀ is given [1/kg] (0: none):
    1/(10 m_n), so that where J_Φ vanishes (W → 0: no normal force moves the arm, the paper's
    fold) the channel's normal mass stays ten times the run's instead of growing without
    bound."""


class ForceChannelMemory(NamedTuple):
    """The channel's state: the PI's, and whether the last call saw contact."""

    loop: ForceLoopMemory
    contact: np.ndarray
    """(1,): 1.0 where the last call saw contact, else 0.0."""

    @classmethod
    def zeros(cls, m: int) -> ForceChannelMemory:
        """The initial state of m constraints (taken as touching)."""
        return cls(ForceLoopMemory.zeros(m), np.ones(1))

    def reset(self) -> None:
        """Back to the initial state, in place."""
        self.loop.reset()
        self.contact[0] = 1.0


@dataclass(frozen=True)
class ForceChannelGains:
    """The force channel's settings, as the gains of every law that has it carry them.

    Attributes:
        preload: P, the least push asked of a one-sided contact [N] (None: max(1, 4 ε)).
        contact_threshold: ε, the measured push above which the tool touches [N] (None:
            max(0.1, 5 × the sensor's noise)).
        damping_rate: k_d,n of the active normal damping in contact [1/s] (2: D_n = m_n k_d,n;
            the damping reads the encoders' velocity, whose quantisation noise it passes to the
            force, docs/controllers.md).
        approach_rate: k_n of the approach servo out of contact [1/s] (40: the other loops'
            bandwidth at 1 kHz; at 20 1/s its integral, κ = k_n²/4, built the normal force that
            a ±30 % mass error leaves too slowly, and a UR5 world lost the table for 2.4 s).
        approach_speed: v_a toward the surface out of contact [m/s] (0.005).
    """

    preload: float | None = field(default=None, metadata=_gain("N", sized=True))
    contact_threshold: float | None = field(default=None, metadata=_gain("N", sized=True))
    damping_rate: float = field(default=2.0, metadata=_gain("1/s"))
    approach_rate: float = field(default=40.0, metadata=_gain("1/s"))
    approach_speed: float = field(default=0.005, metadata=_gain("m/s"))

    def channel(
        self,
        loop: ForceLoopLaw,
        contact: Any,
        sensor: Any,
        m: int,
        normal_mass: float = math.inf,
    ) -> tuple[ForceChannelLaw, dict[str, float]]:
        """The compiled channel around ``loop`` for the run's contact
        (:class:`~hybridctl.plant.base.ContactDescription`, None: two-sided) and sensor (its
        ``noise`` sizes ε), and the values it sized (``preload``, ``contact_threshold``);
        ``normal_mass`` m_n [kg] (:func:`~hybridctl.controllers.sizing.normal_mass`) sets the
        mobility floor (inf: none)."""
        from hybridctl.controllers.sizing import NEAR_SINGULAR_MASS

        push_sign = np.zeros(m) if contact is None else np.asarray(contact.push_sign, float)
        noise = float(getattr(sensor, "noise", 0.0) or 0.0)
        threshold = self.contact_threshold
        if threshold is None:
            threshold = max(0.1, 5.0 * noise)
        preload = self.preload if self.preload is not None else max(1.0, 4.0 * threshold)
        law = ForceChannelLaw(
            loop,
            push_sign,
            float(preload),
            float(threshold),
            float(self.damping_rate),
            float(self.approach_rate),
            float(self.approach_speed),
            1.0 / (NEAR_SINGULAR_MASS * normal_mass) if math.isfinite(normal_mass) else 0.0,
        )
        return law, {"preload": float(preload), "contact_threshold": float(threshold)}


@njit(cache=True)
def contact_reference(
    law: ForceChannelLaw, lam_measured: np.ndarray, lam_desired: np.ndarray
) -> tuple[np.ndarray, bool]:
    """λ_ref (m,) [N], the reference with the pre-load of a one-sided contact, and whether the
    measurement shows contact (the module docstring)."""
    s_p = law.push_sign
    reference = lam_desired.copy()
    touching = True
    for j in range(lam_desired.shape[0]):
        if s_p[j] != 0.0:
            reference[j] = s_p[j] * max(s_p[j] * lam_desired[j], law.preload)
            if s_p[j] * lam_measured[j] <= law.threshold:
                touching = False
    return reference, touching


@njit(cache=True)
def position_force_correction(
    law: ForceChannelLaw,
    memory: ForceChannelMemory,
    lam_measured: np.ndarray,
    lam_desired: np.ndarray,
    mobility: np.ndarray,
    normals: np.ndarray,
    stiffness: float,
    t: float,
) -> tuple[np.ndarray, np.ndarray]:
    r"""The channel of a law whose force loop moves its position reference
    (x_F = −N⁺ W u / K_P: ``parallel-cs``, ``impedance``): u (m,) [N] and λ_ref (m,) [N] at
    time t [s], the state updated.

    In contact, u is the PI on e = λ_meas − λ_ref (:func:`contact_reference`'s pre-load). Out
    of contact the force error, which the measurement cannot see off the surface, stops
    driving the integral, and the integral steps instead so that the reference moves toward
    the surface at v_a,

    .. math:: \dot I = −K_P W^{-1} (s_p ‖∇φ‖) v_a ,

    which gives ẋ_F = s_p ∇φ/‖∇φ‖ v_a (within ± the integral's limit). ``mobility`` is
    W = J_Φ M̂⁻¹ J_Φᵀ (m, m), ``normals`` ∇φ (m, 3), ``stiffness`` K_P = ω² [1/s²]."""
    reference, touching = contact_reference(law, lam_measured, lam_desired)
    loop = memory.loop
    if not touching and called_before(loop.last_call):
        h = since_last_call(loop.last_call, t)
        m = normals.shape[0]
        rate = np.empty(m)
        for j in range(m):
            size = math.sqrt(normals[j, 0] ** 2 + normals[j, 1] ** 2 + normals[j, 2] ** 2)
            rate[j] = -stiffness * law.push_sign[j] * size * law.approach_speed
        step = solve(mobility, rate)
        limit = law.loop.integral_limit
        for j in range(m):
            loop.integral[j] = min(limit, max(-limit, loop.integral[j] + h * step[j]))
    u = force_loop_update(law.loop, loop, lam_measured - reference, t, touching)
    memory.contact[0] = 1.0 if touching else 0.0
    return u, reference


@njit(cache=True)
def force_channel_command(
    law: ForceChannelLaw,
    memory: ForceChannelMemory,
    lam_measured: np.ndarray,
    lam_desired: np.ndarray,
    J: np.ndarray,
    M: np.ndarray,
    v: np.ndarray,
    phi_t: np.ndarray,
    t: float,
) -> np.ndarray:
    """λ_c (m,) [N] at time t [s] (the module docstring), from the measured and desired λ (m,),
    the model's J_Φ (m, nv), M (nv, nv) and ∂Φ/∂t (m,) (zeros for a surface at rest), and the
    measured v (nv,); updates the state. The normal velocity it damps and approaches with is
    Φ̇ = J_Φ v + ∂Φ/∂t, the tool's relative to a surface that moves."""
    m = lam_desired.shape[0]
    s_p = law.push_sign
    loop = memory.loop
    h = since_last_call(loop.last_call, t)
    reference, touching = contact_reference(law, lam_measured, lam_desired)
    u = force_loop_update(law.loop, loop, lam_measured - reference, t, touching)
    mobility = mm(J, solve(M, J.T.copy()))
    mean = np.trace(mobility) / m  # the mean of W's eigenvalues: small where J_Φ → 0
    if mean < law.mobility_floor:
        for j in range(m):
            mobility[j, j] += law.mobility_floor - mean
    normal_velocity = mv(J, v) + phi_t
    if touching:
        correction = solve(mobility, law.damping_rate * normal_velocity)
    else:
        for j in range(m):
            normal_velocity[j] -= s_p[j] * law.approach_speed
        push = solve(mobility, normal_velocity)
        kappa = 0.25 * law.approach_rate * law.approach_rate
        limit = law.loop.integral_limit
        for j in range(m):
            before = loop.integral[j]
            loop.integral[j] = min(limit, max(-limit, before + h * kappa * push[j]))
            u[j] += loop.integral[j] - before
        correction = law.approach_rate * push
    lam = reference - u - correction
    memory.contact[0] = 1.0 if touching else 0.0
    return lam
