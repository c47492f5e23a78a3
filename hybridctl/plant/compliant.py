r"""A compliant surface: a stiff spring-damper along the constraint direction.

.. math:: λ = k\,Φ(q) + c\,J_Φ(q)\,\dot q, \qquad M\ddot q + C\dot q + G + f + d + J_Φ^T λ = τ .

λ is a state-dependent force and Φ = 0 holds only approximately, with a penetration of order
λ/k — what a real wall does. The spring is bilateral, like the rigid constraint (the paper's
λ_d = 10 sin t changes sign). As k grows (with c = 2ζ√(k m_eff)) λ tends to the rigid multiplier.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from constraints import Constraint
from hybridctl.controllers.base import Command
from hybridctl.exceptions import InvalidParameterError
from hybridctl.plant.base import Plant, PlantEvaluation
from hybridctl.plant.friction import JointFriction

__all__ = ["CompliantPlant"]


class CompliantPlant(Plant):
    """Spring-damper contact.

    Args:
        constraint: the constraint whose Φ is the penetration [m].
        stiffness: k (scalar or (m,)) [N/m].
        damping: c (scalar or (m,)) [N·s/m].
        friction, disturbance: see :class:`~hybridctl.plant.base.Plant`.
    """

    kind = "compliant"

    def __init__(
        self,
        constraint: Constraint,
        stiffness: Any = 1e5,
        damping: Any = 1e3,
        friction: JointFriction | None = None,
        disturbance: Any = None,
    ) -> None:
        super().__init__(constraint, friction, disturbance)
        m = constraint.m
        self.stiffness = np.broadcast_to(np.asarray(stiffness, dtype=float), (m,)).copy()
        self.damping = np.broadcast_to(np.asarray(damping, dtype=float), (m,)).copy()
        for name, value in (("stiffness", self.stiffness), ("damping", self.damping)):
            if not np.isfinite(value).all() or (value < 0).any():
                raise InvalidParameterError(f"contact {name} must be finite and ≥ 0; got {value}")
        if not (self.stiffness > 0).all():
            raise InvalidParameterError(
                f"contact stiffness must be > 0 [N/m]; got {self.stiffness}"
            )

    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        terms = self.constraint.terms(q, v)
        J = terms.J
        lam = self.stiffness * terms.phi + self.damping * (J @ v)
        tau = command.applied_torque(lam if lam_measured is None else lam_measured)
        friction = self._friction(v)
        disturbance = self.disturbance(t)
        a = terms.M_inv @ (tau - terms.bias - friction - disturbance - J.T @ lam)
        info = self.constraint.nullspace_info(q, J)
        return PlantEvaluation(
            a, lam, tau, friction, disturbance, terms.phi, info.sigma_min, info.rank_deficient
        )

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
        }
