r"""Contact that can let go (:mod:`hybridctl.plant.contact`), issue #11's list, on a UR5 whose tool
point rests on a horizontal table below it (φ = z − z₀, the tool above: s = +1, so the table
pushes with λ = −F_n < 0).

A small Python controller holds the arm: gravity compensation plus a commanded Cartesian force
f_cmd that the tool exerts on the table, τ = G(q) + J_x(q)ᵀ f_cmd. At rest the table's force on
the tool is then −f_cmd: f_cmd = (f_x, f_y, −F) is a push of F [N] down and a sideways pull
(f_x, f_y). Joint viscous friction makes the arm settle. A Python controller has no compiled
form, so these runs take the object path; the compiled path is compared on a shipped scenario.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from conftest import load_arm

from constraints import Plane, SurfaceConstraint
from hybridctl.controllers.base import Command, Controller, ControllerInput
from hybridctl.plant import JointFriction
from hybridctl.plant.contact import ContactLaw, ContactPlant
from hybridctl.results.result import SimulationResult
from hybridctl.scenarios import SCENARIOS
from hybridctl.simulation import SimulationOptions, simulate
from hybridctl.world.components import world_run
from hybridctl.world.spec import World

POSTURE = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
"""rad: the ur5-plane scenario's posture, the tool pointing down at the table."""
UP = np.array([0.0, 0.0, 1.0])
DT = 1e-3
"""s."""
DAMPING = JointFriction(viscous=2.0)
"""N·m·s/rad on every joint."""
MU = 0.2
STIFFNESS = 1e5
"""N/m."""


class PushController(Controller):
    """τ = G(q) + J_x(q)ᵀ f_cmd(t): gravity compensation and a Cartesian force f_cmd [N] (world
    frame) that the tool point exerts on its surroundings."""

    name = "push"

    def __init__(self, robot, force: np.ndarray | Callable[[float], np.ndarray]) -> None:
        self.robot = robot
        constant = np.asarray(force, dtype=float) if not callable(force) else None
        self.force = force if constant is None else (lambda t: constant)

    def compute(self, t: float, state: ControllerInput) -> Command:
        _, J_x = self.robot.point_position_and_jacobian(state.q)
        return Command(self.robot.gravity_torques(state.q) + J_x.T @ self.force(t))


def table(height: float = 0.0) -> tuple[SurfaceConstraint, np.ndarray]:
    """The table ``height`` [m] below the posture's tool point (> 0: the tool starts above it),
    and the posture."""
    arm = load_arm("ur5")
    x0 = arm.frame_position(POSTURE)
    return SurfaceConstraint(arm, Plane(x0 - height * UP, UP)), POSTURE.copy()


def effective_mass(constraint: SurfaceConstraint, q: np.ndarray) -> float:
    """1 / (J_Φ M⁻¹ J_Φᵀ): the tool's inertia along the normal [kg]."""
    J = constraint.jacobian(q)
    return float(1.0 / (J @ np.linalg.solve(constraint.robot.mass_matrix(q), J.T))[0, 0])


def run(plant: ContactPlant, force, q0, v0=None, t_end: float = 0.3) -> SimulationResult:
    return simulate(
        plant,
        PushController(plant.robot, force),
        q0,
        v0,
        t_end=t_end,
        dt=DT,
        options=SimulationOptions(stepper="object"),
    )


def normal_force(result: SimulationResult) -> np.ndarray:
    """F_n = contact_force · n (N,) [N]: > 0 a push."""
    return result.contact_force @ UP


def tangential_force(result: SimulationResult) -> np.ndarray:
    """F_t (N, 3) [N]: the contact force without its normal part."""
    return result.contact_force - np.outer(normal_force(result), UP)


def tool_points(result: SimulationResult) -> np.ndarray:
    robot = load_arm("ur5")
    return np.array([robot.frame_position(q) for q in result.q])


