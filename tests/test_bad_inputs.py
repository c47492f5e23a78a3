"""Issue 14, bad inputs: every bad key of a scenario, gain or run setting gets a typed one-line
error naming the key path, the value given and what would be right, before anything runs."""

from __future__ import annotations

import copy
import logging
import math
import re

import numpy as np
import pytest

import robots
from hybridctl import (
    Hardware,
    InvalidParameterError,
    RunLimits,
    ScenarioError,
    SimulationDiverged,
    SimulationOptions,
    registry,
    simulate,
)
from hybridctl.controllers import ComputedTorqueGains, FNNSMCGains
from hybridctl.fnn import FNNState
from hybridctl.plant.contact import ContactLaw
from hybridctl.scenarios import (
    SCENARIO_FILES,
    build_scenario,
    get_scenario,
    load_spec,
    paper_scenario,
)
from hybridctl.scenarios.schema import (
    ScenarioKeyError,
    controller_table,
    validate_spec,
)

SPECS = {name: load_spec(path) for name, path in SCENARIO_FILES.items()}
SPECS["ur5-plane fnn-smc"] = copy.deepcopy(SPECS["ur5-plane"]) | {
    "controller": {"name": "fnn-smc", "k1": 20.0, "k_d": [40.0, 40.0, 20.0, 5.0, 5.0, 2.0],
                   "switching": "boundary-layer"}
}  # fmt: skip
"""ur5-plane with the paper's law, whose keys some cases set."""


def _changed(name: str, path: str, value: object) -> dict:
    """A shipped description with one key set (``a.b.2`` indexes a list)."""
    spec = copy.deepcopy(SPECS[name])
    table = spec
    *parents, last = path.split(".")
    for part in parents:
        table = table[int(part)] if part.isdigit() else table[part]
    if last.isdigit():
        table[int(last)] = value
    else:
        table[last] = value
    return spec


def assert_refused_before_anything_runs(spec: dict, message: str) -> None:
    """The schema refuses ``spec`` before the robot is loaded (validate_spec) with a one-line
    :class:`ScenarioKeyError` starting with ``message``, and build_scenario raises the same."""
    with pytest.raises(ScenarioKeyError) as schema:
        validate_spec(spec)
    assert str(schema.value).startswith(message), str(schema.value)
    assert "\n" not in str(schema.value)
    with pytest.raises(ScenarioKeyError) as built:
        build_scenario(spec, t_end=0.01)
    assert str(built.value) == str(schema.value)


