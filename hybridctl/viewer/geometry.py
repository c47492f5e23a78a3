r"""Shapes of a viewer scene: surfaces (primitives or triangle meshes) and force arrows.

Contact force. The equation of motion is :math:`M \dot v + h = τ − J_Φ^T λ` with
:math:`J_{Φ,i} = ∇φ_i(x)^T J_x`, so surface i exerts on the constrained point the task-space force

.. math:: f_i = −λ_i \, ∇φ_i(x) \quad [N]

(‖∇φ‖ = 1 on the library's analytic surfaces). Its arrow starts at x, points along
:math:`f_i`, and is :math:`‖f_i‖ / k_f` long (``SceneStyle.force_scale`` :math:`k_f` [N/m]),
clipped to ``force_max_length`` so that the force spikes of a rank loss stay in the picture.

Implicit surfaces are meshed by scikit-image's marching cubes: φ is sampled on a regular grid
over the surface's ``bounds`` (or a cube around the working area) and the zero level set is
triangulated with vertices interpolated linearly on the cell edges (error O(h²) for cell size h).
"""

from __future__ import annotations

import functools
import logging
from typing import Any, NamedTuple

import meshcat.geometry as mg
import numpy as np
from skimage.measure import marching_cubes

from constraints import Cylinder, MovingSurface, Plane, Sphere, Surface, SurfaceConstraint
from constraints.exceptions import InvalidSurface
from hybridctl.exceptions import InvalidParameterError
from hybridctl.viewer.framing import WorkingArea, unit_vector
from hybridctl.viewer.style import SceneStyle

__all__ = [
    "ContactForce",
    "Placement",
    "SurfaceGeometry",
    "arrow_placements",
    "contact_forces",
    "direction_arrow",
    "implicit_surface_mesh",
    "motion_placement",
    "rotation_taking",
    "surface_geometry",
]

logger = logging.getLogger(__name__)

_HIDDEN_SCALE = 1e-6
"""Scale given to an arrow with no force: invisible, but still a regular transform."""


class Placement(NamedTuple):
    """Pose and scale of a scene node: x_world = position + rotation @ (scale * x_local)."""

    position: np.ndarray
    """(3,) [m]."""
    rotation: np.ndarray
    """(3, 3)."""
    scale: np.ndarray
    """(3,), per local axis."""

    def matrix(self) -> np.ndarray:
        """Homogeneous transform (4, 4) including the scale."""
        T = np.eye(4)
        T[:3, :3] = self.rotation * self.scale
        T[:3, 3] = self.position
        return T


class ContactForce(NamedTuple):
    """Force that one surface exerts on the constrained point."""

    point: np.ndarray
    """Application point x (3,) [m]."""
    force: np.ndarray
    """f = −λ ∇φ(x) (3,) [N]."""


class SurfaceGeometry(NamedTuple):
    """What is drawn for one surface."""

    geometry: Any
    """A meshcat geometry (Box, Sphere, Cylinder or TriangularMeshGeometry)."""
    placement: Placement
    """Where it goes."""


def rotation_taking(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) of least angle that takes the unit vector a to the unit vector b."""
    a, b = unit_vector(np.asarray(a, dtype=float)), unit_vector(np.asarray(b, dtype=float))
    c = float(a @ b)
    if c < -1.0 + 1e-12:
        # Half turn about any axis orthogonal to a.
        axis = unit_vector(np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0]))
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    v = np.cross(a, b)
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


_EY = np.array([0.0, 1.0, 0.0])
_EZ = np.array([0.0, 0.0, 1.0])


def implicit_surface_mesh(
    surface: Surface, bounds: tuple[np.ndarray, np.ndarray], resolution: int = 28
) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of φ = 0 inside an axis-aligned box, by marching cubes.

    Args:
        surface: any surface (only ``value`` is called, (resolution + 1)³ times at most).
        bounds: ((xmin, ymin, zmin), (xmax, ymax, zmax)) [m].
        resolution: cells along the longest side of the box (cells are cubes).

    Returns:
        vertices (V, 3) [m] and faces (F, 3); empty arrays if φ does not change sign in the box.
        Points where φ raises :class:`~constraints.exceptions.InvalidSurface` are left out.
    """
    low, high = (np.asarray(b, dtype=float) for b in bounds)
    extent = high - low
    if extent.shape != (3,) or not (extent > 0).all():
        raise InvalidParameterError(f"bounds must be (min, max) with min < max; got {bounds!r}")
    step = float(extent.max()) / resolution
    counts = np.maximum(np.ceil(extent / step).astype(int), 1) + 1
    spacing = extent / (counts - 1)
    axes = [low[i] + spacing[i] * np.arange(counts[i]) for i in range(3)]
    values = np.empty(tuple(counts))
    for index in np.ndindex(*values.shape):
        x = np.array([axes[0][index[0]], axes[1][index[1]], axes[2][index[2]]])
        try:
            values[index] = surface.value(x)
        except InvalidSurface:
            values[index] = np.nan
    finite = np.isfinite(values)
    if not finite.any() or values[finite].min() >= 0.0 or values[finite].max() <= 0.0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    # undefined points count as far outside, so that no spurious sheet is drawn through them
    filled = np.where(finite, values, np.abs(values[finite]).max() + 1.0)
    # scikit-image's default winding makes the faces' normals point towards φ > 0 (tested)
    vertices, faces, _, _ = marching_cubes(filled, level=0.0, spacing=tuple(spacing))
    return vertices + low, faces.astype(np.int64)


