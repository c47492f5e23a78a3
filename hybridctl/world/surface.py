r"""The true surfaces: the nominal ones moved along their normal and tilted.

Each surface is moved by its offset o along ∇φ and tilted by θ about an axis â (right-handed):

- :class:`~constraints.Plane` (point p, normal n̂): p → p + o n̂, then n̂ → R(â, θ) n̂, about the
  axis through the moved point; â is the tilt axis projected onto the plane.
- :class:`~constraints.Sphere` (centre c): c → c + o u, u = ∇φ/‖∇φ‖ at the anchor (the tool's
  contact point), so that the surface near the tool moves by o along its normal. No tilt.
- :class:`~constraints.Cylinder` (point p, axis â_c): p → p + o u (u as for the sphere), then
  â_c → R(â, θ) â_c about the line through the moved point along â, â projected onto the plane
  normal to â_c.
- :class:`~constraints.ImplicitSurface`: φ'(x) = φ(x − o u) (u as for the sphere). No tilt.
- :class:`~constraints.MovingSurface`: its surface at rest moved as above, in the surface's own
  coordinates at t = 0, and carried by the same motion.

The tilt axis is the world's ``tilt_axis`` (world x by default, world y where x is within 1e-6 of
the direction it is projected along). A surface that is neither moved nor tilted is the nominal
object itself.
"""

from __future__ import annotations

import functools
import re
from typing import Any, NamedTuple

import numpy as np

from constraints import Cylinder, ImplicitSurface, MovingSurface, Plane, Sphere, Surface
from hybridctl.world.exceptions import WorldError

__all__ = ["Move", "moved", "moved_surface", "rotation"]


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """R(â, θ) (3, 3): the right-handed rotation by ``angle`` [rad] about the unit ``axis``."""
    a = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def _tilt_axis(normal: np.ndarray, requested: Any, index: int) -> np.ndarray:
    """The tilt axis ``requested`` (or world x, else y) projected onto the plane ⟂ ``normal``."""
    candidates = (
        [np.asarray(requested, dtype=float)]
        if requested is not None
        else [np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])]
    )
    for candidate in candidates:
        direction = candidate / np.linalg.norm(candidate)
        projected = direction - float(direction @ normal) * normal
        if np.linalg.norm(projected) > 1e-6:
            return projected / np.linalg.norm(projected)
    raise WorldError(
        "world.surface.tilt_axis",
        f"{list(candidates[0])} is along the direction surface #{index + 1} is tilted about "
        f"({normal.round(6).tolist()}), so it gives no axis to tilt about",
        "give a direction with a component across it",
    )


def _normal_at(surface: Surface, anchor: np.ndarray | None, index: int) -> np.ndarray:
    if anchor is None:
        raise WorldError(
            "world.surface.offset",
            f"surface #{index + 1} ({type(surface).__name__}) is moved along its normal at the "
            "tool's contact point, and no contact point was given",
            "pass q (the start configuration) to realise()",
        )
    gradient = surface.gradient(anchor)
    norm = float(np.linalg.norm(gradient))
    if norm < 1e-12:
        raise WorldError(
            "world.surface.offset",
            f"∇φ of surface #{index + 1} vanishes at the contact point {anchor.tolist()}",
            "give a start configuration whose tool point is not at the surface's centre",
        )
    return gradient / norm


def moved_surface(
    surface: Surface,
    offset: float,
    tilt: float,
    *,
    tilt_axis: Any = None,
    anchor: np.ndarray | None = None,
    index: int = 0,
) -> Surface:
    """The true surface: ``surface`` moved by ``offset`` [m] and tilted by ``tilt`` [rad]
    (module docstring).

    Args:
        surface: the nominal surface.
        offset: o [m] along ∇φ.
        tilt: θ [rad].
        tilt_axis: the requested tilt axis (3,), world x when None.
        anchor: the tool's contact point (3,) [m], where a curved surface's normal is taken.
        index: the surface's index, for messages.

    Raises:
        WorldError: a tilt of a sphere or implicit surface, or an offset of a curved surface
            without an anchor.
    """
    if offset == 0.0 and tilt == 0.0:
        return surface
    return moved(surface, offset, tilt, Move(tilt_axis, anchor, index))


