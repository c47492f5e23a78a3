"""Where the camera looks: the working area of an arm, a view direction, the camera itself.

meshcat 0.3.2's orbit controls always aim at the origin of the scene, and translating
``/Cameras/default`` moves the camera but not that aim point (checked in Chromium). To look at
the working area's centre c, the drawn world (``/meshcat``, ``/Grid`` and ``/Axes``) is translated
by −c, and the camera is placed at ``distance · direction`` from the origin through
``/Cameras/default/rotated/<object>``'s ``position``. Positions read from the page must therefore be
expressed in the frame of the ``/meshcat`` node, not three.js's world frame (which also has z and
y swapped by meshcat's scene rotation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import meshcat
import numpy as np

from constraints import Constraint, Plane, Surface, SurfaceConstraint
from robots import Robot

__all__ = [
    "CAMERA_FIELD_OF_VIEW",
    "WorkingArea",
    "motion_plane_normal",
    "set_camera",
    "unit_vector",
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
    """The working area of an arm over some configurations.

    Args:
        target: the robot, or a constraint (its robot and, for a surface constraint, the
            constrained point, are used).
        configurations: (K, nq) or (nq,) configurations [rad]; the neutral one if None (or if
            none is finite). About 40 of them, evenly spread, are used.
        min_radius: smallest radius returned [m].

    Returns:
        The centre of the bounding box of the joint origins and end effector over the
        configurations, the radius of the ball about it that holds them (at least
        ``min_radius``), the arm's motion plane if it is planar, and the mean position of its
        last joint.
    """
    robot = target if isinstance(target, Robot) else target.robot
    qs = robot.neutral()[None, :] if configurations is None else np.atleast_2d(configurations)
    finite = [q for q in qs if np.isfinite(q).all()]
    finite = finite[:: max(1, len(finite) // 40)] or [robot.neutral()]
    names = [name for name in robot.joint_names if name in robot.frame_names]
    points = [robot.frame_position(q, name) for q in finite for name in [*names, robot.ee_frame]]
    if isinstance(target, SurfaceConstraint):
        points += [target.point(q) for q in finite]
    cloud = np.array(points)
    center = 0.5 * (cloud.min(axis=0) + cloud.max(axis=0))
    radius = max(float(np.linalg.norm(cloud - center, axis=1).max()), min_radius)
    normal = motion_plane_normal(robot, finite[0])
    approach = (
        np.mean([robot.frame_position(q, names[-1]) for q in finite], axis=0) if names else center
    )
    return WorkingArea(center, radius, normal, approach)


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
    joint (``area.approach``): surfaces are seen from the side the arm reaches them from.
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
        if not isinstance(surface, Plane):
            continue
        m = surface.normal
        if n is not None and abs(float(m @ n)) > 0.9:
            continue
        side = surface.value(area.approach)
        if side != 0.0 and float(direction @ m) * side < 0.0:
            direction = direction - 2.0 * float(direction @ m) * m
    return direction


def set_camera(
    vis: meshcat.Visualizer, area: WorkingArea, direction: np.ndarray, *, margin: float = 1.2
) -> None:
    """Aim the camera at the working area's centre from ``direction``, the area filling the view.

    The camera is put at distance margin · R / tan(fov / 2) from the centre; see the module
    docstring for why the drawn world, not the camera's parent node, is translated.
    """
    shift = np.eye(4)
    shift[:3, 3] = -area.center
    vis.set_transform(shift)
    vis["/Grid"].set_transform(shift)
    vis["/Axes"].set_transform(shift)
    vis["/Cameras/default"].set_transform(np.eye(4))
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", math.degrees(CAMERA_FIELD_OF_VIEW))
    offset = (
        unit_vector(np.asarray(direction, dtype=float))
        * margin
        * area.radius
        / math.tan(0.5 * CAMERA_FIELD_OF_VIEW)
    )
    # The camera's parent "rotated" turns meshcat's z-up frame into three.js's y-up frame.
    camera.set_property("position", [float(offset[0]), float(offset[2]), float(-offset[1])])