# (scenario, key set, value, expected message start): the message must name the key path, the
# value given and what the key accepts.
BAD_KEYS = [
    ("panda-sphere", "constraint.surfaces.0.radius", "big",
     "[[constraint.surfaces]] #1 radius = 'big': expected a finite number > 0 [m]"),
    ("panda-sphere", "constraint.surfaces.0.radius", -0.3,
     "[[constraint.surfaces]] #1 radius = -0.3: expected a finite number > 0 [m]"),
    ("ur5-plane fnn-smc", "controller.k_d.2", "x",
     "controller.k_d[2] = 'x': expected a finite number ≥ 0 [N·m·s/rad] or a list of them (one "
     "per joint)"),
    ("ur5-plane fnn-smc", "controller.k1", "20",
     "controller.k1 = '20': expected a finite number ≥ 0 [1/s]"),
    ("ur5-plane", "controller.omega", "20",
     "controller.omega = '20': expected a finite number > 0 [1/s]"),
    ("ur5-plane", "controller.surface_estimate", "guess",
     "controller.surface_estimate = 'guess': expected one of 'contact', 'model'"),
    ("ur5-plane fnn-smc", "controller.centres", [0.0, 0.0, 0.0, 0.0, 0.0],
     "controller.centres[1] = 0.0: expected a non-empty list of distinct finite numbers [rad/s]"),
    ("ur5-plane fnn-smc", "controller.switching", "tanh",
     "controller.switching = 'tanh': expected one of 'sign', 'boundary-layer'"),
    ("ur5-plane", "simulation.t_end", "ten",
     "simulation.t_end = 'ten': expected a finite number > 0 [s]"),
    ("ur5-plane", "simulation.dt", True, "simulation.dt = True: expected a finite number > 0 [s]"),
    ("ur5-plane", "reference.force", "ten",
     "reference.force = 'ten': expected a finite number [N] or a list of them (one per surface)"),
    ("ur5-plane", "reference.force", [10.0, 2.0, 1.0],
     "reference.force = [10.0, 2.0, 1.0]: expected one number or 1 (one per surface)"),
    ("ur5-plane", "reference.normal", "up",
     "reference.normal = 'up': expected a direction: 3 finite numbers, not all zero"),
    ("ur5-plane", "reference.normal", [0.0, 0.0, 0.0],
     "reference.normal = [0.0, 0.0, 0.0]: expected a direction: 3 finite numbers, not all zero"),
    ("ur5-plane", "reference.radius", 0.0, "reference.radius = 0.0: expected a finite number > 0"),
    ("ur5-plane", "plant.friction.viscous", "some",
     "plant.friction.viscous = 'some': expected a finite number ≥ 0 [N·m·s/rad] or a list of "
     "them (one per joint)"),
    ("ur5-plane", "claims.position_mm", "one",
     "claims.position_mm = 'one': expected a finite number ≥ 0 [mm]"),
    ("ur5-plane", "robot.gravity", [0.0, 0.0, math.nan],
     "robot.gravity[2] = nan: expected 3 finite numbers [m/s²]"),
    ("ur5-plane", "robot.gravity", [0.0, -9.81],
     "robot.gravity = [0.0, -9.81]: expected 3 finite numbers [m/s²]"),
    ("z1-cylinder", "constraint.surfaces.0.axis", [0, 0, 0],
     "[[constraint.surfaces]] #1 axis = [0, 0, 0]: expected a direction"),
    ("z1-cylinder", "reference.radius", 0.05,
     "unknown key 'radius' in [reference] (line); allowed: end, end_margin, force, "
     "force_profile, force_ramp, kind, period, posture, sample_dt, start"),
    ("ur5-plane", "plant.stiffness", 1e5,
     "plant.stiffness is a setting of kind = 'compliant'; this plant is kind = 'rigid'"),
    ("ur5-plane", "simulation.dt", 20.0,
     "simulation.t_end = 10 s is shorter than one step (simulation.dt = 20 s)"),
    ("ur5-plane", "claims.t_from", 12.0, "[claims] t_from = 12.0 s must lie in [0, t_end = 10"),
]  # fmt: skip


@pytest.mark.parametrize("name, path, value, message", BAD_KEYS, ids=[c[1] for c in BAD_KEYS])
def test_a_bad_key_is_refused_before_anything_runs_naming_its_path_and_value(
    name, path, value, message
):
    """The schema refuses it before the robot is loaded (validate_spec) and build_scenario
    raises the same one-line typed error."""
    assert_refused_before_anything_runs(_changed(name, path, value), message)


def test_a_misspelt_key_is_named_with_the_table_the_keys_and_the_closest_one():
    spec = _changed("ur5-plane", "plant.stifness", 1e5)
    with pytest.raises(
        ScenarioKeyError, match=r"^unknown key 'stifness' in \[plant\]; allowed: "
    ) as info:
        validate_spec(spec)
    assert str(info.value).endswith("(did you mean 'stiffness'?)")
    assert info.value.path == "[plant]" and info.value.value == "stifness"


def test_a_missing_key_is_named_with_what_it_takes():
    spec = copy.deepcopy(SPECS["panda-sphere"])
    del spec["constraint"]["surfaces"][0]["radius"]
    with pytest.raises(ScenarioKeyError) as info:
        validate_spec(spec)
    assert str(info.value) == (
        "[[constraint.surfaces]] #1 (sphere) needs 'radius': a finite number > 0 [m]"
    )


def test_the_controller_keys_are_the_fields_of_the_registry_gains():
    for name, entry in registry.CONTROLLERS.items():
        table = controller_table(name, entry.gains)
        assert set(table.model_fields) == entry.keys | {"name"}
    spec = _changed("ur5-plane fnn-smc", "controller.k_p", 400.0)  # computed-torque's, on fnn-smc
    with pytest.raises(ScenarioKeyError, match=r"unknown key 'k_p' in \[controller\] \(fnn-smc\)"):
        validate_spec(spec)
    spec["controller"] = {"name": "computed-torque", "k_p": "400"}
    with pytest.raises(ScenarioKeyError, match=r"^controller\.k_p = '400': expected a finite num"):
        validate_spec(spec)


