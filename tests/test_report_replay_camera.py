"""The replay's camera frames the whole arm and the contact region: every frame origin of the arm
(links, joints, tool), the contact point, the surface about it and the force arrow at its longest
are inside the view frustum, with margin (computed, no browser)."""

from __future__ import annotations

import numpy as np
import pytest

import robots
from constraints import Plane, Sphere, SurfaceConstraint
from hybridctl.viewer.framing import camera_pose, view_coordinates, view_direction, working_area
from hybridctl.viewer.geometry import arrow_placements, contact_forces
from hybridctl.viewer.style import SceneStyle

MARGIN = 0.9
"""Largest |normalised device coordinate| accepted: 10 % of the half-screen is left free."""

SCARA = """<robot name="scara">
  <link name="base"/><link name="column"/><link name="arm1"/><link name="arm2"/>
  <link name="quill"/><link name="tool0"/>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="column"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.6" effort="100" velocity="1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="column"/><child link="arm1"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100"
    velocity="3"/></joint>
  <joint name="elbow" type="revolute"><parent link="arm1"/><child link="arm2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100"
    velocity="3"/></joint>
  <joint name="quill" type="prismatic"><parent link="arm2"/><child link="quill"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="0" upper="0.4" effort="100"
    velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="quill"/><child link="tool0"/>
    <origin xyz="0 0 -0.2"/></joint>
</robot>"""
"""The SCARA of tests/test_arms_limits.py (massless links are enough for kinematics)."""


def _talos_on_a_sphere(tmp_path):
    """TALOS's left arm, its gripper on top of a ball of radius 0.3 m hanging below it."""
    arm = robots.load(
        "talos_arm", ee_frame="gripper_left_motor_double_link", locked_joints=["gripper_left_joint"]
    )
    q = arm.integrate(arm.neutral(), np.array([0.3, 0.2, 0.0, -0.8, 0.0, 0.0]))
    ball = Sphere(arm.frame_position(q) - [0.0, 0.0, 0.3], 0.3)
    return SurfaceConstraint(arm, ball), q


def _scara_at_a_wall(tmp_path):
    """The SCARA stretched out along x, its tool on a vertical wall facing the arm's side."""
    path = tmp_path / "scara.urdf"
    path.write_text(SCARA)
    arm = robots.load(path)
    q = np.array([0.1, 0.0, 0.0, 0.1])
    normal = np.array([np.cos(np.radians(-30.0)), np.sin(np.radians(-30.0)), 0.0])
    return SurfaceConstraint(arm, Plane(arm.frame_position(q), normal)), q


def _shown(constraint, q, push):
    """The points that must be in view, and the camera of a replay of q."""
    area = working_area(constraint, q[None, :])
    direction = view_direction(area, constraint.robot.gravity, constraint.surfaces)
    pose = camera_pose(area, direction)
    arm = constraint.robot
    points = [arm.frame_position(q, name) for name in arm.frame_names]
    points.append(constraint.point(q))
    # the arm's side s of each surface (where its last joint is; on it: the side ∇φ points to,
    # as hybridctl.world.sign takes it): a push F is λ = −s F
    sides = np.array([1.0 if s.value(area.approach) >= 0.0 else -1.0 for s in constraint.surfaces])
    for contact in contact_forces(constraint, q, -sides * push):
        _, head = arrow_placements(contact, SceneStyle(), area)
        direction_of_force = contact.force / np.linalg.norm(contact.force)
        points.append(head.position + 0.5 * head.scale[1] * direction_of_force)  # its tip
    return pose, np.array(points), area


@pytest.mark.parametrize(
    "scene, push",
    [(_talos_on_a_sphere, 5.0), (_scara_at_a_wall, 1e3)],  # 1 kN: the arrow at its longest
    ids=["talos-sphere", "scara-wall"],
)
def test_the_camera_frames_every_link_origin_the_contact_and_the_force_arrow(scene, push, tmp_path):
    constraint, q = scene(tmp_path)
    pose, points, _ = _shown(constraint, q, push)
    screen = view_coordinates(pose, points)
    assert np.isfinite(screen).all(), "a point is behind the camera"
    assert np.abs(screen).max() <= MARGIN, np.abs(screen).max(axis=1).round(2).tolist()


def test_the_ball_the_arm_touches_is_in_view_and_the_contact_not_at_the_edge(tmp_path):
    constraint, q = _talos_on_a_sphere(tmp_path)
    pose, _, _ = _shown(constraint, q, 5.0)
    ball = constraint.surfaces[0]
    forward = (pose.target - pose.position) / np.linalg.norm(pose.target - pose.position)
    right = np.cross(forward, pose.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    silhouette = [
        ball.center + sign * ball.radius * axis for axis in (right, up) for sign in (1, -1)
    ]
    assert np.abs(view_coordinates(pose, np.array(silhouette))).max() <= MARGIN
    contact = view_coordinates(pose, constraint.point(q)[None, :])[0]
    assert np.abs(contact).max() <= 0.6  # well inside, not at the bottom edge
    assert forward @ (constraint.point(q) - ball.center) < 0.0  # seen from the contact's side


def test_view_coordinates_of_the_camera_axes():
    """The target is at the centre of the screen; a point at the edge of the vertical field of
    view is at y = ±1; points behind the camera have none."""
    from hybridctl.viewer.framing import CAMERA_FIELD_OF_VIEW, CameraPose

    pose = CameraPose(np.array([2.0, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]),
                      CAMERA_FIELD_OF_VIEW)  # fmt: skip
    edge = 2.0 * np.tan(0.5 * CAMERA_FIELD_OF_VIEW)
    screen = view_coordinates(pose, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, edge], [3.0, 0, 0]]))
    np.testing.assert_allclose(screen[0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(screen[1], [0.0, 1.0], atol=1e-12)
    assert np.isnan(screen[2]).all()
