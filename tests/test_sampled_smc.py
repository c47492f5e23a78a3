"""The sampled-data reduced-order law (fnn-smc-sampled, its ablation smc-sampled), its force
channel and the force loop's stability on a compliant contact: properties of each piece, the
discrete bound against simulation, and short runs in the realistic world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from constraints.kernels import particular_solution
from hybridctl.controllers.contact_stability import (
    NormalContact,
    contact_loop_bound,
    contact_loop_matrix,
    contact_loop_radius,
)
from hybridctl.controllers.fnn_smc_sampled import (
    SampledSMCController,
    SampledSMCGains,
    branch_hold,
    place_rules,
    reference_shift,
    sampled_smc_command,
    tangent_directions,
)
from hybridctl.controllers.force_channel import (
    ForceChannelLaw,
    ForceChannelMemory,
    force_channel_command,
    position_force_correction,
)
from hybridctl.controllers.force_loop import ForceLoopLaw
from hybridctl.controllers.stability import force_loop_bound
from hybridctl.exceptions import InvalidParameterError
from hybridctl.scenarios import get_scenario
from hybridctl.studies.metrics import comparison_metrics
from hybridctl.world import World
from hybridctl.world.presets import PRESETS

AT_REST = np.zeros(1)
"""∂Φ/∂t of a surface at rest."""


# ------------------------------------------------------------------- the contact's discrete loop
@pytest.mark.parametrize("delay", [1, 2, 3])
@pytest.mark.parametrize("k_p", [0.0, 0.25])
def test_a_stiff_contact_tends_to_the_rigid_loop_one_period_later(delay, k_p):
    """k → ∞: F_n follows F_c within the period, read one period later than on the rigid model
    (whose λ answers the command within the step): the bound is the rigid one at n + 1."""
    stiff = NormalContact(1e10, 2.0 * math.sqrt(1e10 * 2.0), 2.0)
    bound = contact_loop_bound(stiff, 1e-3, delay, k_p)
    assert bound == pytest.approx(force_loop_bound(delay + 1, "integral", k_p=k_p), rel=1e-4)


def test_the_realistic_contact_lowers_the_bound_and_the_rigid_sizing_is_near_it():
    """The realistic world's table (k = 1e5 N/m, c = 1000 N·s/m, the UR5's 3.46 kg, 1 kHz,
    delay 2): the bound on K_I T is half the rigid one, and the rigid rule's quarter of the rigid
    bound leaves a spectral radius of 0.93 (the figure issue 21 reports as 0.91–0.93)."""
    contact = NormalContact(1e5, 1000.0, 3.46)
    bound = contact_loop_bound(contact, 1e-3, 2, 0.25)
    rigid = force_loop_bound(2, "integral", k_p=0.25)
    assert 0.4 < bound / rigid < 0.6
    radius = contact_loop_radius(contact, 1e-3, 2, 0.25, 0.25 * rigid)
    assert 0.9 < radius < 0.95


def test_the_loop_matrix_is_the_recursion_it_describes():
    """Iterating the matrix is the sampled loop simulated step by step (exact ZOH of the
    mass–spring–damper, the delay line, the filter and the PI)."""
    contact, period, delay = NormalContact(2e4, 150.0, 1.5), 1e-3, 2
    k_p, g, alpha, damping = 0.2, 0.1, 0.6, 30.0
    A = contact_loop_matrix(contact, period, delay, k_p, g, alpha=alpha, normal_damping=damping)
    x0 = np.array([1e-4, -2e-3, 0.5, 0.3, 0.1, -0.2])
    k, c, m = contact
    sub = 2000
    h = period / sub
    delta, rate = x0[0], x0[1]
    line, filtered, integral = list(x0[2 : 2 + delay]), x0[2 + delay], x0[3 + delay]
    for _ in range(5):
        filtered += alpha * (line[-1] - filtered)
        integral += g * filtered
        command = -k_p * filtered - integral - damping * rate
        line = [k * delta + c * rate, *line[:-1]]
        for _ in range(sub):  # the continuous mass under the held command (RK2)
            a1 = (command - k * delta - c * rate) / m
            mid_d, mid_r = delta + 0.5 * h * rate, rate + 0.5 * h * a1
            a2 = (command - k * mid_d - c * mid_r) / m
            delta, rate = delta + h * mid_r, rate + h * a2
        x0 = A @ x0
    np.testing.assert_allclose(x0[:2], [delta, rate], rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(x0[2 : 2 + delay], line, rtol=1e-6)
    np.testing.assert_allclose(x0[2 + delay :], [filtered, integral], rtol=1e-9)


def test_a_contact_without_mass_is_refused():
    with pytest.raises(InvalidParameterError, match="effective mass > 0"):
        contact_loop_bound(NormalContact(1e5, 100.0, 0.0), 1e-3, 1, 0.25)


# ------------------------------------------------------------------------------ force channel
def _channel(push_sign=-1.0, k_i=100.0):
    loop = ForceLoopLaw(np.array([0.25]), np.array([k_i]), 0.0, 50.0)
    law = ForceChannelLaw(loop, np.array([push_sign]), 2.0, 0.25, 2.0, 20.0, 0.005, 0.0)
    return law, ForceChannelMemory.zeros(1)


def _arm_state(seed=3):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(4, 4))
    M = A @ A.T + 4 * np.eye(4)
    J = rng.normal(size=(1, 4))
    return M, J, rng.normal(size=4)


def test_the_preload_keeps_a_one_sided_reference_a_push():
    law, memory = _channel()
    M, J, v = _arm_state()
    lam = force_channel_command(
        law, memory, np.array([-5.0]), np.array([+3.0]), J, M, 0 * v, AT_REST, 0.0
    )
    # λ_d = +3 would pull (push sign −1): asked for −P = −2 N, corrected by the measured −5 N
    assert lam[0] == pytest.approx(-2.0 - 0.25 * (-5.0 + 2.0))


def test_near_a_rank_loss_the_channels_normal_mass_is_floored():
    """J_Φ → 0 (the paper's fold): out of contact the approach servo's W⁻¹ (J v − s_p v_a) would
    grow as 1/‖J‖²; with the floor W ≥ 1/(10 m_n) it is the servo of a 10 m_n mass, and the
    regular case is untouched (its W is above the floor)."""
    M, J, v = _arm_state()
    law, memory = _channel()
    mass = 2.0
    floored = law._replace(mobility_floor=1.0 / (10.0 * mass))
    folded = 1e-9 * J
    unbounded = force_channel_command(
        law, memory, np.zeros(1), np.array([-10.0]), folded, M, v, AT_REST, 0.0
    )
    memory.reset()
    bounded = force_channel_command(
        floored, memory, np.zeros(1), np.array([-10.0]), folded, M, v, AT_REST, 0.0
    )
    assert abs(unbounded[0]) > 1e12
    approach = 20.0 * (folded[0] @ v + 0.005) * 10.0 * mass  # k_n (J v − s_p v_a) · 10 m_n
    proportional = 0.25 * (0.0 - (-10.0))  # K_P (λ_meas − λ_ref), the integral still 0
    assert bounded[0] == pytest.approx(-10.0 - proportional - approach, rel=1e-6)
    memory.reset()
    regular = force_channel_command(
        floored, memory, np.array([-9.0]), np.array([-10.0]), J, M, v, AT_REST, 0.0
    )
    memory.reset()
    plain = force_channel_command(
        law, memory, np.array([-9.0]), np.array([-10.0]), J, M, v, AT_REST, 0.0
    )
    assert regular[0] == plain[0]


def test_out_of_contact_the_channel_approaches_and_its_integral_holds_the_missing_push():
    """No measured force: the command pushes toward the surface (λ of the push sign, more so
    the faster the tool leaves), and the integral grows in the push direction while the tool
    leaves, the force error does not drive it."""
    law, memory = _channel()
    M, J, _ = _arm_state()
    leaving = np.linalg.pinv(J)[:, 0] * 0.01  # φ̇ = +0.01 m/s: away (push sign −1: side +1)
    first = force_channel_command(
        law, memory, np.zeros(1), np.array([-10.0]), J, M, leaving, AT_REST, 0.0
    )
    second = force_channel_command(
        law, memory, np.zeros(1), np.array([-10.0]), J, M, leaving, AT_REST, 1e-3
    )
    assert memory.contact[0] == 0.0
    assert first[0] < -10.0 and second[0] < first[0]
    assert memory.loop.integral[0] > 0.0  # u = … + I is subtracted: a push of sign −1


def test_off_the_surface_a_position_force_law_moves_its_reference_toward_it():
    """parallel-cs and impedance: x_F = −N⁺ W u / K_P moves at v_a along the approach direction
    s_p ∇φ/‖∇φ‖ while the measurement shows no contact, and the force error does not drive u."""
    law, memory = _channel(push_sign=-1.0)
    M, J, _ = _arm_state()
    normals = np.array([[0.0, 0.6, 0.8]])  # ‖∇φ‖ = 1
    W = J @ np.linalg.solve(M, J.T)
    k_p, h = 1600.0, 1e-3
    for k in range(3):
        u, reference = position_force_correction(
            law, memory, np.zeros(1), np.array([-10.0]), W, normals, k_p, k * h
        )
    assert memory.contact[0] == 0.0 and reference[0] == -10.0
    moved = -(normals.T @ (W @ memory.loop.integral)) / k_p  # the integral's x_F after 2 h
    np.testing.assert_allclose(moved, -normals[0] * 0.005 * 2 * h, rtol=1e-12)
    assert u[0] == pytest.approx(0.25 * 10.0 + memory.loop.integral[0])  # K_P on e, I stepped


def test_a_two_sided_contact_is_always_touching_and_never_clipped():
    law, memory = _channel(push_sign=0.0)
    M, J, v = _arm_state()
    lam = force_channel_command(
        law, memory, np.array([4.0]), np.array([4.0]), J, M, 0 * v, AT_REST, 0.0
    )
    assert memory.contact[0] == 1.0 and lam[0] == pytest.approx(4.0)


# --------------------------------------------------------------------------------- the law
def test_rules_cover_the_reference_and_stand_apart():
    t = np.linspace(0, 4 * np.pi, 800)
    q = np.stack([0.3 * np.sin(t), 0.2 * np.cos(t)], axis=1)
    v = np.stack([0.3 * np.cos(t), -0.2 * np.sin(t)], axis=1)
    c, b = place_rules(q, v, 0.05, 0.25, 64)
    scale = np.sqrt(b[:, 0])
    centres = (c / scale[:, None]).T
    samples = np.hstack([q, v]) / scale
    nearest = np.min(((samples[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
    assert nearest.max() <= 1.0 + 1e-12  # every sample within one spacing of a rule
    apart = ((centres[:, None] - centres[None]) ** 2).sum(-1) + np.eye(len(centres)) * 9
    assert apart.min() > 1.0 - 1e-12
    few, _ = place_rules(q, v, 0.05, 0.25, 8)
    assert few.shape[1] <= 8


def test_tangent_directions_are_orthonormal_and_perpendicular():
    rng = np.random.default_rng(0)
    for m in (1, 2):
        normals = rng.normal(size=(m, 3))
        T = tangent_directions(normals)
        assert T.shape == (3 - m, 3)
        np.testing.assert_allclose(T @ T.T, np.eye(3 - m), atol=1e-14)
        np.testing.assert_allclose(T @ normals.T, 0.0, atol=1e-14)


def test_the_reference_shift_reaches_the_offset_surface_without_moving_the_tool_along_it():
    """Finite differences on the UR5: q + ε(L δq_a + p) reaches Φ = ε Δ̂ to first order and
    moves the tool along the surface by O(ε²)."""
    scenario = get_scenario("ur5-plane", t_end=0.5)
    constraint = scenario.constraint
    q = scenario.q0
    terms = constraint.terms(q, np.zeros(constraint.robot.nv))
    info = constraint.nullspace_info(q, terms.J)
    dependent = constraint.tangent.dependent.astype(np.int64)
    offset = np.array([1.0])
    shift = reference_shift(offset, terms.J, info.L, terms.point_jacobian, terms.normals,
                            dependent, False)  # fmt: skip
    p = particular_solution(terms.J, offset, dependent, False)
    direction = info.L @ shift + p
    robot = constraint.robot
    tangents = tangent_directions(terms.normals)
    for eps in (1e-4, 5e-5):
        moved = robot.integrate(q, eps * direction)
        assert constraint.phi(moved)[0] == pytest.approx(eps, rel=1e-3)
        slide = tangents @ (robot.frame_position(moved, "tool0") - robot.frame_position(q, "tool0"))
        assert np.linalg.norm(slide) < 50 * eps**2


def _law(name="ur5-plane", **gains):
    scenario = get_scenario(name, t_end=1.0)
    reference = scenario.controller.reference
    return scenario, SampledSMCController(scenario.constraint, reference, SampledSMCGains(**gains))


def test_the_reduced_correction_makes_no_constraint_force():
    """Two commands at one state that differ only in the FNN's weights differ by M̂ L z: the
    model's constraint force J M̂⁻¹ Δτ is zero."""
    scenario, law = _law()
    state_inputs = law.law_inputs(0.3, _controller_state(scenario), law.reference_sample(0.3))
    record, memory = law.compiled_law()
    memory.W[:] = 0.0
    tau0, _, _ = sampled_smc_command(record, memory, state_inputs)
    law.reset()
    memory.W[:] = np.random.default_rng(1).normal(size=memory.W.shape)
    tau1, _, _ = sampled_smc_command(record, memory, state_inputs)
    change = tau1 - tau0
    assert np.linalg.norm(change) > 1e-3
    M, J = state_inputs.model.M, state_inputs.model.J
    assert abs((J @ np.linalg.solve(M, change))[0]) < 1e-10 * np.linalg.norm(change)


def _controller_state(scenario):
    from hybridctl.controllers.base import ControllerInput

    robot = scenario.constraint.robot
    q = scenario.q0
    v = 0.01 * np.random.default_rng(2).normal(size=robot.nv)
    v = scenario.constraint.nullspace(q) @ (scenario.constraint.nullspace(q).T @ v)
    return ControllerInput(q, v, np.array([-10.0]))


def test_adaptation_is_frozen_out_of_contact_and_absent_from_the_ablation():
    scenario, law = _law()
    law.prepare_run(dt=5e-4, control_period=2, sensor=None,
                    contact=scenario.plant.contact_description()._replace(
                        push_sign=np.array([-1.0])))  # fmt: skip
    record, memory = law.compiled_law()
    state = _controller_state(scenario)
    inputs = law.law_inputs(0.3, state, law.reference_sample(0.3))
    sampled_smc_command(record, memory, inputs._replace(lam=np.zeros(1)))  # no push measured
    assert memory.force.contact[0] == 0.0 and not memory.W_rate.any()
    sampled_smc_command(record, memory, inputs._replace(t=0.301))
    assert memory.force.contact[0] == 1.0 and memory.W_rate.any()
    scenario2 = get_scenario("ur5-plane", t_end=1.0)
    smc = SampledSMCController(scenario2.constraint, scenario2.controller.reference, use_fnn=False)
    record2, memory2 = smc.compiled_law()
    sampled_smc_command(record2, memory2, inputs)
    sampled_smc_command(record2, memory2, inputs._replace(t=0.301))
    assert not memory2.W.any() and not memory2.output.any()


def test_gains_are_validated_and_sized_for_the_run():
    with pytest.raises(InvalidParameterError, match="omega"):
        SampledSMCGains(omega=-1.0)
    with pytest.raises(InvalidParameterError, match="force_loop_fraction"):
        SampledSMCGains(force_loop_fraction=1.5)
    scenario, law = _law()
    law.prepare_run(dt=5e-4, control_period=2, sensor=None)
    rigid = law.gains.k_i_force
    law.prepare_run(dt=5e-4, control_period=2, sensor=None,
                    contact=scenario.plant.contact_description()._replace(
                        stiffness=1e5, damping=1000.0))  # fmt: skip
    assert law.gains.omega == pytest.approx(40.0)
    assert law.gains.k_i_force < rigid
    assert law.describe()["sized_for"]["k_i_bound_per_period"] > 0


# ---------------------------------------------------------------------------- short runs
@pytest.fixture(scope="module")
def realistic():
    return World.from_table(dict(PRESETS["realistic"]))


@pytest.mark.parametrize("name", ["ur5-plane", "z1-cylinder"])
def test_the_law_holds_contact_in_the_realistic_world_and_beats_its_ablation(
    name, realistic, tmp_path
):
    figures = {}
    for controller in ("fnn-smc-sampled", "smc-sampled"):
        scenario = get_scenario(name, controller=controller, t_end=4.0)
        result = scenario.run(progress=False, world=realistic, folder=tmp_path / controller)
        metrics = comparison_metrics(scenario, result, 1.0)
        assert metrics["out_of_contact"] == 0.0
        # the sign the law took for a push is the plant's: the logged contact force pushes the
        # tool out of the surface (for the table, up in the world frame) where λ has that sign
        push_sign = result.metadata["controller"]["sized_for"]["contact"]["push_sign"][0]
        touching = np.flatnonzero(result.in_contact & (result.t >= 1.0))
        assert (push_sign * result.lam[touching, 0] > 0.0).all()
        assert (result.normal_push(indices=touching) > 0.0).all()
        if name == "ur5-plane":
            assert (result.contact_force[touching, 2] > 0.0).all()
        assert metrics["force_error_rms"] < 0.05
        figures[controller] = metrics["tool_error_rms"]
    assert figures["fnn-smc-sampled"] < 0.4e-3
    assert figures["fnn-smc-sampled"] < 0.8 * figures["smc-sampled"]


# --------------------------------------------------------------------- what the FNN learned
@pytest.fixture(scope="module")
def nominal_ur5_runs():
    runs = {}
    from hybridctl import Hardware, SimulationOptions, simulate

    for stepper, t_end in (("compiled", 6.0), ("object", 0.05)):
        scenario = get_scenario("ur5-plane", t_end=6.0)  # one reference, one set of rules
        runs[stepper] = (
            scenario,
            simulate(
                scenario.plant, scenario.controller, scenario.q0, scenario.v0,
                t_end=t_end, dt=scenario.dt, hardware=Hardware(sensor=scenario.sensor),
                options=SimulationOptions(stepper=stepper),
            ),
        )  # fmt: skip
    return runs


def test_the_learned_output_is_logged_the_same_by_both_steppers(nominal_ur5_runs):
    scenario, compiled = nominal_ur5_runs["compiled"]
    _, objects = nominal_ur5_runs["object"]
    k = scenario.constraint.n_independent
    assert compiled.learned.shape == (len(compiled.t), k)
    rows = len(objects.t)
    np.testing.assert_allclose(objects.learned, compiled.learned[:rows], rtol=1e-9, atol=1e-12)
    assert np.abs(compiled.learned[-1]).max() > 0.01  # it learned something


def test_in_the_nominal_world_the_fnn_carries_the_torque_its_model_misses(nominal_ur5_runs):
    """ur5-plane's plant has joint friction its controller does not model: over 3–6 s the FNN's
    reduced torque is that friction's, at a least-squares gain of 0.79 and a correlation of
    0.97 (0.96 and 0.99 over 5–10 s of a 10 s run)."""
    scenario, result = nominal_ur5_runs["compiled"]
    learned = result.learned_compensation(scenario.constraint, t_from=3.0)
    assert 0.6 < learned.gain < 1.2 and learned.correlation > 0.9
    assert learned.unmodelled_rms > 0.1  # a real model error, not rounding


def test_a_law_without_an_fnn_logs_nothing_and_a_saved_run_keeps_the_output(tmp_path):
    from hybridctl.results.result import SimulationResult

    scenario = get_scenario("ur5-plane", controller="smc-sampled", t_end=0.02)
    result = scenario.run(progress=False)
    assert result.learned.shape == (len(result.t), 0)
    with pytest.raises(ValueError, match="no learned output"):
        result.learned_compensation(scenario.constraint)
    learning = get_scenario("ur5-plane", t_end=0.02).run(progress=False)
    learning.save(tmp_path)
    np.testing.assert_array_equal(SimulationResult.load(tmp_path).learned, learning.learned)


def _paper_law_inputs(q, v, t=0.5):
    from hybridctl.controllers.base import ControllerInput
    from hybridctl.references import PaperReference
    from hybridctl.scenarios.paper import HOLD_BAND, paper_constraint

    law = SampledSMCController(paper_constraint(HOLD_BAND), PaperReference())
    state = ControllerInput(np.asarray(q, float), np.asarray(v, float), np.zeros(1))
    return law, law.law_inputs(t, state, law.reference_sample(t))


def test_the_branch_hold_is_the_full_pd_off_the_tangent_at_the_fold():
    """At the fold q = (0, π) J_Φ = 0: the hold is −(I − P_L)(ω² e + 2ω ė) on the branch
    error, with L the hinted tangent (1, −2)/√5; and with ε = 0 it is absent."""
    law, inputs = _paper_law_inputs([0.0, np.pi], [0.0, 0.0], t=0.0)
    assert np.abs(inputs.model.J).max() < 1e-12
    off_branch = inputs._replace(q=np.array([0.0, np.pi + 0.01]), v=np.array([1.0, -1.0]))
    record, _ = law.compiled_law()
    held = branch_hold(record, off_branch)
    L = np.array([1.0, -2.0]) / np.sqrt(5.0)
    omega = record.omega
    e, e_dot = np.array([0.0, 0.01]), off_branch.v - off_branch.reference.v
    drive = omega**2 * e + 2.0 * omega * e_dot
    np.testing.assert_allclose(held, -(drive - L * (L @ drive)), rtol=1e-9, atol=1e-12)
    assert abs(held @ L) < 1e-12 and np.linalg.norm(held) > 1.0
    assert not branch_hold(record._replace(branch_conditioning=0.0), off_branch).any()


def test_the_branch_hold_fades_in_over_the_band_and_is_absent_beyond_it():
    """w = (1 − σ²/ε²)² for σ = ‖J_Φ‖ < ε (m = 1), 0 beyond: the reduced law alone where J_Φ is
    regular."""
    law, inputs = _paper_law_inputs([0.6, np.pi - 1.2], [0.0, 0.0])
    record, _ = law.compiled_law()
    normal = inputs.model.J[0] / np.linalg.norm(inputs.model.J[0])
    across = inputs._replace(q=inputs.reference.q + 0.01 * normal, v=inputs.reference.v.copy())
    assert not branch_hold(record, across).any()  # ‖J_Φ‖ = √5 sin 0.6 = 1.26 ≥ ε
    near, near_inputs = _paper_law_inputs([0.05, np.pi - 0.1], [0.0, 0.0], t=0.05)
    record, _ = near.compiled_law()
    J = near_inputs.model.J[0]
    off = near_inputs._replace(q=near_inputs.reference.q + np.array([0.0, 0.01]))
    L = near_inputs.model.L[:, 0]
    e = np.array([0.0, 0.01])
    weight = (1.0 - (J @ J) / record.branch_conditioning**2) ** 2
    assert 0.0 < weight < 1.0
    drive = record.omega**2 * e + 2.0 * record.omega * (off.v - off.reference.v)
    expected = -weight * (drive - L * (L @ drive) / (L @ L))
    np.testing.assert_allclose(branch_hold(record, off), expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("measured", [0.0, -9.0], ids=["approaching", "in-contact"])
def test_the_channel_reads_the_normal_velocity_relative_to_a_moving_surface(measured):
    """Φ̇ = J_Φ v + ∂Φ/∂t: a surface that moves away from a tool at rest (∂Φ/∂t = +0.01 m/s)
    gets the command of a tool moving away from a surface at rest (J_Φ v = +0.01 m/s), in the
    approach and in the damping in contact."""
    M, J, _ = _arm_state()
    leaving = np.linalg.pinv(J)[:, 0] * 0.01
    commands = []
    for v, phi_t in ((leaving, AT_REST), (0.0 * leaving, np.array([0.01]))):
        law, memory = _channel()
        commands.append(
            force_channel_command(
                law, memory, np.array([measured]), np.array([-10.0]), J, M, v, phi_t, 0.0
            )
        )
    np.testing.assert_allclose(commands[0], commands[1], rtol=1e-12)
    law, memory = _channel()
    still = force_channel_command(
        law, memory, np.array([measured]), np.array([-10.0]), J, M, 0.0 * leaving, AT_REST, 0.0
    )
    assert abs(commands[1][0] - still[0]) > 1e-3  # the surface's motion is felt
