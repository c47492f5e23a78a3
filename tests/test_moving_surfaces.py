"""Surfaces that move: every time derivative against finite differences (the motions, the
surface's φ_t, ∇φ_t, ∂φ/∂t, ∂∇φ/∂t, ∂²φ/∂t², the constraint's ∂Φ/∂t, ∂J_Φ/∂t, ∂²Φ/∂t², J̇_Φ v
and γ), the rigid plant holding Φ(q, t) = 0 along a simulated motion, the refusals, and a short
conveyor run (examples/conveyor.py) re-evaluated independently along its log."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

import robots
from constraints import (
    AxisAlignment,
    CombinedConstraint,
    Cylinder,
    ImplicitSurface,
    InvalidConstraint,
    MovingSurface,
    MovingSurfaceConstraint,
    Plane,
    PoseTrajectory,
    Rotation,
    Sphere,
    SurfaceConstraint,
    Translation,
)
from hybridctl import SimulationOptions, UnsupportedMovingSurface, simulate
from hybridctl.controllers.base import Command, Controller, ControllerInput
from hybridctl.exceptions import InvalidParameterError
from hybridctl.integrators import semi_implicit_euler_step
from hybridctl.plant import RigidPlant
from hybridctl.plant.contact import ContactLaw, ContactPlant

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _wobble(t: float) -> tuple[np.ndarray, np.ndarray]:
    """A pose trajectory with a varying angular velocity and a curved path."""
    R = Rotation([1.0, 0.3, 0.2], 0.9, [0.1, 0.0, 0.2]).state(np.sin(t)).R
    return R, np.array([0.1 * np.sin(t), 0.05 * t * t, 0.02 * np.cos(2.0 * t)])


MOTIONS = {
    "translation": Translation([0.1, 0.02, -0.05], [0.3, -0.1, 0.2]),
    "translation-ramp": Translation([0.0, -0.1, 0.03], ramp=0.8),
    "rotation": Rotation([0.2, 0.1, 1.0], 0.7, [0.3, 0.1, 0.2]),
    "pose-differences": PoseTrajectory(_wobble),
}
SURFACES = {
    "plane": lambda: Plane([0.3, 0.1, 0.35], [0.1, 0.2, 1.0]),
    "sphere": lambda: Sphere([0.4, 0.1, 0.3], 0.25),
    "cylinder": lambda: Cylinder([0.4, 0.0, 0.3], [0.2, 1.0, 0.1], 0.3),
    "implicit": lambda: ImplicitSurface.from_expression("z - 0.35 - 0.5*x**2 - 0.2*x*y"),
}
T = 0.37
"""The time the derivatives are checked at [s] (inside the ramp of translation-ramp)."""


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


@pytest.mark.parametrize("name", MOTIONS)
def test_a_motions_rates_are_the_derivatives_of_its_pose(name):
    motion, h = MOTIONS[name], 1e-4
    state, plus, minus = motion.state(T), motion.state(T + h), motion.state(T - h)
    np.testing.assert_allclose(state.R.T @ state.R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(
        _skew(state.omega), (plus.R - minus.R) @ state.R.T / (2 * h), atol=1e-7
    )
    np.testing.assert_allclose(state.p_dot, (plus.p - minus.p) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(state.alpha, (plus.omega - minus.omega) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(state.p_ddot, (plus.p_dot - minus.p_dot) / (2 * h), atol=1e-6)


def test_a_pose_trajectory_with_given_rates_is_the_one_by_differences():
    rotation = MOTIONS["rotation"]
    given = PoseTrajectory(
        lambda t: rotation.state(t)[:2],
        velocity=lambda t: (rotation.state(t).omega, rotation.state(t).p_dot),
        acceleration=lambda t: (rotation.state(t).alpha, rotation.state(t).p_ddot),
    )
    by_differences = PoseTrajectory(lambda t: rotation.state(t)[:2])
    for field, exact, differenced in zip(
        rotation.state(T)._fields, given.state(T), by_differences.state(T), strict=True
    ):
        np.testing.assert_allclose(exact, rotation.state(T)._asdict()[field], atol=1e-15)
        np.testing.assert_allclose(differenced, exact, atol=1e-7, err_msg=field)


@pytest.mark.parametrize("surface", SURFACES)
@pytest.mark.parametrize("motion", MOTIONS)
def test_a_moving_surfaces_terms_are_its_derivatives_in_x_and_t(surface, motion):
    moving = MovingSurface(SURFACES[surface](), MOTIONS[motion])
    rng = np.random.default_rng(3)
    x, xdot, xddot = np.array([0.35, 0.12, 0.4]), rng.normal(size=3), rng.normal(size=3)

    def at(t, point=x):
        moving.time = t
        return moving.value(point), moving.gradient(point)

    h, e = 1e-5, np.eye(3)
    moving.time = T
    rates = moving.rates(x)
    body = _body(moving, x)
    assert rates.value == pytest.approx(moving.surface.value(body), abs=1e-15)
    fd_gradient = [(at(T, x + h * e[i])[0] - at(T, x - h * e[i])[0]) / (2 * h) for i in range(3)]
    np.testing.assert_allclose(rates.gradient, fd_gradient, atol=1e-8)
    fd_hessian = np.array(
        [(at(T, x + h * e[i])[1] - at(T, x - h * e[i])[1]) / (2 * h) for i in range(3)]
    )
    np.testing.assert_allclose(rates.hessian, fd_hessian.T, atol=1e-6)
    np.testing.assert_allclose(rates.phi_t, (at(T + h)[0] - at(T - h)[0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(rates.gradient_t, (at(T + h)[1] - at(T - h)[1]) / (2 * h), atol=1e-7)
    k = 1e-4
    fd_tt = (at(T + k)[0] - 2 * at(T)[0] + at(T - k)[0]) / k**2
    np.testing.assert_allclose(rates.phi_tt, fd_tt, atol=1e-6)
    # along a path x(s) = x + s ẋ + s² ẍ / 2 at t = T + s: φ̈ = ∇φᵀ ẍ + b
    along = [at(T + s, x + s * xdot + 0.5 * s * s * xddot)[0] for s in (-k, 0.0, k)]
    moving.time = T
    expected = rates.gradient @ xddot + moving.acceleration_bias(x, xdot)
    np.testing.assert_allclose((along[0] - 2 * along[1] + along[2]) / k**2, expected, atol=1e-6)


def _body(moving: MovingSurface, x: np.ndarray) -> np.ndarray:
    """y = Rᵀ(x − p), written out independently of the class."""
    state = moving.motion.state(moving.time)
    return state.R.T @ (x - state.p)


@pytest.fixture(scope="module")
def ur5():
    return robots.load("ur5")


@pytest.mark.parametrize("surface", ["plane", "sphere", "implicit"])
@pytest.mark.parametrize("motion", MOTIONS)
def test_the_constraints_time_terms_are_its_derivatives(ur5, surface, motion):
    """∂Φ/∂t, ∂J_Φ/∂t, ∂²Φ/∂t², dJ_Φ/dt, J̇_Φ v at fixed t and γ = Φ̈ − J_Φ q̈ along a motion
    (q(s), T + s), all by central differences."""
    constraint = MovingSurfaceConstraint(
        ur5, MovingSurface(SURFACES[surface](), MOTIONS[motion]), "tool0"
    )
    rng = np.random.default_rng(7)
    q = np.array([0.1, -1.9, 1.9, -1.57, -1.57, 0.2])
    v, a = rng.normal(size=6), rng.normal(size=6)

    def phi(q_, t):
        constraint.set_time(t)
        return constraint.phi(q_)

    def jacobian(q_, t):
        constraint.set_time(t)
        return constraint.jacobian(q_)

    def path(s):
        return ur5.integrate(q, s * v + 0.5 * s * s * a)

    h, k = 1e-5, 1e-4
    constraint.set_time(T)
    terms = constraint.terms(q, v)
    phi_t = constraint.phi_time_derivative(q)
    J_t = constraint.jacobian_time_partial(q)
    phi_tt = constraint.phi_second_time_derivative(q)
    dJ = constraint.jacobian_time_derivative(q, v)
    np.testing.assert_array_equal(terms.phi_t, phi_t)
    np.testing.assert_allclose(phi_t, (phi(q, T + h) - phi(q, T - h)) / (2 * h), atol=1e-9)
    np.testing.assert_allclose(J_t, (jacobian(q, T + h) - jacobian(q, T - h)) / (2 * h), atol=1e-8)
    fd_tt = (phi(q, T + k) - 2 * phi(q, T) + phi(q, T - k)) / k**2
    np.testing.assert_allclose(phi_tt, fd_tt, atol=1e-6)
    fd_dJ = (jacobian(path(h), T + h) - jacobian(path(-h), T - h)) / (2 * h)
    np.testing.assert_allclose(dJ, fd_dJ, atol=1e-8)
    fd_Jq = (jacobian(path(h), T) - jacobian(path(-h), T)) / (2 * h)  # J̇_Φ at fixed t
    np.testing.assert_allclose(terms.Jdot_v - 2 * J_t @ v - phi_tt, fd_Jq @ v, atol=1e-7)
    along = [phi(path(s), T + s) for s in (-k, 0.0, k)]
    constraint.set_time(T)
    expected = constraint.jacobian(q) @ a + terms.Jdot_v
    np.testing.assert_allclose((along[0] - 2 * along[1] + along[2]) / k**2, expected, atol=2e-6)
    rate = (phi(path(h), T + h) - phi(path(-h), T - h)) / (2 * h)
    constraint.set_time(T)
    np.testing.assert_allclose(constraint.phi_rate(q, v), rate, atol=1e-8)


def _rocking_table(ur5):
    """A table that rocks about a line through the tool point's start (∂Φ/∂t ≠ 0 there)."""
    table = Plane([0.0, 0.0, 0.389], [0.0, 0.0, 1.0])
    motion = Rotation([0.0, 1.0, 0.0], 0.4, [0.2, 0.11, 0.389])
    constraint = MovingSurfaceConstraint(ur5, MovingSurface(table, motion), "tool0")
    q = constraint.project(np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0]))
    return constraint, q


