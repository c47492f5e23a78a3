r"""A compliant surface: a stiff spring-damper along the constraint direction.

.. math:: λ = k\,Φ(q) + c\,J_Φ(q)\,\dot q, \qquad M\ddot q + C\dot q + G + f + d + J_Φ^T λ = τ .

λ is a state-dependent force and Φ = 0 holds only approximately, with a penetration of order
λ/k — what a real wall does. The spring is bilateral, like the rigid constraint (the paper's
λ_d = 10 sin t changes sign). As k grows (with c = 2ζ√(k m_eff)) λ tends to the rigid multiplier.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints import Constraint
from constraints.linalg import mv
from hybridctl.controllers.base import Command
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import compiled_response
from hybridctl.kernels import PlantInputs
from hybridctl.plant.base import CompiledPlant, ContactDescription, Plant, PlantEvaluation
from hybridctl.plant.friction import JointFriction

__all__ = ["CompliantDynamics", "CompliantPlant", "compliant_response"]


class CompliantDynamics(NamedTuple):
    """The contact's spring and damper, as the compiled form reads them."""

    stiffness: np.ndarray
    """k (m,) [N/m]."""
    damping: np.ndarray
    """c (m,) [N·s/m]."""


@compiled_response(CompliantDynamics)
@njit(cache=True, inline="always")
def compliant_response(
    plant: CompliantDynamics, inputs: PlantInputs
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """λ = k Φ + c J_Φ v, τ = τ₀ + T λ_meas (λ_meas = λ with the ideal sensor) and
    q̈ = M⁻¹(τ − C v − G − f − d − J_Φᵀ λ); no tangential force, and (bilateral) in contact."""
    J = inputs.model.J
    lam = plant.stiffness * inputs.model.phi + plant.damping * mv(J, inputs.v)
    tau = inputs.tau0 + mv(inputs.T, lam if inputs.ideal else inputs.lam_measured)
    rhs = tau - inputs.model.bias - inputs.friction - inputs.disturbance - mv(J.T.copy(), lam)
    return mv(inputs.model.M_inv, rhs), lam, tau, np.zeros(3), True


UNIT_MASS = 1.0
"""The effective mass [kg] the default damping is critical for."""


class CompliantPlant(Plant):
    """Spring-damper contact.

    Args:
        constraint: the constraint whose Φ is the penetration [m].
        stiffness: k (scalar or (m,)) [N/m].
        damping: c (scalar or (m,)) [N·s/m]; None: critically damped for a 1 kg effective mass,
            c = 2 √(k · 1 kg) (:data:`UNIT_MASS`).
        friction, disturbance: see :class:`~hybridctl.plant.base.Plant`.
    """

    kind = "compliant"

    def __init__(
        self,
        constraint: Constraint,
        stiffness: Any = 1e5,
        damping: Any = None,
        friction: JointFriction | None = None,
        disturbance: Any = None,
    ) -> None:
        super().__init__(constraint, friction, disturbance)
        m = constraint.m
        self.stiffness = np.broadcast_to(np.asarray(stiffness, dtype=float), (m,)).copy()
        if damping is None:
            damping = 2.0 * np.sqrt(np.maximum(self.stiffness, 0.0) * UNIT_MASS)
        self.damping = np.broadcast_to(np.asarray(damping, dtype=float), (m,)).copy()
        for name, value in (("stiffness", self.stiffness), ("damping", self.damping)):
            if not np.isfinite(value).all() or (value < 0).any():
                raise InvalidParameterError(f"contact {name} must be finite and ≥ 0; got {value}")
        if not (self.stiffness > 0).all():
            raise InvalidParameterError(
                f"contact stiffness must be > 0 [N/m]; got {self.stiffness}"
            )

    def compiled_plant(self) -> CompiledPlant | None:
        friction = self._compiled_friction(CompliantPlant)
        if friction is None:
            return None
        return CompiledPlant(
            CompliantDynamics(self.stiffness, self.damping), friction, False, False
        )

    def on(self, constraint: Constraint, friction: JointFriction | None) -> CompliantPlant:
        return CompliantPlant(constraint, self.stiffness, self.damping, friction, self.disturbance)

    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        inputs, sigma_min, rank_deficient = self.plant_inputs(t, q, v, command, lam_measured)
        response = compliant_response(CompliantDynamics(self.stiffness, self.damping), inputs)
        return self.evaluation(inputs, response, sigma_min, rank_deficient)

    def contact_description(self) -> ContactDescription:
        """Compliant both ways: the stiffest constraint's k and the least damped one's c."""
        m = self.constraint.m
        return ContactDescription(
            np.zeros(m), float(self.stiffness.max()), float(self.damping.min())
        )

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
        }
