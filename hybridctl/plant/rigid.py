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

A time-dependent constraint (a surface that moves, :mod:`constraints.moving_constraint`): J̇_Φ v
holds all of Φ̈ − J_Φ q̈ (its time terms too), Φ̇ = J_Φ q̇ + ∂Φ/∂t in the drift term, and the
correction projects v onto Φ̇ = 0; it runs on the object stepper.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints import Constraint
from constraints.kernels import particular_solution
from constraints.linalg import mm, mv, solve_small
from hybridctl.controllers.base import Command
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import compiled_response
from hybridctl.plant.base import CompiledPlant, Plant, PlantEvaluation
from hybridctl.plant.friction import Friction
from hybridctl.step_inputs import PlantInputs

__all__ = [
    "RigidDynamics",
    "RigidPlant",
    "constrained_dynamics",
    "rigid_response",
]


@njit(cache=True, inline="always")
def constrained_dynamics(
    inputs: PlantInputs,
    tau0: np.ndarray,
    joint_solve: bool,
    reduced: bool,
    baumgarte: tuple[float, float],
    damping: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q̈, λ and the applied τ of the rigid plant (the formulas of this module).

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
    lam = solve_small(mm(J, B), mv(J, a_free) + gamma, damping if rank_deficient else 0.0)
    if reduced:
        p = particular_solution(J, -inputs.model.Jdot_v, inputs.model.dependent, rank_deficient)
        L = inputs.model.L
        Lt = L.T.copy()
        force = mv(Lt, rhs - mv(M, p) - mv(W, lam))
        M_L = mm(Lt, mm(M, L))
        a = mv(L, solve_small(M_L, force, 0.0)) + p
    else:
        a = a_free - mv(B, lam)
    tau = tau0 + mv(T, lam) if joint_solve else tau0.copy()
    return a, lam, tau


class RigidDynamics(NamedTuple):
    """The rigid plant's settings, as its compiled form reads them."""

    reduced: bool
    """The ``"reduced"`` formulation (else ``"kkt"``)."""
    baumgarte: tuple[float, float]
    """(α, β) [1/s] of the drift correction (``"kkt"``)."""
    force_damping: float
    """ε of the damped solve for λ at rank loss."""


@compiled_response(RigidDynamics)
@njit(cache=True, inline="always")
def rigid_response(
    plant: RigidDynamics, inputs: PlantInputs
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """q̈, λ, τ (the module docstring), no tangential force, in contact: with the ideal sensor
    the force feedback is solved with λ; otherwise τ₀ + T λ_meas is a known torque."""
    if inputs.ideal:
        tau0 = inputs.tau0
    else:
        tau0 = inputs.tau0 + mv(inputs.T, inputs.lam_measured)
    a, lam, tau = constrained_dynamics(
        inputs, tau0, inputs.ideal, plant.reduced, plant.baumgarte, plant.force_damping
    )
    return a, lam, tau, np.zeros(3), True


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
    moving_surfaces = True

    def __init__(
        self,
        constraint: Constraint,
        friction: Friction | None = None,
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

    def _dynamics(self) -> RigidDynamics:
        return RigidDynamics(self.formulation == "reduced", self.baumgarte, self.force_damping)

    def compiled_plant(self) -> CompiledPlant | None:
        friction = self._compiled_friction(RigidPlant)
        if friction is None:
            return None
        return CompiledPlant(
            self._dynamics(),
            friction,
            self.projection or self.formulation == "reduced",
            self.formulation == "reduced",
        )

    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        inputs, sigma_min, rank_deficient = self.plant_inputs(t, q, v, command, lam_measured)
        phi_t = self.constraint.terms(q, v).phi_t if self.constraint.time_dependent else None
        if phi_t is not None and self.formulation == "kkt":
            inputs = self._moving_drift(inputs, phi_t)
        response = rigid_response(self._dynamics(), inputs)
        return self.evaluation(inputs, response, sigma_min, rank_deficient)

    def _moving_drift(self, inputs: PlantInputs, phi_t: np.ndarray) -> PlantInputs:
        """The inputs of a time-dependent constraint: its drift term 2αΦ̇ has Φ̇ = J_Φ v + ∂Φ/∂t,
        so γ (``Jdot_v``, which holds all of Φ̈ − J_Φ q̈ there) takes 2α ∂Φ/∂t."""
        model = inputs.model
        return inputs._replace(
            model=model._replace(Jdot_v=model.Jdot_v + 2.0 * self.baumgarte[0] * phi_t)
        )

    def on(self, constraint: Constraint, friction: Friction | None) -> RigidPlant:
        return RigidPlant(
            constraint,
            friction,
            self.disturbance,
            formulation=self.formulation,
            baumgarte=self.baumgarte,
            projection=self.projection,
            force_damping=self.force_damping,
        )

    def correct(
        self, q: np.ndarray, v: np.ndarray, J_step: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        if not self.projection and self.formulation == "kkt":
            return q, v, None
        return self.constraint.correct_state(
            q, v, J_step, hold_independent=self.formulation == "reduced"
        )

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "formulation": self.formulation,
            "baumgarte": list(self.baumgarte),
            "projection": self.projection,
            "force_damping": self.force_damping,
        }
