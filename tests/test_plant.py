"""The plant: λ against Pinocchio's KKT routine, conservation, drift, singular crossing, contact."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_arm
from scipy.integrate import solve_ivp

from constraints import Plane, Sphere, SurfaceConstraint
from hybridctl import InitialStateError, SimulationDiverged
from hybridctl.controllers import Command, OpenLoopController
from hybridctl.hardware import Hardware, SampledForceSensor
from hybridctl.plant import CompliantPlant, JointFriction, RigidPlant
from hybridctl.results.result import SimulationResult
from hybridctl.scenarios.paper import paper_constraint as paper_wall
from hybridctl.scenarios.paper import paper_scenario
from hybridctl.simulation import SimulationOptions, simulate


def ur5_on(kind: str, rng):
    arm = load_arm("ur5")
    q0 = arm.random_configuration(rng)
    x0 = arm.frame_position(q0)
    surface = Plane(x0, [0.2, 0.3, 1.0]) if kind == "plane" else Sphere(x0 - [0, 0, 0.3], 0.3)
    constraint = SurfaceConstraint(arm, surface)
    return arm, constraint, constraint.project(q0)


@pytest.mark.parametrize("kind", ["plane", "sphere"])
def test_lambda_and_acceleration_match_pinocchio_kkt(kind, rng):
    arm, constraint, q_on = ur5_on(kind, rng)
    friction = JointFriction(0.3, 0.2)
    kkt = RigidPlant(constraint, friction, formulation="kkt", baumgarte=(0.0, 0.0))
    reduced = RigidPlant(constraint, friction, formulation="reduced")
    data = arm.model.createData()
    for trial in range(20):
        # arbitrary states for the KKT form; on-manifold tangent states for both
        q = (
            arm.random_configuration(rng)
            if trial % 2
            else arm.integrate(q_on, 0.01 * rng.normal(size=6))
        )
        q = q if trial % 2 else constraint.project(q)
        v = rng.normal(size=6) if trial % 2 else constraint.tangent_velocity(q, rng.normal(size=6))
        tau = 10 * rng.normal(size=6)
        J, gamma = constraint.jacobian(q), constraint.jacobian_dot_times_v(q, v)
        a_ref = pin.forwardDynamics(arm.model, data, q, v, tau - friction(v), J, gamma, 0.0)
        lam_ref = -data.lambda_c  # Pinocchio: M a + b = τ + Jᵀλ_c; ours: M a + b + Jᵀλ = τ
        plants = (kkt,) if trial % 2 else (kkt, reduced)
        for plant in plants:
            evaluation = plant.evaluate(0.0, q, v, Command(tau), np.zeros(1))
            np.testing.assert_allclose(evaluation.lam, lam_ref, atol=1e-8, rtol=0)
            np.testing.assert_allclose(evaluation.a, a_ref, atol=1e-8)


def test_ideal_sensor_solves_the_force_loop_jointly(rng):
    _, constraint, q = ur5_on("plane", rng)
    v = constraint.tangent_velocity(q, rng.normal(size=6))
    plant = RigidPlant(constraint)
    J = constraint.jacobian(q)
    A = 10.0
    command = Command(5 * rng.normal(size=6), force_feedback=-A * J.T)
    joint = plant.evaluate(0.0, q, v, command, None)
    # the torque applied uses the very λ it produces
    np.testing.assert_allclose(joint.tau, command.tau - A * J.T @ joint.lam, atol=1e-10)
    again = plant.evaluate(0.0, q, v, command, joint.lam)
    np.testing.assert_allclose(again.lam, joint.lam, atol=1e-8)
    # and e_λ = δ / (1 + A): δ the multiplier of the feedback-free torque
    free = plant.evaluate(0.0, q, v, Command(command.tau), None)
    np.testing.assert_allclose(joint.lam, free.lam / (1 + A), atol=1e-9)


def energy(arm, result):
    return np.array(
        [
            arm.kinetic_energy(q, v) + arm.potential_energy(q)
            for q, v in zip(result.q, result.v, strict=True)
        ]
    )


def test_passive_motion_conserves_energy_and_drift_correction_matters(rng):
    arm, constraint, q = ur5_on("sphere", rng)
    v = constraint.tangent_velocity(q, rng.normal(size=6))
    passive = OpenLoopController(6)
    rk4 = SimulationOptions(integrator="rk4")
    corrected = simulate(RigidPlant(constraint), passive, q, v, t_end=5.0, dt=1e-3, options=rk4)
    E = energy(arm, corrected)
    assert np.abs(E - E[0]).max() <= 1e-5 * max(1.0, abs(E[0]))  # stated tolerance: 1e-5 J
    assert corrected.max_constraint_violation() <= 1e-8
    uncorrected = simulate(
        RigidPlant(constraint, baumgarte=(0.0, 0.0), projection=False),
        passive,
        q,
        v,
        t_end=5.0,
        dt=1e-3,
        options=rk4,
    )
    assert uncorrected.max_constraint_violation() > 1e-8
    assert uncorrected.max_constraint_violation() > 100 * corrected.max_constraint_violation()


def paper_reduced_ode(tau):
    """The paper's 1-DoF reduced model on q2 = π − 2 q1, from the closed form (not Pinocchio)."""

    def rhs(t, y):
        q1, v1 = y
        q = np.array([q1, np.pi - 2 * q1])
        v = np.array([v1, -2 * v1])
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        M = np.array([[3 + 2 * c2, 1 + c2], [1 + c2, 1.0]])
        G = 9.8 * np.array([np.cos(q.sum()) + 2 * np.cos(q[0]), np.cos(q.sum())])
        Cv = np.array([-s2 * v[1] * (2 * v[0] + v[1]), s2 * v[0] ** 2])
        L = np.array([1.0, -2.0])
        return [v1, L @ (tau - Cv - G) / (L @ M @ L)]

    return rhs


