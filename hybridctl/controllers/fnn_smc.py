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

import dataclasses
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints import Constraint
from constraints.kernels import independent_coordinate
from constraints.linalg import assign, mv
from hybridctl.controllers.base import CompiledController
from hybridctl.controllers.call_clock import no_call, record_call, since_last_call
from hybridctl.controllers.gains import FNNSMCGains, as_vector
from hybridctl.controllers.sizing import algebraic_force_gain, size_gains
from hybridctl.fnn import FNNState, fnn_euler_update, fnn_output_and_rates
from hybridctl.hooks import compiled_law
from hybridctl.references import Reference
from hybridctl.step_inputs import LawInputs

MIN_WIDTH = 1e-6
"""Lower bound of the FNN widths b [(rad/s)²] (the projection of the adaptive law on b > 0)."""

__all__ = [
    "MIN_WIDTH",
    "FNNMemory",
    "FNNSlidingModeController",
    "SlidingModeController",
    "SlidingModeLaw",
    "sliding_mode_command",
    "sliding_mode_torque",
]


class SlidingModeLaw(NamedTuple):
    """The fixed part of the law, as its compiled form reads it."""

    q_index: np.ndarray
    """Configuration index of each independent coordinate (k,) int64 (of the cos entry for a
    continuous joint)."""
    continuous: np.ndarray
    """Whether each is a continuous joint's angle (k,) bool."""
    v_index: np.ndarray
    """Their velocity indices (k,) int64."""
    k1: np.ndarray
    """Sliding-surface slope (k,) [1/s]."""
    k_d: np.ndarray
    """Damping on σ (nv,) [N·m·s/rad]."""
    k_r: np.ndarray
    """Switching gain (nv,) [N·m]."""
    A: np.ndarray
    """Force-error feedback A_λ (m,) [-]."""
    boundary_layer: float
    """0 for sign(σ), else the boundary layer [rad/s]."""
    use_fnn: bool
    """Whether the FNN compensation Ŵᵀĥ is added."""
    force_input: bool
    """FNN input (σ, λ − λ_d) instead of σ."""
    gamma_w: float
    """Adaptation gain of the weights W [-]."""
    gamma_c: float
    """Of the centres c [-]."""
    gamma_b: float
    """Of the widths b [-]."""
    min_width: float
    """The widths' floor after each update [input units²]."""


class FNNMemory(NamedTuple):
    """The law's state, updated in place: the FNN's (W, c, b), the adaptive rates of the last call
    (integrated over the time to the next call, explicit Euler), and the time of that call."""

    W: np.ndarray
    c: np.ndarray
    b: np.ndarray
    W_rate: np.ndarray
    c_rate: np.ndarray
    b_rate: np.ndarray
    last_call: np.ndarray
    """The time of the last call (1,) [s], NaN before the first
    (:mod:`~hybridctl.controllers.call_clock`)."""
    output: np.ndarray
    """Ŵᵀĥ of the last call (nv,) [N·m], the joint torque the FNN added."""