def free_flight_residual(result: SimulationResult, steps: np.ndarray) -> float:
    """max_k ‖M a_k + C v_k + G + f_k − τ_k‖_∞ / max(1, ‖τ‖_∞) on ``steps``, a_k = Δv/dt,
    with a freshly evaluated arm and no contact force."""
    robot = load_arm("ur5")
    a = np.diff(result.v, axis=0) / result.dt
    residual = [
        robot.inverse_dynamics(result.q[k], result.v[k], a[k])
        + result.friction[k]
        + result.disturbance[k]
        - result.tau[k]
        for k in steps
    ]
    return float(np.abs(residual).max() / max(1.0, np.abs(result.tau).max()))


def kinetic_energy(robot, q, v) -> float:
    return 0.5 * float(v @ robot.mass_matrix(q) @ v)


# ---------------------------------------------------------------------- 1. rigid, unilateral
def test_rigid_table_pushes_and_never_pulls(rng):
    constraint, q0 = table()
    v0 = constraint.tangent_velocity(q0, 0.05 * rng.normal(size=6))  # a sliding start
    plant = ContactPlant(constraint, 1.0, ContactLaw(), DT, friction=DAMPING)
    result = run(plant, [0.0, 0.0, -10.0], q0, v0, t_end=1.0)
    assert np.all(result.lam[:, 0] <= 0.0)  # s λ ≤ 0: a push
    assert np.all(normal_force(result) >= 0.0)
    assert result.in_contact.all()
    assert np.abs(result.phi).max() <= 1e-8
    # held, never struck: only the drift correction's tiny impulses, pushes too
    assert np.all(result.impulse <= 0.0)
    assert np.abs(result.impulse).max() <= 1e-4 * 10.0 * DT
    speed = np.linalg.norm(result.v, axis=1)
    assert speed[0] > 10 * speed[-1]  # it did move, and settled
    np.testing.assert_allclose(normal_force(result)[-100:], 10.0, rtol=5e-3)
    np.testing.assert_allclose(tangential_force(result), 0.0, atol=1e-12)  # frictionless


def test_rigid_table_lets_go_of_a_lifting_tool():
    constraint, q0 = table()
    plant = ContactPlant(constraint, 1.0, ContactLaw(), DT, friction=DAMPING)
    lift_at = 0.05  # s: 10 N down, then 5 N up
    result = run(plant, lambda t: np.array([0.0, 0.0, -10.0 if t < lift_at else 5.0]), q0)
    pressed = result.t < lift_at - 1e-9
    assert result.in_contact[pressed].all()
    np.testing.assert_allclose(normal_force(result)[pressed], 10.0, rtol=1e-6)
    free = ~result.in_contact
    assert free[~pressed].all()  # let go at the first lifting step, and never caught again
    np.testing.assert_array_equal(result.lam[free], 0.0)
    np.testing.assert_array_equal(result.contact_force[free], 0.0)
    assert not np.any(result.impulse)
    steps = np.flatnonzero(free[:-1])
    assert free_flight_residual(result, steps) <= 1e-8
    rise = result.phi[free, 0]
    assert rise[-1] > 1e-3  # m: the tool rose
    assert np.all(np.diff(rise) >= 0.0)


def approaching_state(rng, inside: bool):
    """A state on the table (or one step dt past it) moving into it, J_Φ v < 0, and the J_Φ
    the step started with."""
    constraint, q0 = table()
    robot = constraint.robot
    J0 = constraint.jacobian(q0)
    v = rng.normal(size=6)
    while abs((J0 @ v)[0]) < 0.05:  # m/s: a clear approach
        v = rng.normal(size=6)
    v *= -np.sign((J0 @ v)[0])
    q = robot.integrate(q0, DT * v) if inside else q0
    return constraint, q, v, J0