@pytest.mark.parametrize("formulation", ["kkt", "reduced"])
def test_paper_arm_matches_the_reduced_coordinate_model(formulation):
    wall = paper_wall()
    tau = np.array([30.0, 4.0])
    q0 = np.array([0.8, np.pi - 1.6])
    result = simulate(
        RigidPlant(wall, formulation=formulation),
        OpenLoopController(2, lambda t: tau),
        q0,
        t_end=0.4,
        dt=1e-3,
        options=SimulationOptions(integrator="rk4"),
    )
    assert np.abs(result.q[:, 0]).min() > 0.1  # away from the singular crossing
    ode = solve_ivp(
        paper_reduced_ode(tau), (0, 0.4), [0.8, 0.0], t_eval=result.t, rtol=1e-11, atol=1e-12
    )
    np.testing.assert_allclose(result.q[:, 0], ode.y[0], atol=1e-8)
    np.testing.assert_allclose(result.q[:, 1], np.pi - 2 * ode.y[0], atol=1e-8)
    np.testing.assert_allclose(result.v[:, 0], ode.y[1], atol=1e-6)


def test_paper_arm_crosses_the_singular_point_finitely_and_stays_on_its_branch():
    wall = paper_wall()
    q0 = np.array([0.05, np.pi - 0.1])
    v0 = np.array([-1.0, 2.0])
    result = simulate(
        RigidPlant(wall, formulation="reduced"),
        OpenLoopController(2, lambda t: np.zeros(2)),
        q0,
        v0,
        t_end=0.2,
        dt=1e-4,
    )
    assert result.is_finite()
    assert result.q[:, 0].min() < -0.05 < 0.05 <= result.q[:, 0].max()  # crossed q1 = 0
    np.testing.assert_allclose(result.q[:, 1], np.pi - 2 * result.q[:, 0], atol=1e-9)
    assert result.max_constraint_violation() <= 1e-10
    assert result.dynamics_residual(wall).passes(1e-6)