def test_robot_dependent_sizes_are_checked_once_it_is_loaded():
    spec = _changed("ur5-plane", "reference.posture", [0.0, -1.9, 1.9])
    validate_spec(spec)  # three numbers are a posture until the robot says how many it needs
    with pytest.raises(ScenarioKeyError, match=r"^reference\.posture = \[0\.0, -1\.9, 1\.9\]: "
                       r"expected 6 numbers, one per entry of q"):  # fmt: skip
        build_scenario(spec, t_end=0.01)
    spec = _changed("ur5-plane", "constraint.independent_joints", ["shoulder_pan_joint", "elbow"])
    with pytest.raises(ScenarioKeyError, match=r"^constraint\.independent_joints\[1\] = 'elbow': "
                       r"expected a joint of the robot"):  # fmt: skip
        build_scenario(spec, t_end=0.01)


def test_the_shipped_scenarios_are_valid():
    for name, spec in SPECS.items():
        table = validate_spec(spec)
        assert table.name == name.split()[0] and table.simulation.t_end >= table.simulation.dt


# ------------------------------------------------------------------------------ Python API
@pytest.mark.parametrize(
    "gains, keywords, message",
    [
        (FNNSMCGains, {"k_d": "20"}, r"^k_d = '20': expected a finite number ≥ 0"),
        (FNNSMCGains, {"k1": "10"}, r"^k1 = '10': expected a finite number ≥ 0"),
        (FNNSMCGains, {"k_r": [1.0, "2"]}, r"^k_r\[1\] = '2': expected"),
        (FNNSMCGains, {"A_lambda": True}, r"^A_lambda = True: expected"),
        (FNNSMCGains, {"width": "2"}, r"^width = '2': expected a finite number > 0"),
        (FNNSMCGains, {"centres": ["-1", "1"]}, r"^centres\[0\] = '-1': expected a non-empty"),
        (ComputedTorqueGains, {"k_p": "400"}, r"^k_p = '400': expected a finite number ≥ 0"),
    ],
)
def test_a_gain_given_as_a_string_is_refused(gains, keywords, message):
    with pytest.raises(InvalidParameterError, match=message):
        gains(**keywords)


def test_a_degenerate_rule_base_is_refused_naming_the_twin_rules():
    """Two rules with the same centres and widths on every input are one rule twice."""
    with pytest.raises(InvalidParameterError, match=r"^FNNState: rules 1 and 3 have the same"):
        FNNState.uniform_grid(2, 2, np.array([0.0, 1.0, 2.0, 1.0]), 2.0)
    c = np.array([[0.0, 1.0], [0.0, 0.0]])  # distinct on the first input: two rules
    FNNState(W=np.zeros((2, 1)), c=c, b=np.ones((2, 2)))
    with pytest.raises(InvalidParameterError, match=r"rules 0 and 1"):
        FNNState(W=np.zeros((2, 1)), c=np.zeros((2, 2)), b=np.ones((2, 2)))


def test_gains_of_numbers_and_arrays_are_accepted():
    gains = FNNSMCGains(k_d=np.array([1.0, 2.0]), k1=np.float64(3.0), centres=np.linspace(-1, 1, 3))
    assert gains.k1 == 3.0
    FNNSMCGains(k_d=[[1.0, 0.0], [0.0, 2.0]])  # a diagonal matrix


@pytest.fixture(scope="module")
def paper():
    return paper_scenario(t_end=0.02)


