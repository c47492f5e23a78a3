"""Where the camera looks: the working area of an arm, a view direction, the camera itself.

meshcat 0.3.2's orbit controls always aim at the origin of the scene, and translating
``/Cameras/default`` moves the camera but not that aim point (checked in Chromium). To look at
the working area's centre c, the drawn world (``/meshcat``, ``/Grid`` and ``/Axes``) is translated
by −c, and the camera is placed at ``distance · direction`` from the origin through
``/Cameras/default/rotated/<object>``'s ``position``. Positions read from the page must therefore be
expressed in the frame of the ``/meshcat`` node, not three.js's world frame (which also has z and
y swapped by meshcat's scene rotation).

What is framed (:func:`working_area`): every frame origin of the arm (its links, joints and tool)
over the run, the constrained point, the contact region (a sphere or a pipe no larger than the
arm whole, else the part of the surface about the contact path) and the force arrows at their
longest (:class:`~hybridctl.viewer.style.SceneStyle`'s default length, on the side of the surface
the arm is on). :func:`camera_pose` is the camera this gives, :func:`view_coordinates` where a
point appears in it (the tests check that all of the above is in view, with margin).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import NamedTuple

import meshcat
import numpy as np

from constraints import Constraint, Cylinder, Plane, Sphere, Surface
from hybridctl.viewer.parts import drawn_parts
from robots import Robot

__all__ = [
    "CAMERA_FIELD_OF_VIEW",
    "CameraPose",
    "WorkingArea",
    "camera_pose",
    "framed_configurations",
    "motion_plane_normal",
    "set_camera",
    "unit_vector",
    "view_coordinates",
    "view_direction",
    "working_area",
]

CAMERA_FIELD_OF_VIEW = math.radians(40.0)
"""Vertical field of view set on the camera [rad] (meshcat's 75° distorts a close arm)."""

_EZ = np.array([0.0, 0.0, 1.0])


class WorkingArea(NamedTuple):
    """The region the camera frames and the surfaces are drawn around."""

    center: np.ndarray
    """Centre c (3,) [m]: centre of the bounding box of the arm's points."""
    radius: float
    """Radius R [m] of the ball about c that holds those points."""
    plane_normal: np.ndarray | None
    """Unit normal (3,) of the plane the arm moves in, when all its joint axes are parallel."""
    approach: np.ndarray
    """Mean position (3,) [m] of the arm's last joint: the side surfaces are looked at from."""
    view_center: np.ndarray | None = None
    """Centre (3,) [m] of the ball the camera frames (None: ``center``)."""
    view_radius: float | None = None
    """Radius [m] of that ball: the area and the force arrows at their longest (None:
    ``radius``)."""
    contact: np.ndarray | None = None
    """Mean contact point (3,) [m] (None without a surface constraint)."""

    @property
    def framed(self) -> tuple[np.ndarray, float]:
        """(centre [m], radius [m]) of the ball the camera frames."""
        if self.view_center is None or self.view_radius is None:
            return self.center, self.radius
        return self.view_center, self.view_radius


def unit_vector(vector: np.ndarray) -> np.ndarray:
    """v / ‖v‖ (v non-zero)."""
    return vector / np.linalg.norm(vector)


def motion_plane_normal(robot: Robot, q: np.ndarray | None = None) -> np.ndarray | None:
    """Unit normal of the plane a planar arm moves in, or None for a spatial arm.

    The arm is planar when all its joints are revolute about parallel axes (the angular rows of
    the end-effector Jacobian are parallel, and it has no prismatic joint). The normal's sign is
    chosen so that its largest component is positive (+z for an arm in the x–y plane).
    """
    q = robot.neutral() if q is None else q
    J6 = robot.frame_jacobian6(q)
    linear, angular = J6[:3], J6[3:]
    axes = []
    for column in range(J6.shape[1]):
        norm = float(np.linalg.norm(angular[:, column]))
        if norm < 1e-9:
            if np.linalg.norm(linear[:, column]) > 1e-9:
                return None  # a prismatic joint
            continue
        axes.append(angular[:, column] / norm)
    if not axes or any(abs(float(axes[0] @ axis)) < 1.0 - 1e-9 for axis in axes):
        return None
    normal = axes[0]
    return normal if normal[np.argmax(np.abs(normal))] > 0 else -normal


def working_area(
    target: Robot | Constraint,
    configurations: np.ndarray | None = None,
    *,
    min_radius: float = 0.25,
) -> WorkingArea:
    """The working area of an arm over some configurations (what the camera frames).

    Args:
        target: the robot, or a constraint (its robot and, for a surface constraint, the
            constrained point, its surfaces and contact forces, are used).
        configurations: (K, nq) or (nq,) configurations [rad]; the neutral one if None (or if
            none is finite). About 40 of them, evenly spread, are used.
        min_radius: smallest radius returned [m].

    Returns:
        The centre of the bounding box and the radius of the ball (at least ``min_radius``)
        that hold every frame origin of the arm (links, joints, tool) and the constrained point
        over the configurations, and the contact region of each surface: a sphere or a
        cylinder's cross-section whose radius is at most the arm's whole, otherwise (and for
        planes and other surfaces) a ball about the contact path of radius max(its spread,
        R_arm / 4); the arm's motion plane if it is planar; the mean position of its last joint;
        and the ball the camera frames, which also holds the force arrows at their longest
        (``SceneStyle().sizes(radius)``, along ∇φ towards the arm's side of each surface).
    """
    robot = target if isinstance(target, Robot) else target.robot
    qs = robot.neutral()[None, :] if configurations is None else np.atleast_2d(configurations)
    finite = [q for q in qs if np.isfinite(q).all()]
    finite = finite[:: max(1, len(finite) // 40)] or [robot.neutral()]
    names = [name for name in robot.joint_names if name in robot.frame_names]
    frames = [*robot.frame_names, robot.ee_frame]
    points = [robot.frame_position(q, name) for q in finite for name in frames]
    contacts = np.zeros((0, 3))
    point = None if isinstance(target, Robot) else drawn_parts(target).point
    if point is not None:
        contacts = np.array([point.point(q) for q in finite])
        points += list(contacts)
    cloud = np.array(points)
    arm_center, arm_radius = _enclosing([(p, 0.0) for p in cloud])
    approach = (
        np.mean([robot.frame_position(q, names[-1]) for q in finite], axis=0)
        if names
        else arm_center
    )
    balls = [(p, 0.0) for p in cloud]
    if len(contacts):
        balls += _contact_region(point.surfaces, contacts, arm_radius)  # type: ignore[union-attr]
    center, radius = _enclosing(balls)
    radius = max(radius, min_radius)
    normal = motion_plane_normal(robot, finite[0])
    if not len(contacts):
        return WorkingArea(center, radius, normal, approach)
    from hybridctl.viewer.style import SceneStyle

    longest = SceneStyle().sizes(radius)[0]
    tips = [
        (x + longest * _towards(surface, x, approach), 0.0)
        for x in contacts
        for surface in point.surfaces  # type: ignore[union-attr]
    ]
    view_center, view_radius = _enclosing(balls + tips)
    return WorkingArea(
        center,
        radius,
        normal,
        approach,
        view_center,
        max(view_radius, radius),
        contacts.mean(axis=0),
    )


def framed_configurations(q: np.ndarray, q_d: np.ndarray | None = None) -> np.ndarray:
    """The configurations a run is framed on: its configurations q (K, nq) [rad] followed by the
    finite rows of its desired configurations q_d (K', nq) [rad] (the desired path is drawn, so
    it is kept in view too). A replay frames on the run's q and q_d at its frames; a live view
    that follows a run frames, before the run, on q0 and the reference's q_d at the same frames,
    and, once the run is over, on the run's as the replay does
    (:meth:`hybridctl.viewer.LiveViewer.show_scenario`)."""
    rows = [np.atleast_2d(np.asarray(q, dtype=float))]
    if q_d is not None:
        desired = np.atleast_2d(np.asarray(q_d, dtype=float))
        rows.append(desired[np.isfinite(desired).all(axis=1)])
    return np.vstack(rows)


def _enclosing(balls: Sequence[tuple[np.ndarray, float]]) -> tuple[np.ndarray, float]:
    """Centre of the bounding box of the balls (centre, radius), and the radius of the ball
    about it that holds them all."""
    low = np.min([c - r for c, r in balls], axis=0)
    high = np.max([c + r for c, r in balls], axis=0)
    center = 0.5 * (low + high)
    return center, float(max(np.linalg.norm(c - center) + r for c, r in balls))


def _contact_region(
    surfaces: Sequence[Surface], contacts: np.ndarray, arm_radius: float
) -> list[tuple[np.ndarray, float]]:
    """The balls (centre [m], radius [m]) of the surfaces' parts that are to be in view."""
    middle = contacts.mean(axis=0)
    spread = float(np.linalg.norm(contacts - middle, axis=1).max())
    region = [(middle, max(spread, 0.25 * arm_radius))]
    for surface in surfaces:
        ball = small_part(surface, middle, arm_radius)
        if ball is not None:
            region.append(ball)
    return region


@functools.singledispatch
def small_part(
    surface: Surface, middle: np.ndarray, arm_radius: float
) -> tuple[np.ndarray, float] | None:
    """The ball (centre [m], radius [m]) of a surface small enough beside the arm to be kept
    in view whole, seen from the contacts' ``middle``; None for one that is not (this default:
    an unbounded or implicit surface). One implementation per surface type."""
    return None


@small_part.register
def _(surface: Sphere, middle: np.ndarray, arm_radius: float) -> tuple[np.ndarray, float] | None:
    if surface.radius > arm_radius:
        return None
    return surface.center.copy(), float(surface.radius)


@small_part.register
def _(surface: Cylinder, middle: np.ndarray, arm_radius: float) -> tuple[np.ndarray, float] | None:
    if surface.radius > arm_radius:
        return None
    foot = surface.point + float(surface.axis @ (middle - surface.point)) * surface.axis
    return foot, float(surface.radius)


@functools.singledispatch
def facing(surface: Surface, area: WorkingArea) -> tuple[np.ndarray, float] | None:
    """The unit normal m (3,) the camera is to stay on the arm's side of, and the side of it the
    arm is on (φ at the arm's last joint; 0: on the surface); None where the surface sets no
    side (this default: an implicit surface). One implementation per surface type."""
    return None


@facing.register
def _(surface: Plane, area: WorkingArea) -> tuple[np.ndarray, float] | None:
    return surface.normal, float(surface.value(area.approach))


def _curved_facing(
    surface: Sphere | Cylinder, area: WorkingArea
) -> tuple[np.ndarray, float] | None:
    if area.contact is None:
        return None
    m = _towards(surface, area.contact, area.approach)  # the contact's side, outward
    return (m, 1.0) if m.any() else None


facing.register(Sphere, _curved_facing)
facing.register(Cylinder, _curved_facing)


def _towards(surface: Surface, x: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Unit ∇φ(x), turned towards the side of the surface that ``side`` is on (the way the
    surface pushes a tool that comes from there)."""
    gradient = np.asarray(surface.gradient(x), dtype=float)
    norm = float(np.linalg.norm(gradient))
    if not np.isfinite(norm) or norm < 1e-12:
        return np.zeros(3)
    return gradient / norm * (1.0 if surface.value(side) >= 0.0 else -1.0)


def view_direction(
    area: WorkingArea, gravity: np.ndarray, surfaces: Sequence[Surface] = ()
) -> np.ndarray:
    """Unit direction (3,) from the working area's centre to the camera.

    * Planar arm whose plane is about horizontal in the viewer (normal within 25° of z, meshcat's
      screen-up axis): look down the normal, tilted by 22° towards the projection of gravity on
      the plane, so that "up" for the arm is up on the screen (the camera's up is always z; a
      straight view down z would leave its roll undefined).
    * Planar arm in a vertical plane: look along the normal, from about 16° above and 11° to
      the side.
    * Spatial arm: from (1, 0.7, 0.6) in a frame whose third axis is −gravity (z when gravity is
      −z), i.e. from the front right, above.

    Then, for each plane surface not parallel to the motion plane, the direction is mirrored
    across that plane if it would put the camera on the other side of it than the arm's last
    joint (``area.approach``): surfaces are seen from the side the arm reaches them from. A
    sphere or a cylinder is treated so by its tangent plane at the mean contact point: the
    contact is not looked at through the surface.
    """
    g = np.asarray(gravity, dtype=float)
    up = unit_vector(-g) if np.linalg.norm(g) > 1e-9 else _EZ
    n = area.plane_normal
    if n is not None:
        if abs(float(n @ _EZ)) > math.cos(math.radians(25.0)):
            down = g - float(g @ n) * n
            if np.linalg.norm(down) < 1e-9 * max(1.0, float(np.linalg.norm(g))):
                down = np.array([0.0, -1.0, 0.0]) - n[1] * n
            down = unit_vector(down)
            direction = n + 0.4 * down
        else:
            sideways = np.cross(n, _EZ)
            direction = n + 0.3 * _EZ + 0.2 * unit_vector(sideways)
    else:
        first = np.array([1.0, 0.0, 0.0]) - up[0] * up
        if np.linalg.norm(first) < 1e-6:
            first = np.array([0.0, 1.0, 0.0]) - up[1] * up
        first = unit_vector(first)
        direction = 1.0 * first + 0.7 * np.cross(up, first) + 0.6 * up
    direction = unit_vector(direction)
    for surface in surfaces:
        faced = facing(surface, area)
        if faced is None:
            continue
        m, side = faced
        if n is not None and abs(float(m @ n)) > 0.9:
            continue
        if side != 0.0 and float(direction @ m) * side < 0.0:
            direction = direction - 2.0 * float(direction @ m) * m
    return direction


class CameraPose(NamedTuple):
    """Where the camera is and what it looks at, in world coordinates (z up, as meshcat's)."""

    position: np.ndarray
    """The camera's position (3,) [m]."""
    target: np.ndarray
    """The point it looks at (3,) [m]: the framed ball's centre, the orbit controls' aim."""
    up: np.ndarray
    """Screen-up (3,): world z (three.js's up through meshcat's scene rotation)."""
    fov: float
    """Vertical field of view [rad]."""


def camera_pose(area: WorkingArea, direction: np.ndarray, *, margin: float = 1.2) -> CameraPose:
    """The camera that frames ``area``'s ball (:attr:`WorkingArea.framed`) from ``direction``.

    It stands at distance margin · R / tan(fov / 2) from the ball's centre c along the
    direction, looking at c: the ball's silhouette then spans 1/margin of the half-height (for
    tan(fov/2) ≪ 1), of the half-width too on a screen at least as wide as it is high.
    """
    center, radius = area.framed
    offset = (
        unit_vector(np.asarray(direction, dtype=float))
        * margin
        * radius
        / math.tan(0.5 * CAMERA_FIELD_OF_VIEW)
    )
    return CameraPose(
        center + offset, np.asarray(center, dtype=float), _EZ.copy(), CAMERA_FIELD_OF_VIEW
    )


def view_coordinates(pose: CameraPose, points: np.ndarray, aspect: float = 1.0) -> np.ndarray:
    """Where points appear on the screen: (N, 2) normalised device coordinates (x right, y up),
    inside the view where both are in [−1, 1]; NaN for a point behind the camera.

    Args:
        pose: the camera.
        points: (N, 3) world positions [m].
        aspect: the screen's width / height.
    """
    forward = unit_vector(pose.target - pose.position)
    right = unit_vector(np.cross(forward, pose.up))
    up = np.cross(right, forward)
    d = np.atleast_2d(np.asarray(points, dtype=float)) - pose.position
    depth = d @ forward
    scale = math.tan(0.5 * pose.fov)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (d @ right) / depth / (scale * aspect)
        y = (d @ up) / depth / scale
    behind = depth <= 0.0
    return np.where(behind[:, None], np.nan, np.column_stack([x, y]))


def set_camera(
    vis: meshcat.Visualizer, area: WorkingArea, direction: np.ndarray, *, margin: float = 1.2
) -> CameraPose:
    """Aim the camera at the framed ball's centre from ``direction``, the ball filling the view
    (:func:`camera_pose`), and return that camera; see the module docstring for why the drawn
    world, not the camera's parent node, is translated."""
    pose = camera_pose(area, direction, margin=margin)
    shift = np.eye(4)
    shift[:3, 3] = -pose.target
    vis.set_transform(shift)
    vis["/Grid"].set_transform(shift)
    vis["/Axes"].set_transform(shift)
    vis["/Cameras/default"].set_transform(np.eye(4))
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", math.degrees(pose.fov))
    offset = pose.position - pose.target
    # The camera's parent "rotated" turns meshcat's z-up frame into three.js's y-up frame.
    camera.set_property("position", [float(offset[0]), float(offset[2]), float(-offset[1])])
    return pose