@pytest.mark.parametrize("restitution", [0.0, 0.5, 1.0])
def test_an_impact_on_the_table_never_adds_energy_and_e_1_keeps_it(restitution, rng):
    for _ in range(10):
        constraint, q, v, J_step = approaching_state(rng, inside=False)
        robot = constraint.robot
        plant = ContactPlant(constraint, 1.0, ContactLaw(restitution=restitution), DT)
        q_after, v_after, impulse = plant.correct(q, v, J_step)
        np.testing.assert_array_equal(q_after, q)  # on the table: nothing to project
        J = constraint.jacobian(q_after)
        before, after = kinetic_energy(robot, q, v), kinetic_energy(robot, q_after, v_after)
        u = -(J @ v)[0]  # approach speed δ̇ > 0
        expected = -0.5 * (1 - restitution**2) * u**2 * effective_mass(constraint, q)
        assert after - before <= 1e-12 * before
        np.testing.assert_allclose(after - before, expected, rtol=1e-9, atol=1e-12 * before)
        np.testing.assert_allclose(-(J @ v_after)[0], -restitution * u, atol=1e-12)
        assert impulse is not None and impulse[0] < 0.0  # λ's sign of a push (s λ < 0)


def impacts_after_a_step_into_the_table(rng, restitution: float):
    """The simulation's case, ten times: the step ended inside the table, so q is projected
    back and the impulse acts along the normals the step started with (J_Φ(q_k) ≠ J_Φ(q⁺)).
    Yields the state reached, the corrected one, the impulse and those normals J_0."""
    for _ in range(10):
        constraint, q, v, J_step = approaching_state(rng, inside=True)
        assert constraint.phi(q)[0] < -1e-5  # m: inside
        plant = ContactPlant(constraint, 1.0, ContactLaw(restitution=restitution), DT)
        yield constraint, q, v, *plant.correct(q, v, J_step), J_step


@pytest.mark.parametrize("restitution", [0.0, 0.5, 1.0])
def test_an_impact_after_a_step_into_the_table_reverses_the_normal_speed(restitution, rng):
    for constraint, _, v, q_after, v_after, impulse, J0 in impacts_after_a_step_into_the_table(
        rng, restitution
    ):
        assert abs(constraint.phi(q_after)[0]) <= 1e-9
        np.testing.assert_allclose((J0 @ v_after)[0], -restitution * (J0 @ v)[0], atol=1e-12)
        assert impulse is not None and impulse[0] < 0.0


@pytest.mark.parametrize("restitution", [0.0, 0.5, 1.0])
def test_an_impact_after_a_step_into_the_table_never_adds_energy(restitution, rng):
    for constraint, _, v, q_after, v_after, _, _ in impacts_after_a_step_into_the_table(
        rng, restitution
    ):
        robot = constraint.robot  # both energies at the corrected configuration
        before, after = kinetic_energy(robot, q_after, v), kinetic_energy(robot, q_after, v_after)
        assert after - before <= 1e-12 * before


def test_a_falling_tool_strikes_the_table_once_and_stays():
    constraint, q0 = table(height=2e-3)  # the tool 2 mm above the table
    plant = ContactPlant(constraint, 1.0, ContactLaw(), DT, friction=DAMPING)
    result = run(plant, [0.0, 0.0, -10.0], q0)
    struck = np.flatnonzero(result.impulse[:, 0])
    assert len(struck) == 1
    k = struck[0]
    assert result.impulse[k, 0] < 0.0  # a push
    assert not result.in_contact[: k + 1].any()  # the step that ends inside is a free one
    assert result.in_contact[k + 1 :].all()  # e = 0: it stays on the table
    assert np.abs(result.phi[k + 1 :]).max() <= 1e-8
    assert np.all(np.diff(result.phi[: k + 1, 0]) < 0.0)  # it fell all the way
    np.testing.assert_allclose(normal_force(result)[-50:], 10.0, rtol=5e-3)
    free = np.flatnonzero(~result.in_contact[:-1])
    assert free_flight_residual(result, free[free < k]) <= 1e-8


