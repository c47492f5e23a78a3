"""Shipped scenarios run briefly and meet looser bounds; scenario files fail early and clearly."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import robots
from hybridctl import ScenarioError
from hybridctl.scenarios import SCENARIO_FILES, SCENARIOS, build_scenario, get_scenario, load_spec

# looser versions of the 10 s bounds: (position mm, force N) after 1 s of a 1.6 s run
LOOSE = {
    "ur5-plane": (2.0, 1.0),
    "panda-sphere": (3.0, 2.0),
    "z1-cylinder": (3.0, 2.0),
    "custom-surface": (3.0, 2.0),
}


def _contact_push(scenario, result):
    """The push of the surface on the tool along the outward normal, re-derived from the log
    (N,) [N]: λ from the logged torques by least squares on J_Φᵀ λ = τ − M a − C v − G − f − d
    (a = (v_{k+1} − v_k)/dt, the semi-implicit Euler step), the force on the tool −λ∇φ at the
    logged tool point, projected on the outward normal n_out = s ∇φ/‖∇φ‖, s = sign φ at the
    posture's tool point (read from the scenario file, not from the reference's λ_d)."""
    constraint = scenario.constraint
    robot, surface = constraint.robot, constraint.surfaces[0]
    spec = scenario.settings["spec"]["reference"]
    side = np.sign(surface.value(constraint.point(np.asarray(spec["posture"], dtype=float))))
    dt = float(np.diff(result.t[:2])[0])
    a = np.diff(result.v, axis=0) / dt
    push = np.empty(len(a))
    for k in range(len(a)):
        q, v = result.q[k], result.v[k]
        rhs = (
            result.tau[k] - result.friction[k] - result.disturbance[k]
            - robot.inverse_dynamics(q, v, a[k], check=False)
        )  # fmt: skip
        J = constraint.jacobian(q)
        lam = np.linalg.lstsq(J.T, rhs, rcond=None)[0]
        x = constraint.point(q)
        gradient = surface.gradient(x)
        force_on_tool = -lam[0] * gradient
        push[k] = force_on_tool @ (side * gradient / np.linalg.norm(gradient))
    return push


@pytest.mark.parametrize("name", sorted(LOOSE))
def test_task_space_scenarios_run_briefly_push_and_meet_looser_bounds(name):
    """Within the looser bounds; and [reference] force is the surface's push: the contact force
    re-derived from the logged torques points out of the surface on every sample after the force
    ramp, its size the commanded force within the scenario's (loose) force bound."""
    scenario = get_scenario(name, t_end=1.6)
    result = scenario.run(progress=False)
    claims = {claim.name: claim for claim in scenario.claims(result)}
    position, force = LOOSE[name]
    assert claims["tool-point error on the surface"].measured <= position
    assert claims["normal force error"].measured <= force
    assert claims["constraint violation"].measured <= 1e-6
    assert claims["finite"].holds and claims["dynamics residual"].holds
    spec = scenario.settings["spec"]["reference"]
    push = _contact_push(scenario, result)
    after_ramp = result.t[:-1] >= float(spec.get("force_ramp", 0.5))
    assert (push[after_ramp] > 0.0).all()
    assert np.abs(push[after_ramp] - float(spec["force"])).max() <= force


def test_the_force_is_a_push_whichever_way_the_normal_is_written():
    """ur5-plane with its table's normal written downwards (φ < 0 on the tool's side): the same
    physical command, λ_d ∇φ unchanged."""
    up = build_scenario(_spec(), t_end=0.1)
    down_table = [{"kind": "plane", "point": [0.0, 0.0, 0.389], "normal": [0.0, 0.0, -1.0]}]
    down = build_scenario(
        _spec(**{"constraint.surfaces": down_table, "reference.normal": [0.0, 0.0, 1.0]}),
        t_end=0.1,
    )
    assert up.controller.reference.at(1.0).lam.tolist() == [-10.0]
    assert down.controller.reference.at(1.0).lam.tolist() == [10.0]


def test_paper_scenario_is_listed_and_runs():
    assert set(SCENARIOS) >= {"paper", "ur5-plane", "panda-sphere", "z1-cylinder", "custom-surface"}
    scenario = get_scenario("paper", t_end=0.5)
    result = scenario.run(progress=False)
    claims = {claim.name: claim for claim in scenario.claims(result)}
    assert claims["joint 1 angle error"].holds