_IDENTITY = Placement(np.zeros(3), np.eye(3), np.ones(3))


@functools.singledispatch
def surface_geometry(surface: Surface, area: WorkingArea, style: SceneStyle) -> SurfaceGeometry:
    """Geometry and placement drawn for a surface around the working area, one implementation
    per surface type (register one for a new type).

    A plane becomes a thin square box centred at the point of the plane closest to the centre c
    of the working area, laid on the side of the plane away from the arm's last joint (for a
    planar arm and a plane across its plane of motion, a band R/2 high about their line of
    intersection); a sphere a sphere; a cylinder a finite cylinder centred at the point of its
    axis closest to c; any other surface (this default) a triangle mesh over its ``bounds``
    (when it has them) or the cube of side 2R about c.
    """
    c, R = area.center, area.radius
    bounds = getattr(surface, "bounds", None)
    if bounds is None:
        bounds = (c - R, c + R)
    vertices, faces = implicit_surface_mesh(surface, bounds, style.implicit_resolution)
    if len(faces) == 0:
        logger.warning(
            "surface %r does not cross the box %s–%s: nothing drawn for it",
            surface.describe(),
            np.round(bounds[0], 3).tolist(),
            np.round(bounds[1], 3).tolist(),
        )
    return SurfaceGeometry(mg.TriangularMeshGeometry(vertices, faces), _IDENTITY)


@surface_geometry.register
def _(surface: MovingSurface, area: WorkingArea, style: SceneStyle) -> SurfaceGeometry:
    """The surface at rest, drawn around the working area taken into the surface's own
    coordinates at t = 0; the scene carries it with :func:`motion_placement` at each time."""
    pose = surface.motion.state(0.0)

    def body(x: np.ndarray | None) -> np.ndarray | None:
        return None if x is None else pose.R.T @ (np.asarray(x, dtype=float) - pose.p)

    plane_normal = None if area.plane_normal is None else pose.R.T @ area.plane_normal
    at_rest = area._replace(
        center=body(area.center),
        approach=body(area.approach),
        plane_normal=plane_normal,
        view_center=body(area.view_center),
        contact=body(area.contact),
    )
    return surface_geometry(surface.surface, at_rest, style)


def motion_placement(surface: Surface, t: float) -> Placement:
    """Where a surface's own coordinates are in the world at time t [s]: T(t) = (R, p) of a
    :class:`~constraints.MovingSurface`'s motion, the identity for a surface at rest."""
    if not isinstance(surface, MovingSurface):
        return _IDENTITY
    pose = surface.motion.state(t)
    return Placement(pose.p.copy(), pose.R.copy(), np.ones(3))


@surface_geometry.register
def _(surface: Plane, area: WorkingArea, style: SceneStyle) -> SurfaceGeometry:
    c, R = area.center, area.radius
    m = surface.normal
    size = style.plane_size if style.plane_size is not None else 2.0 * R
    side = 1.0 if surface.value(area.approach) >= 0.0 else -1.0
    position = c - surface.value(c) * m - side * 0.5 * style.plane_thickness * m
    rotation = rotation_taking(_EZ, m)
    lengths = [size, size, style.plane_thickness]
    plane_of_motion = area.plane_normal
    if plane_of_motion is not None and abs(float(m @ plane_of_motion)) < 0.9:
        # A planar arm only meets the plane along a line: draw a band of height R/2 about it.
        u = unit_vector(np.cross(plane_of_motion, m))
        rotation = np.column_stack([u, np.cross(m, u), m])
        lengths = [size, 0.5 * R, style.plane_thickness]
    return SurfaceGeometry(
        mg.Box(lengths), _IDENTITY._replace(position=position, rotation=rotation)
    )