# ------------------------------------------------------------------------------ 2. compliant
def compliant_plant(
    model: str, constraint, q0, rest_force: float = 10.0, friction_coefficient: float = 0.0
):
    """k = 1e5 N/m, critically damped about the tool's effective mass at q0: c = 2√(k m)
    [N·s/m], or for Hunt–Crossley c = 2√(k m) / δ_rest [N·s/m²] (δ_rest = F/k)."""
    critical = 2.0 * np.sqrt(STIFFNESS * effective_mass(constraint, q0))
    damping = critical if model != "hunt-crossley" else critical * STIFFNESS / rest_force
    law = ContactLaw(model, STIFFNESS, damping, friction_coefficient)
    return ContactPlant(constraint, 1.0, law, DT, friction=DAMPING)


@pytest.mark.parametrize("model", ["spring-damper", "hunt-crossley"])
def test_compliant_table_sinks_by_force_over_stiffness_at_rest(model):
    constraint, q0 = table()
    plant = compliant_plant(model, constraint, q0)
    result = run(plant, [0.0, 0.0, -10.0], q0, t_end=0.5)
    assert np.all(result.lam[:, 0] <= 0.0)
    penetration = -result.phi[:, 0]
    assert penetration.max() > 1e-5  # m: it sank
    late = result.t >= 0.4
    np.testing.assert_allclose(penetration[late], -result.lam[late, 0] / STIFFNESS, rtol=0.02)
    np.testing.assert_allclose(penetration[late], 10.0 / STIFFNESS, rtol=0.02)
    np.testing.assert_allclose(normal_force(result)[late], 10.0, rtol=0.01)
    assert result.in_contact[late].all()


@pytest.mark.parametrize("model", ["spring-damper", "hunt-crossley"])
def test_compliant_table_never_pulls_a_lifting_tool(model):
    constraint, q0 = table()
    plant = compliant_plant(model, constraint, q0)
    lift_at = 0.1  # s: 10 N down, then 5 N up
    result = run(plant, lambda t: np.array([0.0, 0.0, -10.0 if t < lift_at else 5.0]), q0)
    penetration = -result.phi[:, 0]
    J_phi = np.array([constraint.jacobian(q)[0] for q in result.q])
    rate = -np.einsum("kn,kn->k", J_phi, result.v)
    if model == "spring-damper":
        law = STIFFNESS * penetration + plant.law.damping * rate
    else:
        law = penetration * (STIFFNESS + plant.law.damping * rate)
    would_pull = (penetration > 0) & (law < 0)
    assert would_pull.any()  # the separation where the unclamped law pulls was reached
    np.testing.assert_array_equal(result.lam[would_pull], 0.0)
    assert np.all(result.lam[:, 0] <= 0.0)
    assert np.all(normal_force(result) >= 0.0)
    pushing = penetration > 0
    np.testing.assert_allclose(
        -result.lam[pushing, 0], np.maximum(law[pushing], 0.0), rtol=1e-9, atol=1e-9
    )
    assert not result.in_contact[-1] and result.phi[-1, 0] > 1e-3  # left the table, rose


def test_a_groove_pushes_and_pulls_by_its_spring_damper_and_never_lets_go():
    constraint, q0 = table()
    plant = compliant_plant("groove", constraint, q0)
    lift_at = 0.15  # s: 10 N down, then 5 N up
    result = run(plant, lambda t: np.array([0.0, 0.0, -10.0 if t < lift_at else 5.0]), q0)
    penetration = -result.phi[:, 0]
    J_phi = np.array([constraint.jacobian(q)[0] for q in result.q])
    rate = -np.einsum("kn,kn->k", J_phi, result.v)
    law = STIFFNESS * penetration + plant.law.damping * rate
    np.testing.assert_allclose(-result.lam[:, 0], law, rtol=1e-9, atol=1e-9)
    assert result.in_contact.all()
    late = result.t >= 0.28
    np.testing.assert_allclose(normal_force(result)[late], -5.0, rtol=0.02)  # a pull of 5 N
    np.testing.assert_allclose(penetration[late], -5.0 / STIFFNESS, rtol=0.02)
    assert plant.contact_description().push_sign.tolist() == [0.0]  # two-sided