@njit(cache=True, inline="always")
def sliding_mode_torque(
    law: SlidingModeLaw, q_a: np.ndarray, v_a: np.ndarray, inputs: LawInputs
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sliding-mode part of eq. (19) (formulas of :mod:`hybridctl.controllers.fnn_smc`).

    Returns τ_smc = −k_d σ − k_r sw(σ) + J_Φᵀ (1 + A_λ) λ_d, the joint-space sliding variable
    σ = L (ė + k1 e), and the force feedback T = −J_Φᵀ A_λ; sw = sign for boundary_layer = 0,
    else sat(σ / boundary_layer).
    """
    q_a_desired, v_a_desired, lam_desired = (
        inputs.reference.q_a,
        inputs.reference.v_a,
        inputs.reference.lam,
    )
    L, J = inputs.model.L, inputs.model.J
    k1, k_d, k_r, A, boundary_layer = law.k1, law.k_d, law.k_r, law.A, law.boundary_layer
    s = np.empty(q_a.shape[0])
    for i in range(q_a.shape[0]):
        s[i] = (v_a[i] - v_a_desired[i]) + k1[i] * (q_a[i] - q_a_desired[i])
    sigma = mv(L, s)
    nv = sigma.shape[0]
    tau = np.empty(nv)
    feedforward = np.empty(A.shape[0])
    for j in range(A.shape[0]):
        feedforward[j] = (1.0 + A[j]) * lam_desired[j]
    for i in range(nv):
        if boundary_layer > 0.0:
            switching = min(1.0, max(-1.0, sigma[i] / boundary_layer))
        else:
            switching = np.sign(sigma[i])
        tau[i] = -k_d[i] * sigma[i] - k_r[i] * switching
        for j in range(J.shape[0]):
            tau[i] += J[j, i] * feedforward[j]
    T = np.empty((nv, J.shape[0]))
    for i in range(nv):
        for j in range(J.shape[0]):
            T[i, j] = -J[j, i] * A[j]
    return tau, sigma, T


@compiled_law(SlidingModeLaw)
@njit(cache=True, inline="always")
def sliding_mode_command(
    law: SlidingModeLaw, memory: FNNMemory, inputs: LawInputs
) -> tuple[np.ndarray, np.ndarray, bool]:
    """τ₀, the force feedback T and whether the FNN stayed finite (eqs. 10, 11, 19, 20).

    First the adaptive state is advanced over the time since the last call with that call's
    rates (:func:`~hybridctl.fnn.fnn_euler_update`); then
    τ₀ = −k_d σ − k_r sw(σ) + J_Φᵀ(1 + A_λ)λ_d + Ŵᵀĥ(x), T = −J_Φᵀ A_λ, and the new rates are
    stored.
    """
    q, v = inputs.q, inputs.v
    k = law.q_index.shape[0]
    q_a = np.empty(k)
    v_a = np.empty(k)
    for i in range(k):
        q_a[i] = independent_coordinate(
            q, law.q_index[i], law.continuous[i], inputs.reference.q_a[i]
        )
        v_a[i] = v[law.v_index[i]]
    t = inputs.t
    h = since_last_call(memory.last_call, t)
    finite = True
    if law.use_fnn and h > 0.0:
        finite = fnn_euler_update(
            memory.W,
            memory.c,
            memory.b,
            memory.W_rate,
            memory.c_rate,
            memory.b_rate,
            h,
            law.min_width,
        )
    tau, sigma, T = sliding_mode_torque(law, q_a, v_a, inputs)
    if law.use_fnn:
        if law.force_input:
            x = np.concatenate((sigma, inputs.lam - inputs.reference.lam))
        else:
            x = sigma
        y, W_dot, c_dot, b_dot = fnn_output_and_rates(
            x, sigma, memory.W, memory.c, memory.b, law.gamma_w, law.gamma_c, law.gamma_b
        )
        tau = tau + y
        assign(memory.output, y)
        assign(memory.W_rate, W_dot)
        assign(memory.c_rate, c_dot)
        assign(memory.b_rate, b_dot)
    record_call(memory.last_call, t)
    return tau, T, finite


class FNNSlidingModeController(CompiledController):
    """The paper's law (eqs. 10, 11, 19, 20) on the reduced coordinates of any constraint.

    Args:
        constraint: the controller's model of the constraint (its robot, Φ, J_Φ, L).
        reference: desired independent coordinates and force.
        gains: gains; a field left at None (k_d, k_r, A_lambda by default) is sized from this
            arm along this reference (:func:`hybridctl.controllers.sizing.size_gains`); the
            paper's are :meth:`FNNSMCGains.paper`.
        use_fnn: False gives the same law without model compensation
            (:class:`SlidingModeController`).
        name: the name results and tables use for this configuration (``fnn-smc`` by default).
    """

    name = "fnn-smc"
    # σ = L s reads the independent coordinates only: a surface's own motion enters through
    # the reference q_d(t) and, as a model term, through the FNN and the sliding gains
    closes_force_loop = True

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
        given = FNNSMCGains() if gains is None else gains
        self._sized_A = given.A_lambda is None
        self.gains = size_gains(given, constraint, reference)
        nv, m, k = constraint.robot.nv, constraint.m, constraint.n_independent
        g = self.gains
        self._k1 = as_vector(g.k1, k, "k1", "1/s")
        self._k_d = as_vector(g.k_d, nv, "k_d", "N·m·s/rad")
        self._k_r = as_vector(g.k_r, nv, "k_r", "N·m")
        self._A = as_vector(g.A_lambda, m, "A_lambda", "-")
        self.use_fnn = use_fnn
        n_inputs = nv + (m if g.fnn_input == "sigma-force" else 0)
        self._initial_state = FNNState.uniform_grid(n_inputs, nv, np.asarray(g.centres), g.width)
        self.reset()

    def prepare_run(
        self,
        *,
        dt: float,
        control_period: int,
        sensor: Any,
        timing: Any = None,
        contact: Any = None,
    ) -> None:
        """A_λ left at None sized for the run's sensor
        (:func:`~hybridctl.controllers.sizing.algebraic_force_gain`: 100 for the ideal sensor,
        ½ of the bound through a delayed measurement); the other gains as they are."""
        if not self._sized_A:
            return
        plant_delay = 0 if contact is None else int(getattr(contact, "force_delay", 0))
        A = algebraic_force_gain(sensor, dt, timing, plant_delay)
        self.gains = dataclasses.replace(self.gains, A_lambda=A)
        self._A = as_vector(A, self.constraint.m, "A_lambda", "-")

    def reset(self) -> None:
        state = self._initial_state.copy()
        self._memory = FNNMemory(
            state.W,
            state.c,
            state.b,
            np.zeros_like(state.W),
            np.zeros_like(state.c),
            np.zeros_like(state.b),
            no_call(),
            np.zeros(self.constraint.robot.nv),
        )

    @property
    def state(self) -> FNNState:
        """The FNN's adaptive state (W, c, b) (the arrays the law updates)."""
        memory = self._memory
        return FNNState(memory.W, memory.c, memory.b)

    def law_record(self) -> Any:
        return self._law()

    def law_memory(self) -> Any:
        return self._memory

    def _law(self) -> SlidingModeLaw:
        g, constraint = self.gains, self.constraint
        q_index, continuous = constraint.independent_layout
        return SlidingModeLaw(
            q_index,
            continuous,
            constraint.independent_indices.astype(np.int64),
            self._k1,
            self._k_d,
            self._k_r,
            self._A,
            0.0 if g.switching == "sign" else float(g.boundary_layer),
            self.use_fnn,
            g.fnn_input == "sigma-force",
            float(g.gamma_w),
            float(g.gamma_c),
            float(g.gamma_b),
            MIN_WIDTH,
        )

    def learned_output(self) -> np.ndarray:
        """Ŵᵀĥ of the last call (nv,) [N·m] (empty without the FNN)."""
        return self._memory.output.copy() if self.use_fnn else np.zeros(0)

    def describe(self) -> dict[str, Any]:
        return {
            "model": "none",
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
