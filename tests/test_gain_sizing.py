"""Gains sized to the arm (hybridctl.controllers.sizing): the rule's numbers, its gains on every
shipped arm and on two example-robot-data arms used nowhere else (ur10, so100), a short run on a
6-joint arm, and the divergence message of an unsized gain."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np
import pytest

import robots
from hybridctl import SimulationDiverged, simulate
from hybridctl.controllers import ComputedTorqueGains, FNNSlidingModeController, FNNSMCGains
from hybridctl.controllers.sizing import (
    force_loop_integral_gain,
    reference_configurations,
    sliding_mode_gains,
    task_space_bandwidth,
    task_space_scales,
)
from hybridctl.controllers.stability import check_gains
from hybridctl.hardware import SampledForceSensor
from hybridctl.registry import CONTROLLERS
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, get_scenario, load_spec

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from _common import posture

LAWS = ("fnn-smc", "fnn-smc-bl", "smc", "computed-torque")
PERIOD = 1e-3  # s: the rule's default control period


def plane_spec(name, controller="fnn-smc", gains=None):
    """An arm's tool point on a horizontal plane through a bent posture, sliding 3 cm at 5 N
    (the construction of examples/urdf_from_path.py), with no gains given unless ``gains``."""
    arm = robots.load(name)
    start = posture(arm, 0.5)
    x0 = arm.frame_position(start)
    up = -arm.gravity / np.linalg.norm(arm.gravity)
    along = np.eye(3)[int(np.argmin(np.abs(up)))]
    along = along - (along @ up) * up
    along /= np.linalg.norm(along)
    if along @ (x0 - arm.frame_position(start, arm.joint_names[0])) > 0:
        along = -along
    return {
        "name": f"{name}-plane",
        "robot": {"model": name},
        "constraint": {
            "surfaces": [{"kind": "plane", "point": x0.tolist(), "normal": up.tolist()}]
        },
        "reference": {
            "kind": "line",
            "start": x0.tolist(),
            "end": (x0 + 0.03 * along).tolist(),
            "period": 4.0,
            "force": 5.0,
            "posture": start.tolist(),
        },
        "controller": {"name": controller, **(gains or {})},
        "plant": {"kind": "rigid", "formulation": "reduced"},
        "simulation": {"dt": PERIOD},
    }


def case(where, law):
    """A scenario with ``law`` and every gain left to the rule."""
    if where == "paper":
        scenario = get_scenario("paper", t_end=0.05)
        gains = CONTROLLERS[law].make_gains({})
        controller = CONTROLLERS[law].build(
            scenario.constraint, scenario.controller.reference, gains
        )
        return scenario, controller
    if where in SCENARIO_FILES:
        spec = load_spec(SCENARIO_FILES[where])
        spec["controller"] = {"name": law}
    else:
        spec = plane_spec(where, law)
    scenario = build_scenario(spec, t_end=0.05)
    return scenario, scenario.controller


@pytest.mark.parametrize(
    "where", ["paper", "ur5-plane", "panda-sphere", "z1-cylinder", "ur10", "so100"]
)
def test_the_rule_gives_finite_gains_that_pass_every_check(where, caplog):
    """Every law's sized gains are finite and positive and pass the step, control-period and
    force-loop checks at 1 kHz through a sampled sensor (strict: a violation raises), with no
    warning either (not even within 10 % of a bound)."""
    for law in LAWS:
        scenario, controller = case(where, law)
        gains = controller.gains.as_dict()
        for name in ("k_d", "k_r", "A_lambda", "gamma_w", "k_p", "k_v", "k_f"):
            if name in gains:
                value = np.asarray(gains[name], dtype=float)
                assert np.isfinite(value).all() and (value > 0).all(), (law, name, value)
        robot = scenario.plant.robot
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="hybridctl.controllers.stability"):
            for q in reference_configurations(controller.constraint, controller.reference):
                checks = check_gains(
                    controller,
                    robot.mass_matrix(q),
                    PERIOD,
                    sensor=SampledForceSensor(),
                    strict=True,
                )
                assert {c.kind for c in checks} == {"step", "force loop"}
        warned = [r.message for r in caplog.records if r.name.startswith("hybridctl.controllers")]
        assert warned == [], (law, warned)


def test_ur10_and_so100_are_used_nowhere_else():
    root = Path(__file__).resolve().parents[1]
    here = Path(__file__).resolve()
    for name in ("ur10", "so100"):
        users = [
            path
            for folder in ("hybridctl", "tests", "examples", "docs", "constraints")
            for path in (root / folder).rglob("*")
            if path.suffix in (".py", ".toml", ".md") and path != here
            and f'"{name}"' in path.read_text(errors="ignore")
        ]  # fmt: skip
        assert users == [], (name, users)


def test_the_sliding_mode_rule_is_fifty_per_second_on_the_heaviest_inertia():
    """k_d = ω_σ M̄_ii with ω_σ = min(50, 0.05/T), M̄_ii the largest M_ii along the reference,
    scaled down so that the fastest mode max λ(M⁻¹ K_d) keeps ω T ≤ 0.1 at every sample (on the
    paper's arm M = I at the start while M̄_11 ≈ 3.2, so the cap binds); k_r = 2 rad/s² · M̄_ii."""
    scenario = get_scenario("paper", t_end=0.05)
    constraint, reference = scenario.constraint, scenario.controller.reference
    robot = constraint.robot
    masses = [robot.mass_matrix(np.array([np.sin(t), np.pi - 2 * np.sin(t)]))
              for t in np.linspace(0.0, 1.0, 11)]  # fmt: skip
    inertia = np.max([np.diag(M) for M in masses], axis=0)
    for period, rate in ((1e-3, 50.0), (1e-2, 5.0), (1e-4, 50.0)):
        fastest = max(np.linalg.eigvals(np.linalg.solve(M, np.diag(rate * inertia))).real.max()
                      for M in masses)  # fmt: skip
        expected = rate * inertia * min(1.0, 0.1 / (period * fastest))
        sized = sliding_mode_gains(constraint, reference, control_period=period)
        np.testing.assert_allclose(sized["k_d"], expected, rtol=1e-10)
        np.testing.assert_allclose(sized["k_r"], 2.0 * inertia, rtol=1e-12)
        assert sized["A_lambda"] == 0.5
        gains = FNNSMCGains(k_d=tuple(sized["k_d"]))
        for M in masses:
            assert gains.step_limit(M).rate * period <= 0.1 * (1 + 1e-9)
    assert 0.1 / (1e-4 * fastest) > 1.0  # at 10 kHz the cap does not bind: k_d = 50 M̄_ii


def test_task_space_scales_give_the_normal_mass_of_the_constraint():
    """On the paper's wall the normal is x: m̄ = max 1/(J_Φ M⁻¹ J_Φᵀ) over the samples off the
    crossing at t = 0 (a rank loss: there the mass is unbounded and left out), and the tip's
    mass along x is the same number; along z (out of the plane) the tip cannot move (∞)."""
    scenario = get_scenario("paper", t_end=0.05)
    constraint, reference = scenario.constraint, scenario.controller.reference
    scales = task_space_scales(constraint, reference)
    expected = max(
        1.0 / float(J @ np.linalg.solve(robot_M, J))
        for q in reference_configurations(constraint, reference)[1:]
        for J, robot_M in [(constraint.jacobian(q)[0], constraint.robot.mass_matrix(q))]
    )
    assert scales.normal_mass[0] == pytest.approx(expected, rel=1e-12)
    assert scales.point_mass[0] == pytest.approx(expected, rel=1e-9)
    assert scales.point_mass[2] == np.inf
    assert (scales.sigma_rate, scales.bandwidth, scales.control_period) == (50.0, 20.0, PERIOD)


def test_the_paper_case_keeps_the_papers_numbers():
    for law in ("fnn-smc", "smc"):
        assert get_scenario("paper", controller=law).controller.gains == FNNSMCGains.paper()
    bl = get_scenario("paper", controller="fnn-smc-bl").controller.gains
    assert bl == FNNSMCGains.paper(switching="boundary-layer", boundary_layer=0.05)
    ct = get_scenario("paper", controller="computed-torque").controller.gains
    assert ct == ComputedTorqueGains.paper()


def test_a_default_fnn_law_builds_and_runs_on_a_six_joint_arm():
    """FNNSlidingModeController(constraint, reference) on a UR10: sized gains (six entries),
    0.05 s finite and on the constraint."""
    scenario = build_scenario(plane_spec("ur10", gains={"A_lambda": 100.0}), t_end=0.05)
    controller = FNNSlidingModeController(scenario.constraint, scenario.controller.reference)
    assert len(controller.gains.k_d) == 6
    result = simulate(scenario.plant, controller, scenario.q0, t_end=0.05, dt=PERIOD)
    assert result.is_finite() and result.max_constraint_violation() < 1e-6


def test_a_scalar_k_d_on_a_ur10_diverges_naming_the_step_too_large_for_the_fastest_mode():
    scenario = build_scenario(plane_spec("ur10", gains={"k_d": 20.0}), t_end=0.05)
    with pytest.raises(SimulationDiverged) as caught:
        simulate(scenario.plant, scenario.controller, scenario.q0, t_end=0.05, dt=PERIOD)
    message = str(caught.value)
    assert "Likely cause: dt = 0.001 s is too large for the closed loop" in message
    assert "k_d = 20 N·m·s/rad" in message and "at joint 6" in message


@pytest.mark.parametrize("period", [1e-4, 5e-4, 1e-3, 2e-3])
def test_the_task_space_bandwidth_is_four_hundredths_per_period_up_to_sixty(period):
    assert task_space_bandwidth(period) == pytest.approx(min(60.0, 0.04 / period))
    assert task_space_bandwidth() == pytest.approx(40.0)  # 1 ms before a run


@pytest.mark.parametrize("fraction", [0.0, 1.0, -0.1, float("nan")])
def test_a_force_loop_fraction_outside_zero_one_is_refused(fraction):
    from hybridctl.exceptions import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="force_loop_fraction"):
        force_loop_integral_gain(0.25, 1e-3, 1, fraction=fraction)


def test_the_normal_mass_is_the_heaviest_regular_sample_of_the_reference():
    """The paper's reference starts at the fold (m_n = ∞ there): the force loop is sized on the
    heaviest sample that is not near the rank loss, not on the start."""
    from hybridctl.controllers.sizing import (
        NEAR_SINGULAR_MASS,
        SAMPLE_TIMES,
        normal_mass,
        reference_configurations,
    )
    from hybridctl.scenarios import get_scenario

    scenario = get_scenario("paper", t_end=0.1)
    constraint, reference = scenario.constraint, scenario.controller.reference
    masses = []
    for q in reference_configurations(constraint, reference, SAMPLE_TIMES):
        J = constraint.jacobian(q)
        mobility = (J @ np.linalg.solve(constraint.robot.mass_matrix(q), J.T))[0, 0]
        masses.append(np.inf if mobility <= 0.0 else 1.0 / mobility)
    masses = np.array(masses)
    assert masses[0] > 1e20  # the folded start: J_Φ vanishes to rounding
    regular = masses[masses <= NEAR_SINGULAR_MASS * np.median(masses)]
    assert normal_mass(constraint, reference) == pytest.approx(regular.max(), rel=1e-12)
    assert 1.0 < normal_mass(constraint, reference) < 20.0
