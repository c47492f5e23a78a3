r"""The paper's fuzzy-neural-network sliding-mode hybrid force/position law, for any constraint.

With e = q_a − q_a,d the error of the independent coordinates (actual minus desired:
docs/paper-notes.md item 1), the reduced sliding variable and reference velocity (eqs. 10–11) are

.. math:: s = \dot e + k_1 e, \qquad \dot q_{a,r} = \dot q_{a,d} − k_1 e,

and the joint-space sliding variable on which the 2 × 2 gains act (docs/paper-notes.md item 5) is
σ = q̇ − L q̇_{a,r} = L s. The torque (eq. 19) is

.. math::

    τ = \hat W^T \hat h(x) − k_d σ − k_r \operatorname{sw}(σ) + J_Φ^T λ_r, \qquad
    λ_r = λ_d − A_λ (λ − λ_d),

with sw = sign (as printed) or a boundary layer, and the FNN (eqs. 13–15) adapted by the
laws of :meth:`hybridctl.fnn.FuzzyNeuralNetwork.adaptation_rates`, whose signs follow from the
Lyapunov function of eq. (23) with these conventions (docs/paper-notes.md item 6).

The FNN input. The paper calls it S_L; eq. (10) writes S_L with ė_λ, which the algebraic force
loop does not define (λ jumps with τ), and eq. (23) uses S_L as the reduced sliding variable. The
default input is therefore σ = L s, two numbers for the paper's arm as its 2-input FNN needs;
``fnn_input="sigma-force"`` appends the previous step's force error.

The force term enters as the command's force feedback T = −J_Φᵀ A_λ, so that the plant solves
it with λ (ideal sensor) or applies it to the sampled λ.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from constraints import Constraint
from hybridctl.controllers.base import Command, Controller, ControllerInput
from hybridctl.controllers.gains import FNNSMCGains, as_vector
from hybridctl.fnn import FNNState, FuzzyNeuralNetwork
from hybridctl.kernels import sliding_mode_torque
from hybridctl.references import Reference

_MIN_WIDTH = 1e-6
"""Lower bound of the FNN widths b [(rad/s)²] (the projection of the adaptive law on b > 0)."""

__all__ = ["FNNSlidingModeController", "SlidingModeController", "SlidingModeKernel"]


class SlidingModeKernel(NamedTuple):
    """What :func:`hybridctl.kernels.fnn_smc_rigid_step` reads and updates: the gains, and the
    FNN's state and pending rates (shared with the controller, updated in place)."""

    k1: np.ndarray
    k_d: np.ndarray
    k_r: np.ndarray
    A: np.ndarray
    boundary_layer: float
    use_fnn: bool
    W: np.ndarray
    c: np.ndarray
    b: np.ndarray
    gammas: np.ndarray
    """(γ_w, γ_c, γ_b, min_width)."""
    W_rate: np.ndarray
    c_rate: np.ndarray
    b_rate: np.ndarray


