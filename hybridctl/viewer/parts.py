"""What of a constraint the viewer draws: the surfaces of its point (and their rows of λ), and
the orientations whose held and target axes it shows as arrows.

A :class:`~constraints.SurfaceConstraint` is its point's surfaces, every row a force; a
:class:`~constraints.CombinedConstraint` (a pad held flat: the point on a table and the pad's
axis along its normal) has its point's surfaces on :attr:`~constraints.CombinedConstraint.
point_rows` and its orientation parts on the others; an orientation alone has no point. The
surfaces drawn are the point's and those the orientations read (a table the tool is held
square to without touching it).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from constraints import (
    CombinedConstraint,
    Constraint,
    OrientationConstraint,
    Surface,
    SurfaceConstraint,
)

__all__ = ["DrawnParts", "drawn_parts"]


class DrawnParts(NamedTuple):
    """The parts of a constraint the viewer draws."""

    point: SurfaceConstraint | None
    """The surfaces on the constrained point, as one constraint (None: no point)."""
    point_rows: np.ndarray
    """The rows of λ that are the point's surfaces' forces (int), in ``point``'s order."""
    orientations: tuple[OrientationConstraint, ...]
    """The orientation parts (their held and target axes are drawn)."""
    surfaces: tuple[Surface, ...]
    """Every surface to draw: the point's, then those only the orientations read."""


def drawn_parts(constraint: Constraint | None) -> DrawnParts:
    """The :class:`DrawnParts` of a constraint (none of anything for None, a robot alone)."""
    if constraint is None:
        return DrawnParts(None, np.zeros(0, dtype=int), (), ())
    if isinstance(constraint, SurfaceConstraint):
        return DrawnParts(constraint, np.arange(constraint.m), (), constraint.surfaces)
    point, rows = None, np.zeros(0, dtype=int)
    parts: tuple[Constraint, ...] = (constraint,)
    if isinstance(constraint, CombinedConstraint):
        point, rows, parts = constraint.point_surfaces(), constraint.point_rows, constraint.parts
    orientations = tuple(p for p in parts if isinstance(p, OrientationConstraint))
    surfaces = list(point.surfaces) if point is not None else []
    known = [_key(s) for s in surfaces]
    for part in orientations:
        surface = getattr(part, "surface", None)
        if isinstance(surface, Surface) and _key(surface) not in known:
            surfaces.append(surface)
            known.append(_key(surface))
    return DrawnParts(point, rows, orientations, tuple(surfaces))


def _key(surface: Surface) -> object:
    try:
        return repr(surface.describe())
    except (AttributeError, TypeError, ValueError):  # a user's implicit surface
        return id(surface)
