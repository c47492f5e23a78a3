r"""Hybrid position/force control (Raibert & Craig, 1981), inverse dynamics of the nominal model.

Task frame at the contact, from the measured surface gradients N = ∇φ (m, 3) at the tool point
(one surface: n̂ = ∇φ/‖∇φ‖): the force-controlled directions S_f = N⁺N (= n̂n̂ᵀ), the
position-controlled ones S_p = I − S_f. With e = x − x_d, ė = J_x v − ẋ_d,

.. math::

    \ddot x_{cmd} = S_p (\ddot x_d − K_D \dot e − K_P e) − N^{+} c, \qquad
    λ_{cmd} = λ_{ref} − (K_{P,f}\, e_{λ,f} + K_{I,f} \textstyle\int e_{λ,f}\, dt)
              − m_n k_{d,n} \dot φ,

    τ = M \big(J_x^{+}(\ddot x_{cmd} − \dot J_x v) + (I − J_x^{+}J_x) a_0\big) + C v + G
        + J_Φ^T λ_{cmd},

with K_P = ω², K_D = 2ζω, c the surfaces' curvature term (the acceleration the constraint
itself imposes along S_f, :func:`~hybridctl.controllers.task_space.normal_curvature`), the force
channel of :mod:`hybridctl.controllers.force_channel` on the measured λ (e_λ = λ_meas − λ_ref,
λ_ref the reference with a one-sided contact's pre-load; along the normal it is the law's
impedance: active damping in contact, an approach servo with the integral frozen out of it),
and the inverse dynamics and null-space posture a_0 of :mod:`hybridctl.controllers.task_space`.
The force loop closes through the law's own state: T = 0. Rows held with the surfaces (an
orientation) are written on the task y = (x, Φ_h) (:func:`~hybridctl.controllers.task_space.
task_rows`) and are both servoed and force-controlled: their angle by the same PD,
ÿ_h,cmd = −s_h (K_D Φ̇_h + K_P Φ_h) (s_h = ``held_servo``, 1 by default), and their λ_d (a
torque, zero by default) through the force channel. On a rigid constraint Φ_h = 0 and the servo
is idle; on a contact that rocks (a pad on a compliant surface, whose torque is k_θ Φ_h) a zero
torque alone leaves the angle free (the pad tips over within a second on ``pad-realistic``,
``docs/tasks.md``), and the servo holds it flat, which is also where its torque is zero.

**Stability with a delay of N samples.** On a rigid contact N ẍ_cmd = −c, so the plant's λ
answers λ_cmd one for one (:mod:`hybridctl.controllers.task_space`): λ_k = λ_d − u_k + δ_k, the
scalar loop of :mod:`hybridctl.controllers.force_loop`. It is stable iff the roots of
(z − 1)(z − a) z^{N−1} + α(K_P,f (z − 1) + K_I,f T z) lie inside the unit circle
(:meth:`~hybridctl.controllers.force_loop.ForceLoopGains.radius`): without filter, K_P,f < 1 for
every N and K_I,f T < 2 sin(π/(2(2N − 1))) at K_P,f = 0
(:func:`~hybridctl.controllers.stability.force_loop_bound`). The position loop is the decoupled
ë + 2ζω ė + ω² e = 0 along S_p (exact model), stable under the semi-implicit Euler step for
2ζω dt + ω² dt²/2 < 2.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from hybridctl.controllers.force_channel import (
    ForceChannelLaw,
    ForceChannelMemory,
    force_channel_command,
)
from hybridctl.controllers.task_space import (
    TaskSpaceController,
    TaskSpaceLaw,
    normal_frame,
    task_curvature,
    task_rows,
    task_rows_torque,
    task_space_result,
)
from hybridctl.hooks import compiled_law
from hybridctl.step_inputs import LawInputs

__all__ = ["HybridPositionForceController", "HybridPositionForceLaw", "hybrid_command"]


class HybridPositionForceLaw(NamedTuple):
    """The law's record."""

    task: TaskSpaceLaw
    force: ForceChannelLaw
    k_p: float
    """K_P = ω² [1/s²]."""
    k_d: float
    """K_D = 2ζω [1/s]."""


@compiled_law(HybridPositionForceLaw)
@njit(cache=True, inline="always")
def hybrid_command(
    law: HybridPositionForceLaw, memory: ForceChannelMemory, inputs: LawInputs
) -> tuple[np.ndarray, np.ndarray, bool]:
    """τ₀ of the module docstring, T = 0, and whether τ₀ is finite."""
    rows = task_rows(law.task, inputs)
    pinv, S_f = normal_frame(rows.normals)
    c = task_curvature(inputs, rows)
    xdot = rows.J @ inputs.v
    a_position = rows.yddot_d - law.k_d * (xdot - rows.ydot_d) - law.k_p * (rows.y - rows.y_d)
    xddot = a_position - S_f @ a_position - pinv @ c
    for a in range(law.task.held.shape[0]):  # a held row's angle, servoed (module docstring)
        xddot[3 + a] = law.task.held_servo * a_position[3 + a]
    lam_command = force_channel_command(
        law.force,
        memory,
        inputs.lam,
        inputs.reference.lam,
        inputs.model.J,
        inputs.model.M,
        inputs.v,
        inputs.model.phi_t,
        inputs.t,
    )
    tau = task_rows_torque(law.task, inputs, rows.J, rows.bias, xddot, lam_command)
    return task_space_result(tau, inputs)


class HybridPositionForceController(TaskSpaceController):
    """Raibert–Craig hybrid position/force control (the module docstring).

    Args:
        constraint, reference, gains: see
            :class:`~hybridctl.controllers.task_space.TaskSpaceController`.
    """

    name = "hybrid-rc"
    _law_type = HybridPositionForceLaw
