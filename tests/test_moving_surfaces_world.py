"""Surfaces that move, in a world: the compliant plants read how fast the surface leaves the
point (∂Φ/∂t) and slide relative to its material, a world moves a moving surface in its own
coordinates, and the conveyor runs on the realistic world's contact."""

from __future__ import annotations

import numpy as np
import pytest

import robots
from constraints import MovingSurface, MovingSurfaceConstraint, Plane
from constraints.combined import constraint_from_description
from constraints.motion import Rotation, Translation
from hybridctl.controllers.base import Command
from hybridctl.plant import CompliantPlant
from hybridctl.plant.contact import ContactLaw, ContactPlant
from hybridctl.scenarios import get_scenario
from hybridctl.world import World
from hybridctl.world.surface import moved_surface

TABLE = Plane([0.0, 0.0, 0.389], [0.0, 0.0, 1.0])
POSTURE = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
STIFFNESS, DAMPING = 1e5, 600.0


@pytest.fixture(scope="module")
def ur5():
    return robots.load("ur5")


def _pressed(ur5, motion, depth: float = 1e-4):
    """The constraint on a table carried by ``motion`` and a configuration whose tool point is
    ``depth`` [m] into it at t = 0.3 s, the arm at rest."""
    constraint = MovingSurfaceConstraint(ur5, MovingSurface(TABLE, motion), "tool0")
    constraint.set_time(0.3)
    height = constraint.point(POSTURE)[2]
    table = MovingSurface(Plane([0.0, 0.0, height + depth], [0.0, 0.0, 1.0]), motion)
    pressed = MovingSurfaceConstraint(ur5, table, "tool0")
    pressed.set_time(0.3)
    return pressed


def _zero_command(ur5) -> Command:
    return Command(np.zeros(ur5.nv))


def test_a_compliant_surface_that_rises_damps_the_rate_it_closes_in_at(ur5):
    """A table rising at w = 0.02 m/s under an arm at rest: Φ̇ = ∂Φ/∂t = −w, so λ = k Φ − c w
    (the damper resists the surface closing in), re-derived here from Φ and w alone."""
    rise = 0.02
    constraint = _pressed(ur5, Translation([0.0, 0.0, rise]))
    plant = CompliantPlant(constraint, stiffness=STIFFNESS, damping=DAMPING)
    evaluation = plant.evaluate(0.3, POSTURE, np.zeros(ur5.nv), _zero_command(ur5), None)
    phi = constraint.phi(POSTURE)[0]
    np.testing.assert_allclose(constraint.phi_time_derivative(POSTURE), [-rise], atol=1e-12)
    np.testing.assert_allclose(evaluation.lam, [STIFFNESS * phi - DAMPING * rise], rtol=1e-12)
    resting = _pressed(ur5, Translation([0.0, 0.0, 0.0]))
    at_rest = CompliantPlant(resting, stiffness=STIFFNESS, damping=DAMPING)
    still = at_rest.evaluate(0.3, POSTURE, np.zeros(ur5.nv), _zero_command(ur5), None)
    np.testing.assert_allclose(still.lam, STIFFNESS * resting.phi(POSTURE), rtol=1e-12)


def test_a_belt_under_a_tool_at_rest_drags_it_along_its_motion(ur5):
    """Friction opposes the slip relative to the belt's material: a belt moving at 0.1 m/s along
    −y under a tool at rest slides past it, so its friction on the tool points along −y, at
    μ F_n (a slip: the stick impulse exceeds the cone). Galileo's check: the same tool sliding
    at 0.1 m/s along +y on the table at rest feels the same force. (A short step, so that the
    arm's own acceleration over it leaves the slip as given.)"""
    mu, dt = 0.3, 1e-7
    law = ContactLaw("spring-damper", STIFFNESS, DAMPING, mu)
    belt = ContactPlant(_pressed(ur5, Translation([0.0, -0.1, 0.0])), 1.0, law, dt)
    dragged = belt.evaluate(0.3, POSTURE, np.zeros(ur5.nv), _zero_command(ur5), None)
    normal = -dragged.lam[0]  # the push along +z (λ = −F_n on the outward side)
    assert normal > 5.0 and dragged.in_contact
    friction = dragged.contact_force - np.array([0.0, 0.0, normal])
    assert friction[1] < 0.0 and abs(friction[0]) <= 1e-6 * normal
    assert np.linalg.norm(friction) == pytest.approx(mu * normal, rel=1e-9)
    table = _pressed(ur5, Translation([0.0, 0.0, 0.0]))
    sliding = np.linalg.pinv(ur5.frame_jacobian(POSTURE, "tool0")) @ [0.0, 0.1, 0.0]
    fixed = ContactPlant(table, 1.0, law, dt)
    slid = fixed.evaluate(0.3, POSTURE, sliding, _zero_command(ur5), None)
    np.testing.assert_allclose(slid.contact_force, dragged.contact_force, rtol=1e-6, atol=1e-7)


def test_a_world_moves_a_moving_surface_in_its_own_coordinates():
    """A turntable's top (a plane carried by a rotation) offset by 2 mm along its normal and
    tilted: the surface at rest is moved as a fixed one is, and the motion is kept."""
    turn = Rotation([0.0, 0.0, 1.0], 0.2, [0.35, 0.0, 0.0])
    moving = MovingSurface(TABLE, turn)
    anchor = np.array([0.35, 0.1, 0.389])
    true = moved_surface(moving, 2e-3, 0.01, anchor=anchor)
    expected = moved_surface(TABLE, 2e-3, 0.01, anchor=anchor)
    assert isinstance(true, MovingSurface) and true.motion is turn
    assert true.surface.describe() == expected.describe()


def test_a_moving_constraint_is_rebuilt_from_its_description(ur5):
    constraint = MovingSurfaceConstraint(
        ur5, MovingSurface(TABLE, Translation([0.0, -0.1, 0.0], ramp=0.5)), "tool0"
    )
    rebuilt = constraint_from_description(ur5, constraint.describe())
    assert isinstance(rebuilt, MovingSurfaceConstraint)
    for t in (0.0, 0.7):
        constraint.set_time(t)
        rebuilt.set_time(t)
        np.testing.assert_allclose(rebuilt.phi(POSTURE), constraint.phi(POSTURE), atol=1e-15)


def test_the_conveyor_holds_its_belt_in_the_realistic_world():
    """The shipped conveyor on the realistic world's one-sided compliant contact with μ = 0.2,
    a sampled sensor and 1 kHz control: in contact once touched, the tool on the carried circle
    and the push on its reference (3 s: 0.13 mm and 0.028 N RMS, `hybridctl run conveyor
    --world realistic`)."""
    scenario = get_scenario("conveyor", t_end=0.6)
    result = scenario.run(world=World.preset("realistic"))
    assert result.metadata["plant"]["kind"] == "contact"
    touched = int(np.argmax(result.in_contact))  # the world's table is 2 mm off: approached
    assert result.t[touched] <= 0.05 and result.in_contact[touched:].all()
    window = result.window(0.3)
    assert np.sqrt(np.mean(result.tool_point_errors(window) ** 2)) <= 1e-3
    assert result.force_rms_error(0.3) <= 0.5


def test_mujoco_refuses_a_moving_surface_by_name(ur5):
    pytest.importorskip("mujoco")
    from hybridctl.plant.mujoco import MujocoPlant
    from hybridctl.plant.mujoco_model import MujocoModelError

    belt = _pressed(ur5, Translation([0.0, -0.1, 0.0]))
    with pytest.raises(MujocoModelError, match=r"geoms at rest.*MovingSurfaceConstraint"):
        MujocoPlant(belt)