def test_a_groove_holds_its_friction_cone_on_a_pull():
    constraint, q0 = table(5.0 / STIFFNESS)  # the rest of a 5 N pull: the cone open at once
    plant = compliant_plant("groove", constraint, q0, friction_coefficient=MU)
    pull = lambda t: turning_pull(t) * np.array([1.0, 1.0, -0.5])  # noqa: E731
    result = run(plant, pull, q0)
    F_n, F_t = normal_force(result), np.linalg.norm(tangential_force(result), axis=1)
    assert F_n[result.t >= 0.05].max() < 0.0  # it pulls throughout
    assert np.all(F_t <= MU * np.abs(F_n) * (1 + 1e-6) + 1e-9)
    assert (F_t >= MU * np.abs(F_n) * (1 - 1e-6)).sum() > 50  # and slid on the cone
    assert slip_power(result).min() >= -1e-9


# ------------------------------------------------------------------------------- 3. friction
def friction_plant(model: str) -> ContactPlant:
    """μ = 0.2 on the rigid or the compliant (spring-damper) table; the compliant table is
    placed so that the posture is at its rest penetration under 10 N (δ = F/k), so that the
    cone is open from the first step."""
    if model == "unilateral":
        constraint, _ = table()
        law = ContactLaw(model, friction_coefficient=MU)
        return ContactPlant(constraint, 1.0, law, DT, friction=DAMPING)
    constraint, q0 = table(-10.0 / STIFFNESS)
    return compliant_plant(model, constraint, q0, friction_coefficient=MU)


def slip_velocities(result: SimulationResult) -> np.ndarray:
    """u_k = J_x(q_k) v_{k+1} without its normal part (N − 1, 3) [m/s]: the tool point's slip
    velocity after the implicit step k."""
    robot = load_arm("ur5")
    pairs = zip(result.q[:-1], result.v[1:], strict=True)
    u = np.array([robot.frame_jacobian(q) @ v for q, v in pairs])
    return u - np.outer(u @ UP, UP)


def slip_power(result: SimulationResult) -> np.ndarray:
    """P_k = −F_t,k · u_k (N − 1,) [W]: the power friction dissipates at the slip velocity
    after the implicit step."""
    return -np.einsum("ki,ki->k", tangential_force(result)[:-1], slip_velocities(result))


FRICTION_MODELS = ["unilateral", "spring-damper"]


def turning_pull(t: float) -> np.ndarray:
    """A 10 N push and a sideways pull of up to 3.4 N that turns back every 0.1 s [N]: slip
    beyond μ F_n = 2 N, and stick where it turns."""
    side = 3.0 * np.sin(2 * np.pi * t / 0.2)
    return np.array([side, 0.5 * side, -10.0])


FRICTION_CONE_MODELS = ["unilateral", "spring-damper"]


@pytest.mark.parametrize("model", FRICTION_MODELS)
def test_friction_only_dissipates(model):
    result = run(friction_plant(model), turning_pull, POSTURE.copy())
    power = slip_power(result)
    assert power.min() >= -1e-9  # W
    assert power.max() > 1e-3  # W: it did slip against the friction
    assert result.in_contact.all()
    assert result.dynamics_residual().passes(1e-6)


@pytest.mark.parametrize("model", FRICTION_CONE_MODELS)
def test_friction_stays_inside_its_cone(model):
    result = run(friction_plant(model), turning_pull, POSTURE.copy())
    F_n, F_t = normal_force(result), np.linalg.norm(tangential_force(result), axis=1)
    on_the_cone = F_t >= MU * F_n * (1 - 1e-6)
    assert on_the_cone.sum() > 50  # it slid for a while
    assert np.all(F_t <= MU * F_n * (1 + 1e-9))


@pytest.mark.parametrize("model", FRICTION_MODELS)
def test_friction_holds_a_sideways_pull_below_the_cone(model):
    result = run(friction_plant(model), [1.0, 0.0, -10.0], POSTURE.copy())  # 1 N < μ 10 N = 2 N
    x = tool_points(result)
    drift = np.linalg.norm((x - x[0])[:, :2], axis=1)
    assert drift.max() < 1e-6
    assert result.in_contact.all()
    F_t = tangential_force(result)[-50:]  # the table holds the pull: −1 N along x
    np.testing.assert_allclose(F_t, np.tile([-1.0, 0.0, 0.0], (50, 1)), atol=0.02)
    assert result.dynamics_residual().passes(1e-6)


