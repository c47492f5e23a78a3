"""A task-space reference on a combined constraint: the pattern is drawn on the point's
surface, and every sample of the inverse kinematics holds the point on the pattern and the
orientation rows at zero, checked against the arm's frame rotation directly."""

from __future__ import annotations

import numpy as np
import pytest

import robots
from constraints import (
    AxisAlignment,
    CombinedConstraint,
    FixedAxis,
    InvalidConstraint,
    Plane,
    Sphere,
    SurfaceConstraint,
)
from hybridctl.references import Raster, Spiral
from hybridctl.references.task_space import TaskSpaceReference

POSTURE = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
"""ur5-plane's posture [rad]: tool0's z axis points down into the table."""


@pytest.fixture(scope="module")
def arm() -> robots.Robot:
    return robots.load("ur5")


def _angle_to(axis: np.ndarray, direction: np.ndarray) -> float:
    cosine = axis @ direction / (np.linalg.norm(axis) * np.linalg.norm(direction))
    return float(np.arccos(np.clip(cosine, -1.0, 1.0)))


def test_a_raster_under_a_pad_held_flat_holds_the_point_and_the_axis(arm) -> None:
    table = Plane(point=[0.0, 0.0, 0.389], normal=[0.0, 0.0, 1.0])
    pad = CombinedConstraint(
        [SurfaceConstraint(arm, table, "tool0"), AxisAlignment(arm, "tool0", "-z", table)]
    )
    raster = Raster(table, [0.35, 0.11, 0.389], 0.04, 0.01, 0.01, 0.1)
    reference = TaskSpaceReference(pad, raster, [-10.0, 0.0, 0.0], posture=POSTURE, t_end=0.3)
    assert list(reference.tool.surfaces) == [table]
    for q, x_d in zip(reference.configurations, reference.points, strict=True):
        assert np.abs(pad.phi(q)).max() <= 1e-10
        assert np.linalg.norm(arm.frame_position(q, "tool0") - x_d) <= 1e-9
        tool_z = arm.frame_placement(q, "tool0")[:3, 2]
        assert _angle_to(-tool_z, table.gradient(x_d)) <= 1e-9
    on_pattern = np.array([raster(t) for t in reference.times])
    assert np.abs(on_pattern - reference.points).max() <= 1e-9
    sample = reference.at(0.2)
    assert sample.lam.shape == (3,)
    assert np.abs(pad.phi(sample.q)).max() <= 1e-6  # the splines between samples


def test_a_spiral_on_a_sphere_with_a_probe_held_normal(arm) -> None:
    ball = Sphere(center=[0.35, 0.11, 0.15], radius=0.24)
    probe = CombinedConstraint(
        [SurfaceConstraint(arm, ball, "tool0"), AxisAlignment(arm, "tool0", "-z", ball)]
    )
    spiral = Spiral(ball, [0.35, 0.11, 0.39], 0.0, 0.02, 0.01, 0.1)
    reference = TaskSpaceReference(probe, spiral, [-5.0, 0.0, 0.0], posture=POSTURE, t_end=0.3)
    for q, x_d in zip(reference.configurations, reference.points, strict=True):
        assert abs(ball.value(x_d)) <= 1e-12
        assert np.abs(probe.phi(q)).max() <= 1e-10
        tool_z = arm.frame_placement(q, "tool0")[:3, 2]
        assert _angle_to(-tool_z, ball.gradient(x_d)) <= 1e-9


def test_an_orientation_without_a_point_on_a_surface_is_refused(arm) -> None:
    down = FixedAxis(arm, "tool0", "z", [0.0, 0.0, -1.0])
    table = Plane(point=[0.0, 0.0, 0.389], normal=[0.0, 0.0, 1.0])
    with pytest.raises(InvalidConstraint, match="holds no point on a surface"):
        TaskSpaceReference(
            CombinedConstraint([down]),
            Raster(table, [0.35, 0.11, 0.389], 0.04, 0.01, 0.01, 0.1),
            [0.0, 0.0],
            posture=POSTURE,
            t_end=0.3,
        )