def test_the_correction_puts_the_state_on_the_moving_surface_and_its_velocity_with_it(ur5):
    constraint, q = _rocking_table(ur5)
    constraint.set_time(0.6)
    rng = np.random.default_rng(1)
    q_off, v = ur5.integrate(q, 1e-4 * rng.normal(size=6)), rng.normal(size=6)
    q_on, v_on, impulse = constraint.correct_state(q_off, v)
    assert impulse is not None
    assert np.abs(constraint.phi(q_on)).max() <= 1e-9
    assert abs(constraint.phi_rate(q_on, v_on)).max() <= 1e-9
    assert abs(constraint.phi_time_derivative(q_on)).max() > 1e-3  # the surface does move


@pytest.mark.parametrize("projection", [True, False])
def test_the_rigid_plant_holds_the_moving_surface(ur5, projection):
    """Gravity-compensated and pushed, the arm stays on the rocking table: to the correction's
    tolerance with the projection, to Baumgarte's drift without it (which the time terms in γ
    and in Φ̇ keep small)."""
    constraint, q = _rocking_table(ur5)
    plant = RigidPlant(constraint, projection=projection)
    constraint.set_time(0.0)
    v = np.zeros(6) - constraint.jacobian(q).T @ np.linalg.solve(
        constraint.jacobian(q) @ constraint.jacobian(q).T, constraint.phi_time_derivative(q)
    )
    dt, worst, worst_rate = 5e-4, 0.0, 0.0
    for step in range(400):
        t = step * dt
        tau = ur5.gravity_torques(q) + 0.5 * np.sin(3.0 * t)
        constraint.set_time(t)
        J_step = constraint.jacobian(q)
        q, v, _ = semi_implicit_euler_step(plant, t, q, v, Command(tau), None, dt)
        constraint.set_time(t + dt)
        q, v, _ = plant.correct(q, v, J_step)
        worst = max(worst, float(np.abs(constraint.phi(q)).max()))
        worst_rate = max(worst_rate, float(np.abs(constraint.phi_rate(q, v)).max()))
    if projection:
        assert worst <= 1e-9 + 1e-15 and worst_rate <= 1e-6
    else:
        assert worst <= 1e-6, worst  # 1.7e-7 measured; 1.1e-5 without the time terms in γ


