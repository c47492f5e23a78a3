"""The contact sign: a force written by a user is the surface's push on the tool, whichever way
φ was written and whichever side of the surface the tool is on."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_arm

from constraints import Plane, Sphere, SurfaceConstraint
from hybridctl import ScenarioError
from hybridctl.world import multiplier_to_push, push_to_multiplier, tool_sides

# the paper's arm with its tip at (cos q1 + cos(q1 + q2), sin q1 + sin(q1 + q2), 0)
TIP_AT_X_0_6 = np.array([np.arccos(0.3), -2 * np.arccos(0.3)])  # tip at (0.6, 0, 0)


def _force_on_tool(constraint, q, lam):
    """−Σ λ_i ∇φ_i at the tool point (eq. 1)."""
    x = constraint.point(q)
    return -sum(m * s.gradient(x) for m, s in zip(lam, constraint.surfaces, strict=True))


@pytest.mark.parametrize("normal", [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
@pytest.mark.parametrize("wall_x", [0.5, 0.7])  # the tool on either side of the wall
def test_a_positive_force_pushes_the_tool_away_from_the_surface(normal, wall_x):
    arm = load_arm("paper_2link")
    wall = SurfaceConstraint(arm, Plane([wall_x, 0.0, 0.0], normal))
    lam = push_to_multiplier(10.0, wall, TIP_AT_X_0_6)
    force = _force_on_tool(wall, TIP_AT_X_0_6, lam)
    away = np.sign(0.6 - wall_x)  # +x when the tool is beyond the wall
    np.testing.assert_allclose(force, [10.0 * away, 0.0, 0.0], atol=1e-12)
    sides = tool_sides(wall, TIP_AT_X_0_6)
    np.testing.assert_allclose(multiplier_to_push(lam, sides), [10.0])
    commanded = push_to_multiplier(lambda t: 2.0 * t, wall, TIP_AT_X_0_6)
    np.testing.assert_allclose(commanded(1.5), lam * 0.3)
    pull = push_to_multiplier(-4.0, wall, TIP_AT_X_0_6)
    np.testing.assert_allclose(_force_on_tool(wall, TIP_AT_X_0_6, pull), [-4.0 * away, 0, 0])


def test_a_sphere_pushes_a_tool_inside_it_towards_its_centre():
    arm = load_arm("paper_2link")
    bowl = SurfaceConstraint(arm, Sphere([0.4, 0.0, 0.0], 0.5))  # tip at 0.2 m from the centre
    lam = push_to_multiplier(5.0, bowl, TIP_AT_X_0_6)
    assert lam.tolist() == [5.0]  # φ < 0 inside: λ = +F
    force = _force_on_tool(bowl, TIP_AT_X_0_6, lam)  # ‖∇φ‖ = 0.4 there, 1 on the sphere
    np.testing.assert_allclose(force / np.linalg.norm(force), [-1.0, 0, 0], atol=1e-12)


def test_a_tool_point_on_the_surface_takes_the_side_its_normal_points_to():
    arm = load_arm("ur5")
    q = arm.neutral() + 0.2
    x = arm.frame_position(q)
    planes = SurfaceConstraint(arm, [Plane(x, [0, 0, -1]), Plane(x - [0.1, 0, 0], [1, 0, 0])])
    np.testing.assert_array_equal(tool_sides(planes, q), [1.0, 1.0])
    lam = push_to_multiplier([4.0, 3.0], planes, q)
    assert lam.tolist() == [-4.0, -3.0]
    np.testing.assert_allclose(_force_on_tool(planes, q, lam), [3.0, 0.0, -4.0], atol=1e-12)
    assert push_to_multiplier([0.0, 3.0], planes, q).tolist() == [0.0, -3.0]
    with pytest.raises(ScenarioError, match=r"^force must be a finite number or 2 of them"):
        push_to_multiplier([1.0, 2.0, 3.0], planes, q)
    with pytest.raises(ScenarioError, match=r"^\[reference\] force must be a finite number"):
        push_to_multiplier("ten", planes, q, "[reference] force")
