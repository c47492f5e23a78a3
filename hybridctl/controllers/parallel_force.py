r"""Parallel force/position control with integral force action (Chiaverini & Sciavicco, 1993).

The position and force loops act in parallel along every direction; the force loop's integral
action dominates along the normal, because it removes any constant force error whatever the
position loop asks for. The force loop moves the position reference along the surface
gradients N = ∇φ (m, 3): x_r = x_d + x_F, with e = x − x_d, ė = J_x v − ẋ_d,

.. math::

    \ddot x_{cmd} = \ddot x_d − K_D \dot e − K_P (e − x_F), \qquad
    x_F = −K_P^{-1} N^{+} W u, \qquad u = K_{P,f}\, e_{λ,f} + K_{I,f} \textstyle\int e_{λ,f}\, dt,

    τ = M \big(J_x^{+}(\ddot x_{cmd} − \dot J_x v) + (I − J_x^{+}J_x) a_0\big) + C v + G
        + J_Φ^T λ_d,

with K_P = ω², K_D = 2ζω, W = J_Φ M⁻¹ J_Φᵀ the model's mobility along the normals
(:func:`~hybridctl.controllers.task_space.constraint_mobility`) and the force loop u of
:mod:`hybridctl.controllers.force_loop` on the measured λ. x_F is Chiaverini–Sciavicco's
displacement C_F(K_P,f e_F + K_I,f ∫e_F) with the compliance C_F = (K_P m_n)⁻¹ taken from the model
(m_n = W⁻¹ the arm's apparent mass along the normal): the displacement whose position-loop
acceleration makes the contact force change by −u, so that the force gains are the same on every
arm. The force enters through the position loop (no selection matrix, λ_d as feedforward);
T = 0. Rows held with the surfaces (an orientation) are written on the task y = (x, Φ_h)
(:func:`~hybridctl.controllers.task_space.task_rows`): their target is Φ_h = 0 moved by
x_F's share −(W u)_h / K_P, so the force loop acts on their λ (a torque) as on the normal's.

**Stability with a delay of N samples.** On a rigid contact
λ = λ_d + W⁻¹(N ẍ_cmd + c) = λ_d − u + W⁻¹(N(ẍ_d − K_D ė − K_P e) + c): the loop
λ_k = λ_d − u_k + δ_k of :mod:`hybridctl.controllers.force_loop`, stable iff the roots of
(z − 1)(z − a) z^{N−1} + α(K_P,f (z − 1) + K_I,f T z) lie inside the unit circle (K_P,f < 1, and
K_I,f T < 2 sin(π/(2(2N − 1))) at K_P,f = 0, without filter). The normal position error
K_P e_n (a compliant contact, a surface that is not where the model puts it) enters δ as a
force and is removed by the integral.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from hybridctl.controllers.force_channel import ForceChannelLaw, ForceChannelMemory
from hybridctl.controllers.task_space import (
    TaskSpaceController,
    TaskSpaceLaw,
    force_reference_shift,
    task_rows,
    task_rows_torque,
    task_space_result,
)
from hybridctl.hooks import compiled_law
from hybridctl.step_inputs import LawInputs

__all__ = ["ParallelForceController", "ParallelForceLaw", "parallel_command"]


class ParallelForceLaw(NamedTuple):
    """The law's record."""

    task: TaskSpaceLaw
    force: ForceChannelLaw
    k_p: float
    """K_P = ω² [1/s²]."""
    k_d: float
    """K_D = 2ζω [1/s]."""


@compiled_law(ParallelForceLaw)
@njit(cache=True, inline="always")
def parallel_command(
    law: ParallelForceLaw, memory: ForceChannelMemory, inputs: LawInputs
) -> tuple[np.ndarray, np.ndarray, bool]:
    """τ₀ of the module docstring, T = 0, and whether τ₀ is finite."""
    rows = task_rows(law.task, inputs)
    displacement, reference, _, _ = force_reference_shift(
        law.force, memory, inputs, law.k_p, rows.normals
    )
    xdot = rows.J @ inputs.v
    xddot = (
        rows.yddot_d - law.k_d * (xdot - rows.ydot_d) - law.k_p * (rows.y - rows.y_d - displacement)
    )
    tau = task_rows_torque(law.task, inputs, rows.J, rows.bias, xddot, reference)
    return task_space_result(tau, inputs)


class ParallelForceController(TaskSpaceController):
    """Chiaverini–Sciavicco parallel force/position control (the module docstring).

    Args:
        constraint, reference, gains: see
            :class:`~hybridctl.controllers.task_space.TaskSpaceController`.
    """

    name = "parallel-cs"
    _law_type = ParallelForceLaw