@surface_geometry.register
def _(surface: Sphere, area: WorkingArea, style: SceneStyle) -> SurfaceGeometry:
    return SurfaceGeometry(
        mg.Sphere(surface.radius), _IDENTITY._replace(position=surface.center.copy())
    )


@surface_geometry.register
def _(surface: Cylinder, area: WorkingArea, style: SceneStyle) -> SurfaceGeometry:
    a = surface.axis
    length = style.cylinder_length if style.cylinder_length is not None else 2.0 * area.radius
    foot = surface.point + float(a @ (area.center - surface.point)) * a
    geometry = mg.Cylinder(length, surface.radius)  # meshcat cylinders run along local y
    return SurfaceGeometry(
        geometry, _IDENTITY._replace(position=foot, rotation=rotation_taking(_EY, a))
    )


def contact_forces(
    constraint: SurfaceConstraint, q: np.ndarray, lam: np.ndarray
) -> list[ContactForce]:
    """The force f_i = −λ_i ∇φ_i(x(q)) [N] of each surface at the constrained point x(q)."""
    x = constraint.point(q)
    lam = np.asarray(lam, dtype=float).reshape(-1)
    return [
        ContactForce(x, -float(lam_i) * np.asarray(surface.gradient(x), dtype=float))
        for surface, lam_i in zip(constraint.surfaces, lam, strict=True)
    ]


def direction_arrow(
    start: np.ndarray, vector: np.ndarray, radius: float
) -> tuple[Placement, Placement]:
    """Placements of the unit shaft cylinder and unit cone of an arrow from ``start`` (3,) [m]
    along ``vector`` (3,) [m] (its length), shaft radius ``radius`` [m] (the cone as in
    :func:`arrow_placements`); hidden where the vector is zero or not finite."""
    start, vector = np.asarray(start, dtype=float), np.asarray(vector, dtype=float)
    length = float(np.linalg.norm(vector))
    if not np.isfinite(length) or length < 1e-9 or not np.isfinite(start).all():
        hidden = Placement(np.nan_to_num(start), np.eye(3), np.full(3, _HIDDEN_SCALE))
        return hidden, hidden
    d = vector / length
    R = rotation_taking(_EY, d)
    head = min(0.35 * length, 5.0 * radius)
    shaft = length - head
    return (
        Placement(start + 0.5 * shaft * d, R, np.array([radius, shaft, radius])),
        Placement(
            start + (shaft + 0.5 * head) * d, R, np.array([2.2 * radius, head, 2.2 * radius])
        ),
    )


def arrow_placements(
    contact: ContactForce, style: SceneStyle, area: WorkingArea
) -> tuple[Placement, Placement]:
    """Placements of the unit shaft cylinder and unit cone that draw a contact force.

    The arrow starts at the contact point and points along f; its length is ‖f‖ / k_f [m],
    clipped to the style's maximum; the cone is min(0.35 L, 5 r) long with radius 2.2 r for
    shaft radius r. A zero or non-finite force gives a hidden (vanishing) arrow.
    Both unit shapes are meshcat cylinders: height 1 along local y, centred at the origin.
    """
    max_length, radius, _ = style.sizes(area.radius)
    magnitude = float(np.linalg.norm(contact.force))
    length = min(magnitude / style.force_scale, max_length) if np.isfinite(magnitude) else 0.0
    if length < 1e-9 or not np.isfinite(contact.point).all():
        hidden = Placement(np.nan_to_num(contact.point), np.eye(3), np.full(3, _HIDDEN_SCALE))
        return hidden, hidden
    d = contact.force / magnitude
    R = rotation_taking(_EY, d)
    head = min(0.35 * length, 5.0 * radius)
    shaft = length - head
    shaft_placement = Placement(
        contact.point + 0.5 * shaft * d, R, np.array([radius, shaft, radius])
    )
    head_radius = 2.2 * radius
    head_placement = Placement(
        contact.point + (shaft + 0.5 * head) * d, R, np.array([head_radius, head, head_radius])
    )
    return shaft_placement, head_placement