def _spec(**changes):
    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    for path, value in changes.items():
        table = spec
        *parents, key = path.split(".")
        for parent in parents:
            table = table[parent]
        table[key] = value
    return spec


def test_misspelt_key_is_named_with_the_allowed_keys():
    spec = _spec()
    spec["plant"]["stifness"] = 1e5
    with pytest.raises(ScenarioError, match=r"unknown key 'stifness' in \[plant\].*stiffness"):
        build_scenario(spec)


def test_unknown_value_lists_the_allowed_values():
    with pytest.raises(ScenarioError, match=r"'spring'.*compliant, mujoco, rigid"):
        build_scenario(_spec(**{"plant.kind": "spring"}))
    with pytest.raises(ScenarioError, match=r"'cone'.*cylinder, expression, plane, sphere"):
        build_scenario(_spec(**{"constraint.surfaces": [{"kind": "cone"}]}))


def test_frame_that_does_not_exist_is_named():
    with pytest.raises(ScenarioError, match=r"'tool9'.*tool0"):
        build_scenario(_spec(**{"constraint.frame": "tool9"}))


def test_unreachable_surface_fails_before_simulating():
    far = [{"kind": "plane", "point": [0.0, 0.0, 3.0], "normal": [0.0, 0.0, 1.0]}]
    with pytest.raises(
        ScenarioError, match=r"cannot be brought onto the surface|out of the arm's reach"
    ):
        build_scenario(_spec(**{"constraint.surfaces": far, "reference.center": [0.35, 0.1, 3.0]}))


def test_unreachable_path_names_the_point_and_the_time():
    with pytest.raises(
        ScenarioError, match=r"path point \[.*\] m at t = .* out of the arm's reach"
    ):
        build_scenario(_spec(**{"reference.radius": 2.5}))