def test_a_surface_constraint_refuses_a_moving_surface(ur5):
    moving = MovingSurface(Plane([0, 0, 0.389], [0, 0, 1]), Translation([0.1, 0, 0]))
    with pytest.raises(InvalidConstraint, match="MovingSurfaceConstraint"):
        SurfaceConstraint(ur5, moving, "tool0")
    with pytest.raises(InvalidConstraint, match="at least one MovingSurface"):
        MovingSurfaceConstraint(ur5, Plane([0, 0, 0.389], [0, 0, 1]), "tool0")
    held = MovingSurfaceConstraint(ur5, moving, "tool0")
    with pytest.raises(InvalidConstraint, match=r"part\(s\) \[1\] depend on time"):
        CombinedConstraint([held, AxisAlignment(ur5, "tool0", "-z", Plane([0, 0, 1], [0, 0, 1]))])


def _conveyor():
    sys.path.insert(0, str(EXAMPLES))
    try:
        return importlib.import_module("conveyor")
    finally:
        sys.path.remove(str(EXAMPLES))


class _GravityHold(Controller):
    """A Python law of one's own that does not say it takes a moving surface."""

    name = "gravity-hold"

    def __init__(self, robot: robots.Robot) -> None:
        self.robot = robot

    def compute(self, t: float, state: ControllerInput) -> Command:
        return Command(self.robot.gravity_torques(state.q))


