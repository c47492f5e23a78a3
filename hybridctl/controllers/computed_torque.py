r"""Baseline: reduced-order computed torque with force feedforward and feedback (McClamroch–Wang).

With the model's M, C q̇ + G, the tangent basis L and L̇ q̇_a at the measured state,

.. math::

    a^*_a = \ddot q_{a,d} − k_v \dot e − k_p e, \qquad
    τ = M (L a^*_a + \dot L \dot q_a) + C\dot q + G + J_Φ^T (λ_d − k_f (λ − λ_d)).

With an exact model and no friction or disturbance the reduced closed loop is
ë + k_v ė + k_p e = 0 and λ = λ_d; friction and disturbance are not compensated.
"""

from __future__ import annotations

from typing import Any

from constraints import Constraint
from hybridctl.controllers.base import Command, Controller, ControllerInput
from hybridctl.controllers.gains import ComputedTorqueGains, as_vector
from hybridctl.references import Reference

__all__ = ["ComputedTorqueController"]


class ComputedTorqueController(Controller):
    """Model-based hybrid law on the reduced coordinates (see the module docstring).

    Args:
        constraint: the controller's model of the robot and the constraint.
        reference: desired independent coordinates and force.
        gains: k_p [1/s²], k_v [1/s], k_f [-].
    """

    name = "computed-torque"

    def __init__(
        self,
        constraint: Constraint,
        reference: Reference,
        gains: ComputedTorqueGains | None = None,
    ) -> None:
        self.constraint = constraint
        self.reference = reference
        self.gains = ComputedTorqueGains() if gains is None else gains
        k, m = constraint.n_independent, constraint.m
        self._k_p = as_vector(self.gains.k_p, k, "k_p", "1/s²")
        self._k_v = as_vector(self.gains.k_v, k, "k_v", "1/s")
        self._k_f = as_vector(self.gains.k_f, m, "k_f", "-")

    def compute(self, t: float, state: ControllerInput) -> Command:
        constraint = self.constraint
        q, v = state.q, state.v
        terms = constraint.terms(q, v)
        info = constraint.nullspace_info(q, terms.J)
        reference = self.reference.at(t)
        e = q[constraint.independent_q_indices] - reference.q_a
        e_dot = v[constraint.independent_indices] - reference.v_a
        a_star = reference.a_a - self._k_v * e_dot - self._k_p * e
        drift = constraint.tangent.particular_solution(terms.J, -terms.Jdot_v, info.rank_deficient)
        tau = (
            terms.M @ (info.L @ a_star + drift)
            + terms.bias
            + terms.J.T @ ((1.0 + self._k_f) * reference.lam)
        )
        return Command(tau, -(terms.J.T * self._k_f), reference.q, reference.v, reference.lam)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "gains": self.gains.as_dict(),
            "reference": self.reference.describe(),
        }