def test_bad_gain_is_reported_with_its_section():
    with pytest.raises(ScenarioError, match=r"^controller\.omega = -2\.0: expected"):
        build_scenario(_spec(**{"controller.omega": -2.0}))
    with pytest.raises(ScenarioError, match=r"\[controller\].*k_d"):
        build_scenario(_spec(**{"controller.name": "fnn-smc", "controller.k_d": [1.0, 2.0]}))


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """``python -m hybridctl *args``, its output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "hybridctl", *args], capture_output=True, text=True, timeout=timeout
    )


def test_scenario_file_runs_from_the_command_line(tmp_path):
    source = SCENARIO_FILES["z1-cylinder"].read_text()
    path = tmp_path / "mine.toml"
    path.write_text(source.replace('name = "z1-cylinder"', 'name = "mine"'))
    out = tmp_path / "out"
    completed = _cli("run", str(path), "--t-end", "1.2", "--no-replay", "-q", "--out", str(out))
    assert completed.returncode == 0, completed.stderr
    assert "tool-point error on the surface" in completed.stdout
    assert "what to change" not in completed.stdout  # its claims hold
    assert max(map(len, completed.stdout.splitlines())) <= 100  # the written-to line wrapped
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "mine" and metrics["steps"] == 2401
    assert np.isfinite([c["measured"] for c in metrics["claims"]]).all()


def test_bad_scenario_file_exits_with_a_message(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\n[robot]\nmodel = "ur5"\n[constraint]\nfrmae = "tool0"\n')
    completed = _cli("run", str(path), timeout=120)
    assert completed.returncode == 2
    assert "unknown key 'frmae' in [constraint]" in completed.stderr


def test_paper_command_writes_every_output(tmp_path):
    completed = _cli("paper", "--t-end", "0.3", "-q", "--out", str(tmp_path))
    assert completed.returncode == 0, completed.stderr
    for name in (
        "result.npz",
        "metadata.json",
        "metrics.json",
        "fig2_joint1_tracking.png",
        "fig3_force_tracking.png",
        "replay.html",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    assert (
        "joint 1 angle error" in completed.stdout and "force error (windowed)" in completed.stdout
    )
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["claims"][0]["name"] == "joint 1 angle error"


@pytest.mark.xdist_group("every-law")
def test_paper_compare_prints_every_named_controller(tmp_path):
    completed = _cli("paper", "--compare", "--t-end", "0.3", "--out", str(tmp_path))
    assert completed.returncode == 0, completed.stderr
    rows = [
        line.split("|")[1].strip() for line in completed.stdout.splitlines() if line[:2] == "| "
    ]
    for name in ("fnn-smc", "fnn-smc-bl", "smc", "computed-torque"):
        assert name in rows
        assert (tmp_path / name / "metrics.json").is_file()
    assert (tmp_path / "comparison.json").is_file()  # the same outputs as `hybridctl compare`


def test_paper_push_is_a_push_at_every_instant():
    """F_d = 15 + 10 sin t > 0 along the outward normal: λ_d = −s F_d with the tool on the side
    ∇φ = +x points to (s = +1, the arm's elbow at x > 0)."""
    from hybridctl.world.sign import multiplier_to_push, tool_sides

    scenario = get_scenario("paper-push", t_end=0.1)
    sides = tool_sides(scenario.constraint, scenario.q0)
    times = np.linspace(0.0, 10.0, 101)
    pushes = [multiplier_to_push(scenario.controller.reference.at(t).lam, sides)[0] for t in times]
    np.testing.assert_allclose(pushes, 15.0 + 10.0 * np.sin(times), rtol=1e-12)
    elbow = scenario.constraint.robot.frame_position(np.array([0.5, np.pi - 1.0]), "joint2")
    assert elbow[0] > 0.0  # the arm lives on the +x side of its wall: s = +1 is physical


def test_the_papers_law_in_the_idealised_world_and_the_sampled_law_in_any_other():
    from hybridctl.world import World

    assert get_scenario("paper", t_end=0.1).controller.name == "fnn-smc"
    honest = get_scenario("paper", t_end=0.1, world=World.preset("paper-realistic"))
    assert honest.controller.name == "fnn-smc-sampled"
    assert honest.world == World.preset("paper-realistic")
    assert honest.controller.constraint.tangent.rank_tolerance > 1e-3  # the hold band
    explicit = get_scenario("paper", t_end=0.1, controller="hybrid-rc", world=World())
    assert explicit.controller.name == "hybrid-rc"


def test_a_paper_run_shorter_than_its_claims_window_says_what_it_could_not_measure(caplog):
    scenario = get_scenario("paper", t_end=0.001)
    result = scenario.run(progress=False)
    with caplog.at_level("INFO", logger="hybridctl.scenarios.paper"):
        claims = {claim.name: claim for claim in scenario.claims(result)}
    (record,) = [r for r in caplog.records if "before the claims window" in r.message]
    assert record.levelname == "INFO"  # the table's notes say the window: nothing to act on
    assert claims["joint 1 angle error"].note.endswith("t ≥ 0 s")
    windowed = claims["force error (windowed)"]  # every sample is at the first crossing
    assert np.isnan(windowed.measured) and windowed.holds is None
    assert "no sample in the window" in windowed.note


@pytest.mark.parametrize("below, builds", [(0.01, False), (-0.01, True)], ids=["below", "above"])
def test_a_leg_s_path_is_reached_by_bending_it_or_refused_in_one_consistent_line(below, builds):
    """An Anymal leg (chain to LF_FOOT) is straight at its neutral configuration: a plane 1 cm
    above the foot is reached by bending the knee; 1 cm below is beyond the leg's length, which
    the message says without blaming a joint limit no joint is at."""
    from constraints import Plane

    arm = robots.load("anymal", chain="LF_FOOT")
    foot = arm.frame_position(arm.neutral())
    height = foot[2] - below
    spec = {
        "name": "anymal-leg",
        "robot": {"model": "anymal", "chain": "LF_FOOT"},
        "constraint": {"surfaces": [Plane(point=[0.0, 0.0, height], normal=[0.0, 0.0, 1.0])]},
        "reference": {"kind": "line", "start": [foot[0], foot[1], height],
                      "end": [foot[0] + 0.05, foot[1], height], "period": 4.0, "force": 5.0,
                      "posture": arm.neutral().tolist()},
        "simulation": {"t_end": 0.5},
    }  # fmt: skip
    if builds:
        scenario = build_scenario(spec)
        assert abs(scenario.constraint.phi(scenario.q0)[0]) < 1e-9
        return
    with pytest.raises(ScenarioError) as info:
        build_scenario(spec)
    message = str(info.value)
    assert "inverse kinematics from 8 starts stopped" in message
    assert "with no joint at a limit (the point is beyond the arm's reach there)" in message
    assert "would need" not in message and "\n" not in message