def test_paper_start_at_the_bifurcation_follows_the_hinted_branch():
    result = paper_scenario(t_end=0.1).run(progress=False)
    assert result.rank_deficient[0] and result.is_finite()
    np.testing.assert_allclose(result.q[:, 1], np.pi - 2 * result.q[:, 0], atol=1e-9)


def test_compliant_contact_tends_to_the_rigid_force(rng):
    _, constraint, q = ur5_on("sphere", rng)
    v = constraint.tangent_velocity(q, rng.normal(size=6))
    torque = OpenLoopController(6, lambda t: np.array([10, 5, 3, 1, 0.5, 0.2]) * np.sin(3 * t))
    rigid = simulate(RigidPlant(constraint), torque, q, v, t_end=0.3, dt=1e-4)
    errors = []
    for stiffness in (1e3, 1e4, 1e5, 1e6):
        damping = 2 * 0.7 * np.sqrt(stiffness)
        soft = simulate(
            CompliantPlant(constraint, stiffness, damping), torque, q, v, t_end=0.3, dt=1e-4
        )
        late = rigid.t > 0.1
        errors.append(np.abs(soft.lam[late, 0] - rigid.lam[late, 0]).max())
        assert soft.max_constraint_violation() > 0  # the contact is only approximately held
    assert errors[0] > errors[1] > errors[2] > errors[3]
    assert errors[3] < 0.05 * np.abs(rigid.lam).max()


def test_dynamics_residual_is_small_on_logs_and_large_on_a_corrupted_log(tmp_path, rng):
    _, constraint, q = ur5_on("sphere", rng)
    v = constraint.tangent_velocity(q, rng.normal(size=6))
    plant = RigidPlant(constraint, JointFriction(0.4, 0.2))
    result = simulate(
        plant, OpenLoopController(6, lambda t: 5 * np.sin(t) * np.ones(6)), q, v, t_end=0.2, dt=1e-4
    )
    assert result.dynamics_residual().passes(1e-6)  # model rebuilt from the metadata only
    result.save(tmp_path / "run")
    loaded = SimulationResult.load(tmp_path / "run")
    for name in ("t", "q", "v", "tau", "lam", "phi", "friction"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(result, name))
    assert loaded.metadata["plant"]["kind"] == "rigid" and loaded.dt == 1e-4
    assert loaded.dynamics_residual().passes(1e-6)
    loaded.tau[len(loaded.t) // 2] += 1.0  # one corrupted torque sample
    corrupted = loaded.dynamics_residual()
    assert not corrupted.passes(1e-3) and corrupted.max_abs > 0.9


def test_initial_state_off_the_constraint_is_refused(rng):
    arm, constraint, q = ur5_on("plane", rng)
    with pytest.raises(InitialStateError, match="off the constraint"):
        simulate(
            RigidPlant(constraint),
            OpenLoopController(6),
            arm.integrate(q, 0.1 * np.ones(6)),
            t_end=0.01,
            dt=1e-3,
        )
    with pytest.raises(InitialStateError, match="crosses the constraint"):
        simulate(RigidPlant(constraint), OpenLoopController(6), q, np.ones(6), t_end=0.01, dt=1e-3)


def test_runaway_simulation_stops_with_a_message(rng):
    _, constraint, q = ur5_on("plane", rng)
    huge = OpenLoopController(6, lambda t: 1e7 * np.ones(6))
    with pytest.raises(SimulationDiverged, match="diverged at t ="):
        simulate(RigidPlant(constraint), huge, q, t_end=1.0, dt=1e-3)


def test_sampled_sensor_with_the_papers_force_gain_stops_with_an_explanation():
    scenario = paper_scenario(t_end=1.0, sensor="sampled")
    assert isinstance(scenario.sensor, SampledForceSensor)
    with pytest.raises(SimulationDiverged, match="A_λ > 1") as info:
        simulate(
            scenario.plant,
            scenario.controller,
            scenario.q0,
            t_end=1.0,
            dt=1e-4,
            hardware=Hardware(sensor=scenario.sensor),
        )
    assert "docs/paper-notes.md item 4" in str(info.value)
