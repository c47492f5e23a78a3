r"""The paper's FNN sliding-mode law with a dynamic force loop through the measured force.

The paper closes its force loop algebraically, λ_r = λ_d − A_λ(λ − λ_d): through a measurement
one sample old this diverges for A_λ ≥ 1 (:mod:`hybridctl.controllers.stability`). This variant
keeps the paper's position part (eqs. 10, 11, 19, 20: σ = L(ė + k_1 e), the FNN and its adaptive
laws, :func:`~hybridctl.controllers.fnn_smc.sliding_mode_command` with A_λ = 0) and replaces the
force term by a filtered proportional–integral loop on the measured λ
(:mod:`hybridctl.controllers.force_loop`, e_λ = λ_meas − λ_d):

.. math::

    λ_r = λ_{ref} − K_{P,f}\, e_{λ,f} − K_{I,f} \textstyle\int e_{λ,f}\, dt − m_n k_{d,n} \dot φ,
    \qquad τ = \hat W^T \hat h − k_d σ − k_r \operatorname{sw}(σ) + J_Φ^T λ_r

(the force channel of :mod:`hybridctl.controllers.force_channel`: a one-sided contact's
pre-load in λ_ref, active normal damping, the integral frozen and an approach servo while the
tool is off the surface). λ_r enters τ₀: the loop closes through the law's own state, not
through the plant's solve (T = 0; ``A_lambda`` > 0 adds the paper's algebraic term back
through T, which a sampled sensor only tolerates below 1).

**Stability with a delay of N samples.** On a rigid contact the plant's λ answers J_Φᵀλ_r one
for one (the (J_Φ M⁻¹ J_Φᵀ) factors cancel, :mod:`hybridctl.controllers.stability`), so
λ_k = λ_r,k + δ_k with δ the part of λ set by the rest of the torque (gravity, the sliding-mode
and FNN terms, friction, disturbance): the loop of :mod:`hybridctl.controllers.force_loop`,
stable iff the roots of (z − 1)(z − a) z^{N−1} + α(K_P,f (z − 1) + K_I,f T z) lie inside the
unit circle (K_P,f < 1; K_I,f T < 2 sin(π/(2(2N − 1))) at K_P,f = 0, without filter). δ is not
small here (the law does not cancel the dynamics along the normal); the integral removes it at
low frequency, and the switching term's chattering passes to λ above the loop's bandwidth.

Reference: Wang & Sun's law (the paper) with the integral force feedback of the field's
explicit force control (e.g. Volpe & Khosla, 1993).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints import Constraint
from hybridctl.controllers.fnn_smc import (
    FNNMemory,
    FNNSlidingModeController,
    SlidingModeLaw,
    sliding_mode_command,
)
from hybridctl.controllers.force_channel import (
    ForceChannelGains,
    ForceChannelLaw,
    ForceChannelMemory,
    force_channel_command,
)
from hybridctl.controllers.force_loop import ForceLoopGains
from hybridctl.controllers.gains import FNNSMCGains, _gain
from hybridctl.controllers.sizing import SizedForRun
from hybridctl.hooks import compiled_law
from hybridctl.references import Reference
from hybridctl.step_inputs import LawInputs

__all__ = [
    "FNNSMCPIGains",
    "FNNSMCPILaw",
    "FNNSMCPIMemory",
    "FNNSlidingModePIController",
    "fnn_smc_pi_command",
]


@dataclass(frozen=True)
class FNNSMCPIGains(FNNSMCGains, ForceChannelGains, ForceLoopGains):
    """The sliding-mode law's gains (:class:`~hybridctl.controllers.gains.FNNSMCGains`), the
    force loop's (:class:`~hybridctl.controllers.force_loop.ForceLoopGains`: ``k_p_force`` [-],
    ``k_i_force`` [1/s], ``force_filter`` [s], ``integral_limit`` [N]) and the force channel's
    (:class:`~hybridctl.controllers.force_channel.ForceChannelGains`).

    Attributes:
        A_lambda: the paper's algebraic force feedback [-], 0 by default (T = 0).
    """

    A_lambda: Any = field(default=0.0, metadata=_gain("-", "constraint"))

    @classmethod
    def paper(cls, **changes: Any) -> FNNSMCPIGains:
        """The paper's sliding-mode gains (:meth:`FNNSMCGains.paper`) with A_λ = 0: this
        variant's force loop is the PI through the measurement, not the paper's algebraic
        A_λ = 10 (which a measurement one sample old only tolerates below 1); any field of
        ``changes`` replaces them."""
        return super().paper(**({"A_lambda": 0.0} | changes))  # type: ignore[return-value]

    def force_loop_gains(self) -> dict[str, tuple[Any, str]]:
        """The proportional gains closing the force loop through the measurement (A_λ through T,
        K_P,f through the state; the integral's bound depends on the control period:
        :meth:`ForceLoopGains.check`)."""
        return {
            "A_lambda": (self.A_lambda, "proportional"),
            "k_p_force": (self.k_p_force, "proportional"),
        }


class FNNSMCPILaw(NamedTuple):
    """The law's record: the sliding-mode law (A_λ as given, 0 by default) and the force
    channel."""

    smc: SlidingModeLaw
    force: ForceChannelLaw


class FNNSMCPIMemory(NamedTuple):
    """The law's state: the FNN's and the force channel's."""

    fnn: FNNMemory
    force: ForceChannelMemory