@pytest.mark.parametrize("model", FRICTION_MODELS)
def test_friction_lets_a_pull_beyond_the_cone_slide(model):
    result = run(friction_plant(model), [3.0, 0.0, -10.0], POSTURE.copy())  # 3 N > 2 N
    x = tool_points(result)
    assert x[-1, 0] - x[0, 0] > 1e-3  # m: it slid along the pull
    speed = np.linalg.norm(np.diff(x[:, :2], axis=0), axis=1) / DT
    assert np.all(speed[5:] > 1e-4)  # m/s: and kept sliding
    assert result.in_contact.all()
    assert result.dynamics_residual().passes(1e-6)


@pytest.mark.parametrize("model", FRICTION_CONE_MODELS)
def test_sliding_friction_is_mu_times_the_normal_force(model):
    result = run(friction_plant(model), [3.0, 0.0, -10.0], POSTURE.copy())
    x = tool_points(result)
    sliding = np.linalg.norm(np.diff(x[:, :2], axis=0), axis=1) / DT > 1e-4  # m/s
    assert sliding.sum() > 250
    F_t = np.linalg.norm(tangential_force(result)[:-1], axis=1)[sliding]
    np.testing.assert_allclose(F_t, MU * normal_force(result)[:-1][sliding], rtol=0.01)
    # against the slip velocity after the step: the impulse opposes the trial slip, which turns
    # by up to ~13° in the first step from rest (anisotropic J_t A J_tᵀ), then aligns
    slip = slip_velocities(result)
    cosine = np.einsum("ki,ki->k", tangential_force(result)[:-1], slip)[sliding]
    cosine /= F_t * np.linalg.norm(slip[sliding], axis=1)
    assert cosine.max() < -0.97
    assert cosine[result.t[:-1][sliding] >= 0.05].max() < -0.9999


# ------------------------------------------------------------------ 4. compiled and object paths
@pytest.mark.parametrize(
    "contact",
    [
        {"model": "unilateral", "friction": MU},
        {"model": "compliant", "stiffness": STIFFNESS, "damping": 1e3, "friction": MU},
    ],
    ids=["unilateral", "compliant"],
)
def test_compiled_and_object_steppers_agree_on_a_contact_run(contact, tmp_path):
    scenario = SCENARIOS["ur5-plane"](t_end=0.1)
    world = World.from_table({"contact": contact})
    compiled = scenario.run(world=world, folder=tmp_path / "compiled")
    assert compiled.metadata["stepper"] == "compiled"
    pieces = world_run(world, scenario.plant, scenario.q0, scenario.dt, tmp_path, scenario.sides)
    assert isinstance(pieces.plant, ContactPlant)
    by_object = simulate(
        pieces.plant,
        scenario.controller,
        pieces.q0,
        scenario.v0,
        t_end=scenario.t_end,
        dt=scenario.dt,
        hardware=pieces.hardware,
        options=SimulationOptions(scenario.integrator, "object"),
    )
    assert by_object.metadata["stepper"] == "object"
    # pressed, and dragged (the compliant run's force loop also throws the tool off the table)
    assert compiled.in_contact.any() and normal_force(compiled).max() > 0.5  # N
    assert np.linalg.norm(tangential_force(compiled), axis=1).max() > 0.05  # N: friction
    np.testing.assert_array_equal(compiled.in_contact, by_object.in_contact)
    for name in ("q", "v", "tau", "lam", "contact_force", "impulse", "phi"):
        ours, theirs = getattr(compiled, name), getattr(by_object, name)
        scale = max(np.abs(theirs).max(), 1e-300)
        np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-12 * scale, err_msg=name)
    assert compiled.dynamics_residual().passes(1e-6)