def _run(scenario, **timing):
    return simulate(
        scenario.plant, scenario.controller, scenario.q0,
        hardware=Hardware(sensor=scenario.sensor), **timing,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("record", "settings", "message"),
    [
        (SimulationOptions, {"integrator": "verlet"}, r"^unknown integrator 'verlet'; known: "),
        (
            SimulationOptions,
            {"stepper": "fast"},
            r"^stepper must be 'auto', 'object' or 'compiled'",
        ),
        (RunLimits, {"velocity": 0.0}, r"^RunLimits\.velocity must be a number > 0 \[rad/s\]"),
        (RunLimits, {"force": math.nan}, r"^RunLimits\.force must be a number > 0 \[N\]"),
        (RunLimits, {"start_tolerance": "1e-8"}, r"^RunLimits\.start_tolerance must be a number"),
        (ContactLaw, {"model": "sticky"}, r"^contact model 'sticky' is not one of unilateral, "),
        (ContactLaw, {"model": "hunt-crossley"}, r"^contact stiffness must be > 0 \[N/m\]; got 0"),
        (ContactLaw, {"restitution": 1.5}, r"^contact restitution must be in \[0, 1\]; got 1\.5"),
        (ContactLaw, {"friction_coefficient": -0.1}, r"^contact friction_coefficient must be ≥ 0"),
    ],
)
def test_a_simulation_record_names_the_value_it_refuses(record, settings, message):
    with pytest.raises(InvalidParameterError, match=message):
        record(**settings)


def test_run_limits_may_be_infinite_and_the_tightest_stops_the_run(paper):
    assert RunLimits(force=math.inf).force == math.inf
    with pytest.raises(SimulationDiverged, match=r"velocity limit 1e-06 rad/s"):
        _run(paper, t_end=0.01, dt=1e-4, options=SimulationOptions(limits=RunLimits(velocity=1e-6)))


@pytest.mark.parametrize(
    "timing, message",
    [
        ({"t_end": 5e-5, "dt": 1e-4}, r"^t_end = 5e-05 s is shorter than one step dt = 0\.0001 s"),
        ({"t_end": "1", "dt": 1e-4}, r"^t_end must be a finite positive number \[s\]; got '1'"),
        ({"t_end": 0.01, "dt": True}, r"^dt must be a finite positive number \[s\]; got True"),
        ({"t_end": 0.01, "dt": -1e-4}, r"^dt must be a finite positive number"),
    ],
)
def test_simulate_refuses_a_run_shorter_than_a_step_and_non_numbers(paper, timing, message):
    with pytest.raises(InvalidParameterError, match=message):
        _run(paper, **timing)


def test_a_duration_that_is_not_a_whole_number_of_steps_is_rounded_down_with_a_warning(
    paper, caplog
):
    with caplog.at_level(logging.WARNING, logger="hybridctl.simulation.loop"):
        result = _run(paper, t_end=0.00105, dt=2e-4)  # 5.25 steps
    assert len(result) == 6 and result.t[-1] == pytest.approx(1e-3)
    assert result.t[-1] <= 0.00105
    assert "t_end = 0.00105 s is not a multiple of dt = 0.0002 s: the run takes 5 steps" in (
        caplog.text
    )
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="hybridctl.simulation.loop"):
        assert len(_run(paper, t_end=1.2e-3, dt=1e-4)) == 13  # 11.999… steps: a whole number
    assert "not a multiple" not in caplog.text


# ------------------------------------------------------------------------------ step size
def test_the_step_limit_of_the_paper_law_is_its_damping_on_the_inertia():
    """ω = (k_d + b)/M_11 = 200.5 1/s and κ = k1 k_d/M_11 = 2000 1/s² at the paper's start
    (M = I): semi-implicit Euler is stable below dt* with ω dt* + κ dt*²/2 = 2."""
    limit = FNNSMCGains.paper().step_limit(np.eye(2), 0.5)
    assert limit.rate == pytest.approx(200.5) and limit.stiffness == pytest.approx(2000.0)
    dt = limit.largest_step
    assert limit.step_number(dt) == pytest.approx(2.0)
    assert 5e-3 < dt < 1e-2  # the paper's case tracks at 5 ms and drifts off at 10 ms
    # the scalar test equation of semi-implicit Euler: stable just below dt*, not just above
    for factor, stable in ((0.99, True), (1.01, False)):
        h = factor * dt
        step = np.array([[1.0 - limit.stiffness * h * h, h * (1.0 - limit.rate * h)],
                         [-limit.stiffness * h, 1.0 - limit.rate * h]])  # fmt: skip
        assert (np.abs(np.linalg.eigvals(step)).max() < 1.0) == stable


