r"""The force loop's discrete stability on the simulated contact: a sampled mass–spring–damper.

:mod:`hybridctl.controllers.stability` bounds the force loop on a *rigid* contact, where the
constraint force answers its command within the step. On a compliant contact it does not: along
the normal the law's inverse dynamics leaves the tool as a mass on the contact's spring and
damper. With δ the penetration [m] (> 0 into the surface), F_c the push the law commands [N]
(held over each control period T [s]), F_n = k δ + c δ̇ the contact's push, m the arm's
effective mass along the normal [kg] (1 / (n̂ᵀ J_x M⁻¹ J_xᵀ n̂) of the controller's model) and
D_n the law's active normal damping [N·s/m] on the measured normal velocity,

.. math::

    m \ddot δ = F_c − k δ − c \dot δ, \qquad
    F_{c,k} = F_d − K_P e_{f,k} − I_k − D_n \dot δ_k, \qquad
    e_{f,k} = e_{f,k−1} + α (F_{n,k−n} − F_d − e_{f,k−1}), \qquad I_k = I_{k−1} + g\, e_{f,k},

with n the loop delay [control periods] (:func:`~hybridctl.controllers.stability.state_loop_delay`)
and g = K_I T. The mass–spring–damper is discretised exactly under the zero-order hold
(``scipy.linalg.expm`` of the augmented matrix), the delay line holds F_n of the last n control
instants, and the loop is stable iff the spectral radius of the resulting linear map is below 1
(:func:`contact_loop_radius`). :func:`contact_loop_bound` is the largest g at a given K_P.

For k → ∞ (and c, D_n irrelevant) the loop tends to the rigid one of
:mod:`~hybridctl.controllers.stability` (F_n follows F_c one for one, one period later); a test
checks both limits. The velocity the damping reads is taken without its filter (an encoder's
velocity filter adds lag that this model leaves out; keep D_n T / m small).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from hybridctl.exceptions import InvalidParameterError

_MARGINAL = 1e-9
"""The g at which K_P's own stability is read (g = 0 leaves the integral's root at 1)."""

__all__ = ["NormalContact", "contact_loop_bound", "contact_loop_matrix", "contact_loop_radius"]


class NormalContact(NamedTuple):
    """The contact along the normal, as the force loop sees it."""

    stiffness: float
    """k [N/m] (``inf``: rigid)."""
    damping: float
    """c [N·s/m]."""
    mass: float
    """m, the arm's effective mass along the normal [kg]."""

    def check(self) -> None:
        """Raise :class:`InvalidParameterError` unless k > 0, c ≥ 0 and m > 0 (finite c, m)."""
        k, c, m = self.stiffness, self.damping, self.mass
        if not (k > 0.0 and math.isfinite(c) and c >= 0.0 and math.isfinite(m) and m > 0.0):
            raise InvalidParameterError(
                f"a normal contact needs stiffness > 0 [N/m], damping ≥ 0 [N·s/m] and an "
                f"effective mass > 0 [kg]; got k = {k!r}, c = {c!r}, m = {m!r}"
            )


def contact_loop_matrix(
    contact: NormalContact,
    period: float,
    delay: int,
    k_p: float,
    g: float,
    *,
    alpha: float = 1.0,
    normal_damping: float = 0.0,
) -> np.ndarray:
    """The linear map of the loop's state over one control period (the module docstring).

    State: (δ, δ̇, F_n at the last n instants, e_f, I); F_d = 0 (the map does not depend on it).

    Args:
        contact: k, c and m of the normal (finite k).
        period: T [s] > 0.
        delay: n ≥ 1 [control periods].
        k_p: K_P [-]; g: K_I T [-]; alpha: the measurement filter's α ∈ (0, 1].
        normal_damping: D_n [N·s/m].
    """
    contact.check()
    if not (period > 0.0 and delay >= 1 and 0.0 < alpha <= 1.0):
        raise InvalidParameterError(
            f"the loop needs T > 0 [s], a delay ≥ 1 and α in (0, 1]; got T = {period!r}, "
            f"n = {delay!r}, α = {alpha!r}"
        )
    k, c, m = contact
    continuous = np.array([[0.0, 1.0, 0.0], [-k / m, -c / m, 1.0 / m], [0.0, 0.0, 0.0]])
    held = expm(continuous * period)
    A_mech, B_mech = held[:2, :2], held[:2, 2]
    size = 2 + delay + 2
    line, filtered, integral = 2, 2 + delay, 3 + delay
    # e_f⁺ = (1 − α) e_f + α F_n,(k−n);  I⁺ = I + g e_f⁺;  F_c = −K_P e_f⁺ − I⁺ − D_n δ̇
    oldest = np.zeros(size)
    oldest[line + delay - 1] = 1.0
    e_next = (1.0 - alpha) * np.eye(size)[filtered] + alpha * oldest
    i_next = np.eye(size)[integral] + g * e_next
    command = -k_p * e_next - i_next
    command[1] -= normal_damping
    step = np.zeros((size, size))
    step[:2] = A_mech @ np.eye(size)[:2] + np.outer(B_mech, command)
    step[line, 0], step[line, 1] = k, c  # F_n at this instant enters the delay line
    for j in range(1, delay):
        step[line + j, line + j - 1] = 1.0
    step[filtered] = e_next
    step[integral] = i_next
    return step


def contact_loop_radius(
    contact: NormalContact,
    period: float,
    delay: int,
    k_p: float,
    g: float,
    *,
    alpha: float = 1.0,
    normal_damping: float = 0.0,
) -> float:
    """The spectral radius [-] of :func:`contact_loop_matrix` (stable below 1); for a rigid
    contact (k = ∞) that of the rigid loop,
    :func:`~hybridctl.controllers.stability.force_loop_radius`."""
    if math.isinf(contact.stiffness):
        from hybridctl.controllers.stability import force_loop_radius

        return force_loop_radius(delay, k_p, g, alpha)
    matrix = contact_loop_matrix(
        contact, period, delay, k_p, g, alpha=alpha, normal_damping=normal_damping
    )
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def contact_loop_bound(
    contact: NormalContact,
    period: float,
    delay: int,
    k_p: float,
    *,
    alpha: float = 1.0,
    normal_damping: float = 0.0,
) -> float:
    """The largest g = K_I T [-] at which the loop stays stable (0 if K_P alone is unstable):
    a geometric scan, then bisection to 1e-9 relative.

    For a rigid contact (k = ∞) it is the rigid bound,
    :func:`~hybridctl.controllers.stability.force_loop_bound`.
    """
    if math.isinf(contact.stiffness):
        from hybridctl.controllers.stability import force_loop_bound

        return force_loop_bound(delay, "integral", alpha=alpha, k_p=k_p)

    def radius(g: float) -> float:
        return contact_loop_radius(
            contact, period, delay, k_p, g, alpha=alpha, normal_damping=normal_damping
        )

    if radius(_MARGINAL) >= 1.0:
        return 0.0
    from hybridctl.controllers.stability import stability_edge

    bracket = stability_edge(radius, np.geomspace(1e-6, 10.0, 200), 1e-9)
    return math.inf if bracket is None else bracket[0]