@compiled_law(FNNSMCPILaw)
@njit(cache=True, inline="always")
def fnn_smc_pi_command(
    law: FNNSMCPILaw, memory: FNNSMCPIMemory, inputs: LawInputs
) -> tuple[np.ndarray, np.ndarray, bool]:
    """τ₀ = (the paper's τ₀ with A_λ, whose force term is J_Φᵀλ_d) + J_Φᵀ(λ_c − λ_d), λ_c the
    force channel's command, T = −J_Φᵀ A_λ, and whether the FNN stayed finite (the module
    docstring)."""
    tau, T, finite = sliding_mode_command(law.smc, memory.fnn, inputs)
    J = inputs.model.J
    lam_command = force_channel_command(
        law.force,
        memory.force,
        inputs.lam,
        inputs.reference.lam,
        J,
        inputs.model.M,
        inputs.v,
        inputs.model.phi_t,
        inputs.t,
    )
    for i in range(tau.shape[0]):
        for j in range(J.shape[0]):
            tau[i] += J[j, i] * (lam_command[j] - inputs.reference.lam[j])
    return tau, T, finite


class FNNSlidingModePIController(SizedForRun, FNNSlidingModeController):
    """The paper's law with the filtered PI force loop (the module docstring).

    Args:
        constraint: the controller's model of the constraint.
        reference: desired independent coordinates and force.
        gains: :class:`FNNSMCPIGains` (sized k_d, k_r where left at None).
        name: the name results use (``fnn-smc-pi`` by default).
    """

    name = "fnn-smc-pi"
    closes_force_loop = True

    def __init__(
        self,
        constraint: Constraint,
        reference: Reference,
        gains: FNNSMCPIGains | None = None,
        *,
        name: str | None = None,
    ) -> None:
        gains = FNNSMCPIGains() if gains is None else gains
        self._given_gains = gains
        self._sized_for: dict[str, Any] | None = None
        self._force_memory = ForceChannelMemory.zeros(constraint.m)
        super().__init__(constraint, reference, gains, use_fnn=True, name=name)
        loop = ForceLoopGains.of(self.gains).law(constraint.m)
        self._force, _ = self.gains.channel(loop, None, None, constraint.m)

    def describe(self) -> dict[str, Any]:
        return super().describe() | {"sized_for": self._sized_for}

    def reset(self) -> None:
        super().reset()
        self._force_memory.reset()

    def law_record(self) -> FNNSMCPILaw:
        return FNNSMCPILaw(self._law(), self._force)

    def law_memory(self) -> FNNSMCPIMemory:
        return FNNSMCPIMemory(self._memory, self._force_memory)