@pytest.mark.parametrize("dt, warned", [(1e-2, True), (1e-1, True), (1e-3, False)])
def test_a_step_too_large_for_the_closed_loop_is_named_before_the_run(dt, warned, caplog):
    scenario = paper_scenario(t_end=0.2, dt=dt)
    with caplog.at_level(logging.WARNING, logger="hybridctl.simulation.loop"):
        try:
            scenario.run(progress=False)
        except Exception as error:  # at 0.1 s the run diverges: its message uses ‖·‖₂
            assert dt == 1e-1 and "‖v⁺‖₂ = " in str(error) and "≥ the velocity limit" in str(error)
    messages = [r.getMessage() for r in caplog.records if "too large" in r.getMessage()]
    assert bool(messages) == warned
    if warned:
        (message,) = messages
        assert message.startswith(f"dt = {dt:g} s is too large for the closed loop")
        assert f"ω·dt = {200.5 * dt:.4g}" in message and "k_d = 200 N·m·s/rad" in message
        assert "take dt < 0.00952 s" in message


def test_the_divergence_message_names_the_norm_the_check_uses():
    from hybridctl.hardware import IdealForceSensor
    from hybridctl.simulation.divergence import divergence_error, is_runaway

    def message(v, lam):
        assert is_runaway(np.zeros(2), v, lam, False, 1e3, 1e10)
        return str(
            divergence_error(0.1, 1, v, lam, plant_kind="rigid", sensor=IdealForceSensor(),
                             force_feedback=True, limits=(1e3, 1e10))
        )  # fmt: skip

    v = np.array([800.0, 700.0])  # ‖v‖₂ = 1063 ≥ 1000 although ‖v‖∞ = 800 < 1000
    assert f"‖v⁺‖₂ = {np.linalg.norm(v):.3e} rad/s ≥ the velocity limit 1e+03" in message(
        v, np.ones(1)
    )
    huge = np.full(2, 1e300)  # the norm does not overflow in the message
    assert "‖v⁺‖₂ = 1.414e+300 rad/s" in message(huge, np.ones(1))
    assert "a non-finite constraint force λ" in message(np.ones(2), np.array([np.nan]))
    assert "‖λ‖₂ = 2.000e+10 N ≥ the force limit 1e+10 N" in message(np.ones(2), np.array([2e10]))


UR5_JOINTS = [
    f"{part}_joint"
    for part in ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"spec": None}, r"^the robot must be a model name or the path of a URDF file; got None"),
        ({"spec": 3}, r"^the robot must be a model name .*; got 3 \(int\)"),
        ({"spec": "ur5", "ee_frame": 3}, r"^ee_frame must be a frame name \(a string\).*got 3"),
        (
            {"spec": "ur5", "locked_joints": UR5_JOINTS},
            r"^locked_joints locks every joint of ur5 .*: leave at least one joint free",
        ),
    ],
)
def test_a_robot_is_named_by_a_string_and_keeps_a_joint_free(arguments, message):
    with pytest.raises(robots.InvalidRobotParameter, match=message):
        robots.load(**arguments)


def test_compare_refuses_a_list_that_names_no_controller(tmp_path, capsys):
    from hybridctl.cli.commands import main

    assert main(["compare", "paper", "--controllers", ",", "--out", str(tmp_path)]) == 2
    assert "--controllers names no controller (',')" in capsys.readouterr().err


def test_a_run_refuses_a_configuration_that_is_not_numbers_and_an_observer_that_does_not_fit(
    paper,
):
    with pytest.raises(robots.InvalidStateError, match=r"q \(configuration\) must be 2 numbers"):
        _run_from(paper, "abc")
    with pytest.raises(InvalidParameterError, match=r"observer must accept four arguments"):
        _run_from(paper, paper.q0, observer=lambda t: None)


def _run_from(scenario, q0, **options):
    return simulate(
        scenario.plant, scenario.controller, q0, t_end=1e-3, dt=1e-4,
        hardware=Hardware(sensor=scenario.sensor), **options,
    )  # fmt: skip


def test_constraint_terms_refuse_a_velocity_of_the_wrong_length(paper):
    with pytest.raises(robots.InvalidStateError, match=r"v \(velocity\) must have shape \(2,\)"):
        paper.constraint.jacobian_dot_times_v(paper.q0, np.zeros(5))