def test_a_run_refuses_a_law_a_plant_and_a_stepper_that_cannot_take_a_moving_surface():
    scenario = _conveyor().conveyor("fnn-smc", t_end=0.02)
    constraint = scenario.constraint
    run = {"t_end": 0.01, "dt": 5e-4}
    with pytest.raises(UnsupportedMovingSurface, match=r"'gravity-hold'.*moving_surfaces"):
        simulate(scenario.plant, _GravityHold(constraint.robot), scenario.q0, scenario.v0, **run)
    rigid_contact = ContactPlant(constraint, 1.0, ContactLaw("unilateral"), 5e-4)
    with pytest.raises(UnsupportedMovingSurface, match="ContactPlant"):
        simulate(rigid_contact, scenario.controller, scenario.q0, **run)
    with pytest.raises(InvalidParameterError, match="a moving surface"):
        simulate(
            scenario.plant,
            scenario.controller,
            scenario.q0,
            scenario.v0,
            options=SimulationOptions(stepper="compiled"),
            **run,
        )


@pytest.mark.parametrize(("law", "rise"), [("hybrid-rc", 0.0), ("fnn-smc", 0.02)])
def test_the_conveyor_run_keeps_the_tool_on_the_moving_belt_and_follows_the_carried_path(law, rise):
    """A short conveyor run (object stepper), on the belt and on a belt that also rises along
    its normal (∂Φ/∂t = −0.02 m/s at speed): Φ(q(t_k), t_k) evaluated afresh on an independent
    constraint along the log, the tool on the carried circle, and the force, to the fixed
    surface's bounds (measured: 0.11 mm, 0.020 N; 0.51 mm, 0.35 N)."""
    scenario = _conveyor().conveyor(law, t_end=0.3, rise=rise)
    constraint, reference = scenario.constraint, scenario.controller.reference
    for t in np.linspace(0.0, 0.3, 31):  # the carried reference is on the belt and moves with it
        sample = reference.at(t)
        constraint.set_time(t)
        assert np.abs(constraint.phi(sample.q)).max() <= 1e-10
        assert np.abs(constraint.phi_rate(sample.q, sample.v)).max() <= 1e-8  # 2e-10 measured
    result = scenario.run()
    assert result.metadata["stepper"] == "object"
    belt = Plane([0.0, 0.0, 0.389], [0.0, 0.0, 1.0])
    motion = Translation([0.0, -0.1, rise], ramp=0.5)
    check = MovingSurfaceConstraint(scenario.constraint.robot, MovingSurface(belt, motion), "tool0")
    worst = 0.0
    for t, q in zip(result.t, result.q, strict=True):
        check.set_time(t)
        worst = max(worst, float(np.abs(check.phi(q)).max()))
    assert worst <= 1e-9 + 1e-15  # the correction's tolerance (its rounding aside)
    points = np.array([check.point(q) for q in result.q])
    assert np.linalg.norm(points - reference.point(result.t), axis=1).max() <= 1e-3
    carried = reference.point(0.3) - reference.body_path(0.3)
    np.testing.assert_allclose(carried, motion.state(0.3).p, atol=1e-6)  # the belt carried it
    assert result.force_tracking_error(0.0) <= 0.5
