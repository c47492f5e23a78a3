r"""The contact sign, stated once: a force a user writes is the push of the surface on the tool.

With eq. (1), :math:`M \ddot q + C \dot q + G + f + d + J_Φ^T λ = τ`, the surface acts on the
constrained point with :math:`−λ ∇φ(x)` (∇φ has unit length on the shipped surfaces, so λ is a
force [N]). Which way is "out of the surface" depends on the side the tool is on, not on how φ
was written: the *outward normal* is the unit normal on the tool's side,

.. math:: n_{out} = s\, ∇φ / ‖∇φ‖, \qquad s = \operatorname{sign} φ(x(q_{posture})),

read from a configuration of the tool (a scenario's posture); where the tool point lies on the
surface (|φ| ≤ :data:`SIDE_TOLERANCE`) the side is the one ∇φ points to (s = +1: the normal as
written, e.g. a plane's ``normal``, is taken as outward). A push F > 0 along n_out is then

.. math:: −λ ∇φ = F\, n_{out} \iff λ = −s F,

so a table below the tool (φ = z − h, the tool above: s = +1) pushes with λ < 0, and a sphere
pushing a tool inside it (φ < 0 there: s = −1) with λ > 0. A force F < 0 is a pull, which only
a bilateral constraint can exert.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from constraints import CombinedConstraint, Constraint
from hybridctl.exceptions import ScenarioError

__all__ = ["SIDE_TOLERANCE", "multiplier_to_push", "push_to_multiplier", "tool_sides"]

SIDE_TOLERANCE = 1e-6
"""|φ(x(q))| [m] at or below which the tool point counts as on a surface: its side is then the
one ∇φ points to."""


def tool_sides(constraint: Constraint, q: np.ndarray) -> np.ndarray:
    """s_i (m,): −1 where the tool point at q is on the side of surface i that ∇φ_i points away
    from (φ_i < −:data:`SIDE_TOLERANCE`), +1 elsewhere (on the side ∇φ_i points to, or on the
    surface; and on a row that is not a surface's, a combined constraint's orientation row)."""
    rows, sides = _surface_rows(constraint), np.ones(constraint.m)
    sides[rows] = np.where(constraint.phi(q)[rows] < -SIDE_TOLERANCE, -1.0, 1.0)
    return sides


def push_to_multiplier(
    force: Any,
    constraint: Constraint,
    q: np.ndarray,
    where: str = "force",
) -> np.ndarray | Callable[[float], np.ndarray]:
    """λ_d = −s F: the multiplier of a push F of each surface on the tool (module docstring).

    Args:
        force: F [N], one number for every surface or one per surface (m,), or a function of
            t [s] returning them; > 0 pushes the tool out of the surface, < 0 pulls it.
        constraint: the surfaces; or a combined constraint of the tool point's surfaces and
            orientation rows (:func:`~constraints.tool_point`), whose λ_d is 0 on the
            orientation rows (no torque about the tool's axes) unless ``force`` gives all m.
        q: a configuration of the tool on its side of the surfaces (a scenario's posture) (nq,).
        where: the key named in error messages.

    Returns:
        λ_d (m,) [N], or a function of t returning it for a callable ``force``.

    Raises:
        ScenarioError: ``force`` is not finite numbers, one or m of them.
    """
    sides = tool_sides(constraint, q)
    m, rows = constraint.m, _surface_rows(constraint)
    if callable(force):
        if rows.size == m:
            return lambda t: -sides * np.asarray(force(t), dtype=float)
        return lambda t: -sides * _on_rows(np.asarray(force(t), dtype=float), rows, m)
    try:
        values = np.atleast_1d(np.asarray(force, dtype=float))
    except (TypeError, ValueError):
        values = np.full(0, np.nan)
    if values.ndim != 1 or values.size not in (1, rows.size, m) or not np.isfinite(values).all():
        raise ScenarioError(
            f"{where} must be a finite number or {rows.size} of them (one per surface), the "
            f"push of each surface on the tool [N]; got {force!r}"
        )
    values = _on_rows(values, rows, m)
    return np.where(values == 0.0, 0.0, -sides * values)


def _on_rows(values: np.ndarray, rows: np.ndarray, m: int) -> np.ndarray:
    """Pushes (1 or one per surface row, or m) as m values, 0 on the rows off the surfaces."""
    if values.size == m:
        return values.astype(float)
    spread = np.zeros(m)
    spread[rows] = np.broadcast_to(values, (rows.size,))
    return spread


def _surface_rows(constraint: Constraint) -> np.ndarray:
    """The rows of a constraint that are its tool point's surfaces' (all rows, but for a
    combined constraint's orientation rows)."""
    if isinstance(constraint, CombinedConstraint) and constraint.point_surfaces() is not None:
        return constraint.point_rows
    return np.arange(constraint.m)


def multiplier_to_push(lam: np.ndarray, sides: np.ndarray) -> np.ndarray:
    """F = −s λ (…, m) [N]: the push of each surface on the tool from multipliers λ (…, m) in
    the sign of eq. (1), with the tool's sides s (m,) from :func:`tool_sides`."""
    return -np.asarray(sides, dtype=float) * np.asarray(lam, dtype=float)
