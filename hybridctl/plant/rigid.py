r"""The rigid constraint: the arm stays on Φ(q) = 0 and λ is the Lagrange multiplier.

With the command τ = τ₀ + T λ_meas and W = J_Φᵀ − T (W = J_Φᵀ when λ_meas is a known number),

.. math::

    M \ddot q + W λ = τ_0 − C\dot q − G − f − d =: r, \qquad J_Φ \ddot q = −γ,

so, with a_free = M⁻¹ r and S = J_Φ M⁻¹ W (m × m),

.. math:: S λ = J_Φ a_{free} + γ .

S is solved exactly where J_Φ has full rank. Where it loses rank (σ_min(J_b) below the
constraint's rank tolerance; the paper's q1 = 0, where the wall force makes no joint torque and
rigid-body dynamics do not determine λ) it is solved as the damped least-squares problem
min ‖Sλ − (J a_free + γ)‖² + ε²‖λ‖², which stays finite; such steps are flagged
(``rank_deficient``) and λ there is the regularised multiplier, not a physical force.

Two formulations:

- ``"kkt"``: q̈ = a_free − M⁻¹ W λ, with γ = J̇_Φ q̇ + 2α Φ̇ + β² Φ (Baumgarte), and after each step
  a Newton projection of q onto Φ = 0 (minimum-norm) and of v onto J_Φ v = 0 in the kinetic-energy
  metric (the velocity change of a constraint impulse, which the log adds to λ). Works for any
  constraint; at a bifurcation the projection picks the nearest branch.
- ``"reduced"``: the independent coordinates are integrated: q̈ = L q̈_a + L̇ q̇_a with
  M_L q̈_a = Lᵀ (r − M L̇ q̇_a − W λ), and after each step the dependent coordinates are solved
  by Newton with the independent ones held (q_b = ψ(q_a)). This keeps the motion
  on the branch the tangent basis tracks through rank loss (the paper's start at q = (0, π)).
  The velocity is corrected by the same constraint impulse as in ``"kkt"``.

Away from rank loss both give the same q̈ and λ as Pinocchio's KKT routine (tested).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from constraints import Constraint
from hybridctl.controllers.base import Command
from hybridctl.exceptions import InvalidParameterError
from hybridctl.kernels import constrained_dynamics
from hybridctl.plant.base import Plant, PlantEvaluation
from hybridctl.plant.friction import JointFriction

__all__ = ["RigidPlant"]


class RigidPlant(Plant):
    """Rigid bilateral constraint, λ the exact multiplier (see the module docstring).

    Args:
        constraint: the constraint.
        friction, disturbance: see :class:`~hybridctl.plant.base.Plant`.
        formulation: ``"kkt"`` or ``"reduced"``.
        baumgarte: (α [1/s], β [1/s]) of the drift correction γ += 2αΦ̇ + β²Φ (``"kkt"`` only).
        projection: project the state onto the constraint after each step.
        force_damping: ε of the damped solve for λ at rank loss [units of S, 1/kg for a surface].
    """

    kind = "rigid"

    def __init__(
        self,
        constraint: Constraint,
        friction: JointFriction | None = None,
        disturbance: Any = None,
        *,
        formulation: str = "kkt",
        baumgarte: tuple[float, float] = (20.0, 20.0),
        projection: bool = True,
        force_damping: float = 1e-12,
    ) -> None:
        super().__init__(constraint, friction, disturbance)
        if formulation not in ("kkt", "reduced"):
            raise InvalidParameterError(
                f"formulation must be 'kkt' or 'reduced'; got {formulation!r}"
            )
        alpha, beta = (float(x) for x in baumgarte)
        if not (np.isfinite(alpha) and np.isfinite(beta) and alpha >= 0 and beta >= 0):
            raise InvalidParameterError(f"baumgarte gains must be finite and ≥ 0; got {baumgarte}")
        if not (np.isfinite(force_damping) and force_damping > 0):
            raise InvalidParameterError(f"force_damping must be > 0; got {force_damping}")
        self.formulation = formulation
        self.baumgarte = (alpha, beta)
        self.projection = bool(projection)
        self.force_damping = float(force_damping)
        self._last_J: np.ndarray | None = None
        self._no_feedback = np.zeros((self.robot.nv, constraint.m))

    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        constraint = self.constraint
        terms = constraint.terms(q, v)
        J = terms.J
        self._last_J = J
        friction = self._friction(v)
        disturbance = self.disturbance(t)
        feedback = command.force_feedback
        joint_solve = lam_measured is None and feedback is not None
        if lam_measured is None:
            tau0 = command.tau
        else:
            tau0 = command.applied_torque(lam_measured)
        info = constraint.nullspace_info(q, J)
        alpha, beta = self.baumgarte
        a, lam, tau = constrained_dynamics(
            terms.M,
            terms.M_inv,
            terms.bias,
            J,
            terms.Jdot_v,
            terms.phi,
            v,
            tau0,
            feedback if joint_solve and feedback is not None else self._no_feedback,
            joint_solve,
            friction,
            disturbance,
            info.L,
            constraint.tangent.dependent,
            self.formulation == "reduced",
            info.rank_deficient,
            alpha,
            beta,
            self.force_damping,
        )
        return PlantEvaluation(
            a, lam, tau, friction, disturbance, terms.phi, info.sigma_min, info.rank_deficient
        )

    def kernel_parameters(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(reduced, α, β, damping) and the friction's viscous and Coulomb coefficients (nv,) and
        1/v_s, for the compiled closed-loop step."""
        alpha, beta = self.baumgarte
        flags = np.array([float(self.formulation == "reduced"), alpha, beta, self.force_damping])
        nv = self.robot.nv
        friction = self.friction
        viscous = np.broadcast_to(np.asarray(friction.viscous, dtype=float), (nv,)).copy()
        coulomb = np.broadcast_to(np.asarray(friction.coulomb, dtype=float), (nv,)).copy()
        return flags, viscous, coulomb, 1.0 / friction.smoothing_velocity

    def remember_jacobian(self, J: np.ndarray) -> None:
        """The J_Φ of the step being taken, for the post-step impulse (see :meth:`correct`)."""
        self._last_J = J

    def correct(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        if not self.projection and self.formulation == "kkt":
            return q, v, None
        return self.constraint.correct_state(
            q, v, self._last_J, hold_independent=self.formulation == "reduced"
        )

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "formulation": self.formulation,
            "baumgarte": list(self.baumgarte),
            "projection": self.projection,
            "force_damping": self.force_damping,
        }
