r"""Task-space impedance control (Hogan, 1985) with a force-tracking outer loop (Seraji & Colbaugh,
1997).

The target impedance between the tool point and a reference x_r, driven by the measured contact
force F_c = −Nᵀλ_meas (the surface on the tool) against the desired one F_d = −Nᵀλ_d,

.. math:: Λ_d \ddot e + D_d \dot e + K_d e = F_c − F_d, \qquad e = x − x_r,

with the target inertia Λ_d the arm's own apparent inertia along the surface normals
(Λ_d⁻¹ = N⁺ W N on them, W = J_Φ M⁻¹ J_Φᵀ) and D_d = 2ζω Λ_d, K_d = ω² Λ_d, is imposed by
inverse dynamics with the measured force compensated (Hogan's τ = … + J_Φᵀ λ_meas):

.. math::

    \ddot x_{cmd} = \ddot x_d − 2ζω \dot e − ω^2 e + N^{+} W (λ_d − λ_{meas}),

    τ = M \big(J_x^{+}(\ddot x_{cmd} − \dot J_x v) + (I − J_x^{+}J_x) a_0\big) + C v + G
        + J_Φ^T λ_{meas}.

An impedance alone meets the desired force only where the environment is where the model puts
it. The outer loop (Seraji–Colbaugh's force tracking) moves the reference along the normals by
an integral of the force error: x_r = x_d − ω⁻² N⁺ W u with u the force loop of
:mod:`hybridctl.controllers.force_loop` (K_P,f e_λ,f + K_I,f ∫e_λ,f, e_λ = λ_meas − λ_d), scaled
so that a shift changes the contact force by −u on any arm. T = 0. Rows held with the
surfaces (an orientation) are written on the task y = (x, Φ_h)
(:func:`~hybridctl.controllers.task_space.task_rows`): the impedance and the outer loop act on
their angle and torque as on the normal's distance and force.

**Stability with a delay of N samples.** On a rigid contact with the exact model the two uses
of λ_meas cancel: λ = λ_meas + W⁻¹(N ẍ_cmd + c) = λ_d − u + W⁻¹(N(ẍ_d − 2ζω ė − ω²(x − x_d)) + c),
so the delayed measurement reaches λ only through u: the loop of
:mod:`hybridctl.controllers.force_loop`, stable iff the roots of
(z − 1)(z − a) z^{N−1} + α(K_P,f (z − 1) + K_I,f T z) lie inside the unit circle. With a
model whose W differs from the plant's by a factor r, the compensation leaves a proportional
loop of gain |1 − r| on λ_meas, stable for |1 − r| < 1 at every N.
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

__all__ = ["ImpedanceController", "ImpedanceLaw", "impedance_command"]


class ImpedanceLaw(NamedTuple):
    """The law's record."""

    task: TaskSpaceLaw
    force: ForceChannelLaw
    k_p: float
    """ω² [1/s²]."""
    k_d: float
    """2ζω [1/s]."""


@compiled_law(ImpedanceLaw)
@njit(cache=True, inline="always")
def impedance_command(
    law: ImpedanceLaw, memory: ForceChannelMemory, inputs: LawInputs
) -> tuple[np.ndarray, np.ndarray, bool]:
    """τ₀ of the module docstring, T = 0, and whether τ₀ is finite."""
    rows = task_rows(law.task, inputs)
    shift, reference, pinv, W = force_reference_shift(
        law.force, memory, inputs, law.k_p, rows.normals
    )
    x_r = rows.y_d + shift
    xdot = rows.J @ inputs.v
    xddot = (
        rows.yddot_d
        - law.k_d * (xdot - rows.ydot_d)
        - law.k_p * (rows.y - x_r)
        + pinv @ (W @ (reference - inputs.lam))
    )
    tau = task_rows_torque(law.task, inputs, rows.J, rows.bias, xddot, inputs.lam)
    return task_space_result(tau, inputs)


class ImpedanceController(TaskSpaceController):
    """Hogan's impedance with Seraji–Colbaugh force tracking (the module docstring).

    Args:
        constraint, reference, gains: see
            :class:`~hybridctl.controllers.task_space.TaskSpaceController`.
    """

    name = "impedance"
    _law_type = ImpedanceLaw