class Move(NamedTuple):
    """Where a surface is moved from and about what (:func:`moved`)."""

    tilt_axis: Any
    """The requested tilt axis (3,), world x when None."""
    anchor: np.ndarray | None
    """The tool's contact point (3,) [m], where a curved surface's normal is taken."""
    index: int
    """The surface's index, for messages."""

    def normal(self, surface: Surface, offset: float) -> np.ndarray:
        """u = ∇φ/‖∇φ‖ at the anchor (zeros where the offset is 0)."""
        return np.zeros(3) if offset == 0.0 else _normal_at(surface, self.anchor, self.index)

    def refuse_tilt(self, surface: Surface, tilt: float) -> None:
        """A surface without an axis cannot be tilted."""
        if tilt != 0.0:
            raise WorldError(
                "world.surface.tilt",
                f"surface #{self.index + 1} is a {type(surface).__name__}, which has no axis to "
                "tilt",
                "tilt applies to planes and cylinders; give 0 for it",
            )


@functools.singledispatch
def moved(surface: Surface, offset: float, tilt: float, move: Move) -> Surface:
    """``surface`` moved by ``offset`` [m] along its normal and tilted by ``tilt`` [rad], one
    implementation per surface type (the module docstring; register one for a new type).

    Raises:
        WorldError: the type cannot be moved (this default), or not as asked.
    """
    move.refuse_tilt(surface, tilt)
    raise WorldError(
        "world.surface.offset",
        f"surface #{move.index + 1} is a {type(surface).__name__}, which cannot be moved",
        "offsets apply to Plane, Sphere, Cylinder and ImplicitSurface; give 0 for it",
    )


@moved.register
def _(surface: Plane, offset: float, tilt: float, move: Move) -> Surface:
    point = surface.point + offset * surface.normal
    if tilt == 0.0:
        return Plane(point, surface.normal)
    axis = _tilt_axis(surface.normal, move.tilt_axis, move.index)
    return Plane(point, rotation(axis, tilt) @ surface.normal)


@moved.register
def _(surface: Sphere, offset: float, tilt: float, move: Move) -> Surface:
    move.refuse_tilt(surface, tilt)
    return Sphere(surface.center + offset * move.normal(surface, offset), surface.radius)


@moved.register
def _(surface: Cylinder, offset: float, tilt: float, move: Move) -> Surface:
    point = surface.point + offset * move.normal(surface, offset)
    direction = surface.axis
    if tilt != 0.0:
        direction = rotation(_tilt_axis(surface.axis, move.tilt_axis, move.index), tilt) @ direction
    return Cylinder(point, direction, surface.radius)


@moved.register
def _(surface: ImplicitSurface, offset: float, tilt: float, move: Move) -> Surface:
    move.refuse_tilt(surface, tilt)
    return _translated(surface, offset * move.normal(surface, offset))


@moved.register
def _(surface: MovingSurface, offset: float, tilt: float, move: Move) -> Surface:
    """The surface at rest moved in its own coordinates (the anchor and the tilt axis taken
    there at t = 0), carried by the same motion."""
    pose = surface.motion.state(0.0)
    axis = None if move.tilt_axis is None else pose.R.T @ np.asarray(move.tilt_axis, dtype=float)
    anchor = None if move.anchor is None else pose.R.T @ (move.anchor - pose.p)
    at_rest = moved(surface.surface, offset, tilt, Move(axis, anchor, move.index))
    return MovingSurface(at_rest, surface.motion)


_COORDINATE = re.compile(r"\b([xyz])\b")
"""A coordinate of an expression's text (the parser's only names besides its functions)."""


def _translated(surface: ImplicitSurface, shift: np.ndarray) -> ImplicitSurface:
    """φ'(x) = φ(x − shift), with the same derivatives taken at x − shift; an expression's
    text has each coordinate replaced by (x − shift_x) …, so that the moved surface is an
    expression too (saved as text, rebuilt from a run's metadata)."""
    shift = np.asarray(shift, dtype=float)
    bounds = None
    if surface.bounds is not None:
        bounds = (surface.bounds[0] + shift, surface.bounds[1] + shift)
    name = f"{surface.name} moved by {np.round(shift, 9).tolist()} m"
    if surface.expression is not None:
        by = dict(zip("xyz", shift.tolist(), strict=True))
        text = _COORDINATE.sub(lambda c: f"({c[1]} - ({by[c[1]]!r}))", surface.expression)
        moved = ImplicitSurface.from_expression(text, name=name, bounds=bounds)
        moved.flat = surface.flat
        return moved
    moved = ImplicitSurface(
        lambda x: surface.value(np.asarray(x) - shift),
        lambda x: surface.gradient(np.asarray(x) - shift),
        lambda x: surface.hessian(np.asarray(x) - shift),
        name=name,
        bounds=bounds,
    )
    moved.flat = surface.flat
    return moved
