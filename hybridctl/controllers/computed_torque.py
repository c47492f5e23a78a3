r"""Baseline: reduced-order computed torque with force feedforward and feedback (McClamroch–Wang).

With the model's M, C q̇ + G, the tangent basis L and L̇ q̇_a at the measured state,

.. math::

    a^*_a = \ddot q_{a,d} − k_v \dot e − k_p e, \qquad
    τ = M (L a^*_a + \dot L \dot q_a) + C\dot q + G + J_Φ^T (λ_d − k_f (λ − λ_d)).

With an exact model and no friction or disturbance the reduced closed loop is
ë + k_v ė + k_p e = 0 and λ = λ_d; friction and disturbance are not compensated.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints import Constraint
from constraints.kernels import independent_coordinate, particular_solution
from constraints.linalg import mv
from hybridctl.controllers.base import CompiledController
from hybridctl.controllers.gains import ComputedTorqueGains, as_vector
from hybridctl.controllers.sizing import size_gains
from hybridctl.hooks import compiled_law
from hybridctl.references import Reference
from hybridctl.step_inputs import LawInputs

__all__ = ["ComputedTorqueController", "ComputedTorqueLaw", "computed_torque_command"]


class ComputedTorqueLaw(NamedTuple):
    """The law's gains and indices, as its compiled form reads them."""

    q_index: np.ndarray
    """Configuration index of each independent coordinate (k,) int64 (of the cos entry for a
    continuous joint)."""
    continuous: np.ndarray
    """Whether each is a continuous joint's angle (k,) bool."""
    v_index: np.ndarray
    """Their velocity indices (k,) int64."""
    k_p: np.ndarray
    """(k,) [1/s²]."""
    k_v: np.ndarray
    """(k,) [1/s]."""
    k_f: np.ndarray
    """(m,) [-]."""


@compiled_law(ComputedTorqueLaw)
@njit(cache=True, inline="always")
def computed_torque_command(
    law: ComputedTorqueLaw, memory: np.ndarray, inputs: LawInputs
) -> tuple[np.ndarray, np.ndarray, bool]:
    """τ₀ = M (L a*_a + L̇ q̇_a) + C q̇ + G + J_Φᵀ(1 + k_f) λ_d and T = −J_Φᵀ k_f (the module
    docstring); the law has no state (``memory`` is empty)."""
    k = law.q_index.shape[0]
    a_star = np.empty(k)
    for i in range(k):
        desired = inputs.reference.q_a[i]
        e = independent_coordinate(inputs.q, law.q_index[i], law.continuous[i], desired) - desired
        e_dot = inputs.v[law.v_index[i]] - inputs.reference.v_a[i]
        a_star[i] = inputs.reference.a_a[i] - law.k_v[i] * e_dot - law.k_p[i] * e
    J = inputs.model.J
    drift = particular_solution(
        J, -inputs.model.Jdot_v, inputs.model.dependent, inputs.model.rank_deficient
    )
    tau = mv(inputs.model.M, mv(inputs.model.L, a_star) + drift) + inputs.model.bias
    m, nv = J.shape
    T = np.empty((nv, m))
    for i in range(nv):
        for j in range(m):
            tau[i] += J[j, i] * ((1.0 + law.k_f[j]) * inputs.reference.lam[j])
            T[i, j] = -(J[j, i] * law.k_f[j])
    return tau, T, True


class ComputedTorqueController(CompiledController):
    """Model-based hybrid law on the reduced coordinates (see the module docstring).

    Args:
        constraint: the controller's model of the robot and the constraint.
        reference: desired independent coordinates and force.
        gains: k_p [1/s²], k_v [1/s], k_f [-]; a field left at None (every one by default) is
            sized by :func:`hybridctl.controllers.sizing.computed_torque_gains`.
    """

    name = "computed-torque"
    closes_force_loop = True

    def __init__(
        self,
        constraint: Constraint,
        reference: Reference,
        gains: ComputedTorqueGains | None = None,
    ) -> None:
        self.constraint = constraint
        self.reference = reference
        self.gains = size_gains(
            ComputedTorqueGains() if gains is None else gains, constraint, reference
        )
        k, m = constraint.n_independent, constraint.m
        self._k_p = as_vector(self.gains.k_p, k, "k_p", "1/s²")
        self._k_v = as_vector(self.gains.k_v, k, "k_v", "1/s")
        self._k_f = as_vector(self.gains.k_f, m, "k_f", "-")

    def law_record(self) -> ComputedTorqueLaw:
        constraint = self.constraint
        q_index, continuous = constraint.independent_layout
        return ComputedTorqueLaw(
            q_index,
            continuous,
            constraint.independent_indices.astype(np.int64),
            self._k_p,
            self._k_v,
            self._k_f,
        )

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "gains": self.gains.as_dict(),
            "reference": self.reference.describe(),
        }