def test_a_branch_hint_of_the_wrong_shape_is_named():
    from constraints import InvalidConstraint, Plane, SurfaceConstraint

    arm = robots.load("paper_2link")
    with pytest.raises(InvalidConstraint, match=r"branch_hint must be 1 finite tangent direct"):
        SurfaceConstraint(arm, Plane(point=[0, 0, 0], normal=[1, 0, 0]), branch_hint=np.zeros(7))


@pytest.mark.parametrize("command", ["run", "world", "study"])
@pytest.mark.parametrize(
    ("content", "says"),
    [(bytes(range(128, 256)), "is not a text file (not UTF-8 at byte 0)"),
     (b"[robot\nmodel = ", "is not valid TOML")],
    ids=["binary", "broken"],
)  # fmt: skip
def test_a_file_that_is_not_toml_text_gets_one_line_naming_it(tmp_path, capsys, command, content,
                                                               says):  # fmt: skip
    from hybridctl.cli.commands import main

    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    arguments = {
        "run": ["run", str(path), "--out", str(tmp_path / "out")],
        "world": ["run", "paper", "--world", str(path), "--out", str(tmp_path / "out")],
        "study": ["study", str(path), "--out", str(tmp_path / "study")],
    }[command]
    assert main(arguments) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert f"'{path}' {says}" in line and re.match(r"hybridctl( study)?: error: ", line)


@pytest.mark.parametrize(
    "timing, cause",
    [
        ({"t_end": 1e300, "dt": 1e-4}, r"t_end = 1e\+300 s at dt = 0\.0001 s"),
        ({"t_end": 10.0, "dt": 1e-300}, r"t_end = 10 s at dt = 1e-300 s"),
        ({"t_end": 10.0, "dt": 1e-12}, r"t_end = 10 s at dt = 1e-12 s"),
    ],
)
def test_a_run_too_long_for_the_memory_is_refused_with_its_estimate(paper, timing, cause):
    from hybridctl.budget import TooMuchWork

    with pytest.raises(TooMuchWork, match=rf"^{cause} asks for .* steps .* GiB, over the limit"):
        _run(paper, **timing)


def test_the_memory_limit_is_configurable_and_checked(paper, monkeypatch):
    from hybridctl.budget import TooMuchWork, memory_limit

    monkeypatch.setenv("HYBRIDCTL_MEMORY_LIMIT", "1e-6")  # 1 kiB: a 0.01 s run is over it
    with pytest.raises(TooMuchWork, match=r"over the limit of 1e-06 GiB"):
        _run(paper, t_end=0.01, dt=1e-4)
    monkeypatch.setenv("HYBRIDCTL_MEMORY_LIMIT", "lots")
    with pytest.raises(InvalidParameterError, match="HYBRIDCTL_MEMORY_LIMIT must be a positive"):
        memory_limit()


@pytest.mark.parametrize(
    "reference, message",
    [
        ({"end_margin": 1e6}, r"^t_end \+ end_margin = 1e\+06 s at sample_dt = 0\.002 s asks for"),
        ({"sample_dt": 1e-9}, r"at sample_dt = 1e-09 s asks for .* inverse-kinematics samples"),
        ({"sample_dt": 100.0}, r"^sample_dt = 100 s leaves 1 sample\(s\) of the path"),
    ],
)
def test_a_path_sampled_beyond_the_memory_or_too_coarsely_is_refused(reference, message):
    from hybridctl.exceptions import ScenarioError

    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    spec["reference"] |= reference
    with pytest.raises((InvalidParameterError, ScenarioError), match=message):
        build_scenario(spec, t_end=0.5)


def test_a_study_of_a_billion_samples_is_refused_before_any_trial():
    from hybridctl.budget import TooMuchWork
    from hybridctl.studies import Axis, Study, normal
    from hybridctl.studies.sampling import expand

    axis = Axis("plant.stiffness", distribution=normal(1e6, 1e5, seed=3))
    study = Study("huge", "paper", axes=(axis,), samples=10**9)
    with pytest.raises(TooMuchWork, match=r"samples = 1000000000 .* asks for 1e\+09 trials"):
        expand(study, study.base_scenario())