class FNNSlidingModeController(Controller):
    """The paper's law (eqs. 10, 11, 19, 20) on the reduced coordinates of any constraint.

    Args:
        constraint: the controller's model of the constraint (its robot, Φ, J_Φ, L).
        reference: desired independent coordinates and force.
        gains: gains; the paper's by default.
        use_fnn: False gives the same law without model compensation
            (:class:`SlidingModeController`).
        name: the name results and tables use for this configuration (``fnn-smc`` by default).
    """

    name = "fnn-smc"

    def __init__(
        self,
        constraint: Constraint,
        reference: Reference,
        gains: FNNSMCGains | None = None,
        *,
        use_fnn: bool = True,
        name: str | None = None,
    ) -> None:
        if name is not None:
            self.name = name
        self.constraint = constraint
        self.reference = reference
        self.gains = FNNSMCGains() if gains is None else gains
        nv, m, k = constraint.robot.nv, constraint.m, constraint.n_independent
        g = self.gains
        self._k1 = as_vector(g.k1, k, "k1", "1/s")
        self._k_d = as_vector(g.k_d, nv, "k_d", "N·m·s/rad")
        self._k_r = as_vector(g.k_r, nv, "k_r", "N·m")
        self._A = as_vector(g.A_lambda, m, "A_lambda", "-")
        self._boundary_layer = 0.0 if g.switching == "sign" else float(g.boundary_layer)
        self.use_fnn = use_fnn
        n_inputs = nv + (m if g.fnn_input == "sigma-force" else 0)
        self._initial_state = FNNState.uniform_grid(n_inputs, nv, np.asarray(g.centres), g.width)
        self.fnn = FuzzyNeuralNetwork(self._initial_state.copy())
        self._pending: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._t_last: float | None = None
        self._zero_tau = np.zeros(nv)

    def reset(self) -> None:
        self.fnn = FuzzyNeuralNetwork(self._initial_state.copy())
        self._pending = None
        self._t_last = None

    @property
    def state(self) -> FNNState:
        """The FNN's adaptive state (W, c, b)."""
        return self.fnn.state

    def compute(self, t: float, state: ControllerInput) -> Command:
        constraint = self.constraint
        if self._pending is not None and self._t_last is not None and t > self._t_last:
            self.fnn.apply_rates(self._pending, t - self._t_last, _MIN_WIDTH, check=False)
        q, v = state.q, state.v
        terms = constraint.terms(q, v)
        L = constraint.nullspace_info(q, terms.J).L
        reference = self.reference.at(t)
        g = self.gains
        tau, sigma, force_feedback = sliding_mode_torque(
            q[constraint.independent_q_indices],
            v[constraint.independent_indices],
            reference.q_a,
            reference.v_a,
            L,
            terms.J,
            reference.lam,
            self._k1,
            self._k_d,
            self._k_r,
            self._A,
            self._boundary_layer,
        )
        if self.use_fnn:
            x = (
                sigma
                if g.fnn_input == "sigma"
                else np.concatenate([sigma, state.lam - reference.lam])
            )
            output, self._pending = self.fnn.output_and_rates(
                x, sigma, g.gamma_w, g.gamma_c, g.gamma_b
            )
            tau = tau + output
        self._t_last = t
        return Command(tau, force_feedback, reference.q, reference.v, reference.lam)

    def kernel(self) -> SlidingModeKernel | None:
        """The law's data for the compiled closed-loop step, or None where it has none (an
        FNN input other than σ). The FNN's adaptive state and pending rates are shared."""
        if self.gains.fnn_input != "sigma":
            return None
        state, g = self.fnn.state, self.gains
        if self._pending is None:
            self._pending = (np.zeros_like(state.W), np.zeros_like(state.c), np.zeros_like(state.b))
        W_rate, c_rate, b_rate = self._pending
        return SlidingModeKernel(
            self._k1,
            self._k_d,
            self._k_r,
            self._A,
            self._boundary_layer,
            self.use_fnn,
            state.W,
            state.c,
            state.b,
            np.array([g.gamma_w, g.gamma_c, g.gamma_b, _MIN_WIDTH]),
            W_rate,
            c_rate,
            b_rate,
        )

    def elapsed_since_last_call(self, t: float) -> float:
        """Time over which the pending adaptive rates are integrated at a call at t [s]."""
        if self._t_last is None or t <= self._t_last:
            return 0.0
        return t - self._t_last

    def record_call(self, t: float) -> None:
        """Bookkeeping of a compiled step taken at t [s] (what :meth:`compute` does itself)."""
        self._t_last = t

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "gains": self.gains.as_dict(),
            "use_fnn": self.use_fnn,
            "reference": self.reference.describe(),
        }


class SlidingModeController(FNNSlidingModeController):
    """Baseline: the same sliding-mode law without the FNN compensation (Ŵᵀĥ ≡ 0)."""

    name = "smc"

    def __init__(
        self, constraint: Constraint, reference: Reference, gains: FNNSMCGains | None = None
    ) -> None:
        super().__init__(constraint, reference, gains, use_fnn=False)