def test_a_plant_and_a_controller_on_arms_of_other_joints_are_refused_before_the_run(paper):
    ur5 = get_scenario("ur5-plane", t_end=0.01)
    with pytest.raises(
        InvalidParameterError, match=r"controller's model is the robot 'paper_2link'"
    ):
        simulate(ur5.plant, paper.controller, ur5.q0, t_end=0.01, dt=5e-4)


def test_a_reference_built_for_another_arm_is_named_before_the_controller_is_built():
    from hybridctl.references import PaperReference

    ur5 = get_scenario("ur5-plane", t_end=0.01)
    for name in ("computed-torque", "fnn-smc-sampled"):
        with pytest.raises(
            InvalidParameterError,
            match=r"^the reference PaperReference gives 1 independent coordinates q_a, .*\('ur5'"
            r" on 1 surface\(s\), 5 independent coordinates\) needs 5",
        ):
            registry.controller(name, ur5.constraint, PaperReference(), None)


@pytest.mark.parametrize(
    "amplitude, frequency, message",
    [
        (1.0, 400.0, r"^the reference asks joint 'joint1' for a speed of 400 rad/s at t = 0 s, "
         r"beyond its limit 100 rad/s \(URDF\)"),
        (1e-3, 5000.0, r"^the reference asks joint 'joint\d' for an effort .* N·m at t = .*beyond "
         r"its limit 1000 N·m \(URDF\)"),
    ],
    ids=["velocity", "torque"],
)  # fmt: skip
def test_a_reference_the_arm_cannot_follow_is_refused_before_the_run(
    paper, amplitude, frequency, message
):
    """q₁,d = A sin ωt asks for A ω [rad/s] and A ω² [rad/s²]: over the URDF's limits it is
    refused by simulate before the first step, naming the joint, the time and the limit."""
    from hybridctl.references import PaperReference

    controller = paper.controller
    controller.reference = PaperReference(amplitude=amplitude, frequency=frequency)
    with pytest.raises(InvalidParameterError, match=message):
        _run(paper, t_end=0.02, dt=1e-4)


def test_a_path_faster_than_the_arm_is_refused_from_its_scenario_file():
    """A wiping circle of 1 µs per turn (10⁵ m/s) on the UR5 is refused, not run."""
    scenario = build_scenario(_changed("ur5-plane", "reference.period", 1e-6), t_end=0.2)
    with pytest.raises(InvalidParameterError, match=r"for a speed of .* beyond its limit 3.15 rad"):
        simulate(scenario.plant, scenario.controller, scenario.q0, t_end=0.2, dt=scenario.dt)


def test_a_push_the_arm_cannot_hold_is_refused_naming_the_static_load():
    """τ_d includes the push J_Φᵀ λ_d: 2 kN on the UR5's table is beyond its wrist's 28 N·m at
    rest, so the advice is another posture or a smaller force, not a slower path."""
    scenario = build_scenario(_changed("ur5-plane", "reference.force", 2000.0), t_end=0.2)
    with pytest.raises(
        InvalidParameterError,
        match=r"for an effort \(M q̈_d \+ C q̇_d \+ G \+ J_Φᵀ λ_d\) of .* N·m at t = .* s, beyond "
        r"its limit .* the arm's weight and the push alone need .* choose another posture or a "
        r"smaller force$",
    ):
        simulate(scenario.plant, scenario.controller, scenario.q0, t_end=0.2, dt=scenario.dt)


def test_a_scenario_s_robot_chain_selects_the_limb_and_is_checked():
    """[robot] chain goes to robots.load(chain=): on the UR5 the chain to tool0 is the arm."""
    scenario = build_scenario(_changed("ur5-plane", "robot.chain", "tool0"), t_end=0.01)
    assert scenario.constraint.robot.nv == 6
    with pytest.raises(ScenarioKeyError, match=r"^robot\.chain = 3: expected"):
        validate_spec(_changed("ur5-plane", "robot.chain", 3))
    with pytest.raises(ScenarioError, match=r"^\[robot\]: frame 'hand' does not exist"):
        build_scenario(_changed("ur5-plane", "robot.chain", "hand"), t_end=0.01)
