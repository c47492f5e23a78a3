"""A wrist force sensor that carries a tool (hybridctl.hardware.sensors.WristForceSensor): what it
reads, what the library's compensation takes out, and a run in which the tool's weight decides
the force the arm really applies."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl import simulate
from hybridctl.hardware.sensors import (
    ZEROING_SAMPLES,
    WristForceSensor,
    contact_multipliers,
    tool_motion,
    wrist_reading,
)
from hybridctl.scenarios import get_scenario
from hybridctl.simulation.options import SimulationOptions
from hybridctl.world import World, WorldError
from hybridctl.world.components import world_from_option, world_run

GRAVITY = np.array([0.0, 0.0, -9.81])


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


@pytest.mark.parametrize(
    ("normal", "uncompensated"),
    [((0.0, 0.0, 1.0), 0.19), ((0.0, 0.0, -1.0), 19.81)],
    ids=["table-below", "ceiling-above"],
)
def test_an_uncompensated_1kg_tool_makes_a_10N_push_read_0_2_or_19_8_N(normal, uncompensated):
    """The surface pushes the tool 10 N along its normal; a 1 kg tool hangs below the sensor.
    On a table the weight cancels most of the push, under a ceiling it adds to it. The
    compensation (the weight taken out, no zeroing offset here) gives back 10 N either way."""
    normals = np.array([normal])
    force = 10.0 * normals[0]  # the surface's force on the tool: its push, along ∇φ
    rotation = _random_rotation(np.random.default_rng(0))  # the sensor's frame does not matter
    reading = wrist_reading(force, rotation, np.zeros(3), 1.0, GRAVITY)
    raw = contact_multipliers(reading, rotation, np.zeros(3), 0.0, GRAVITY, normals)
    compensated = contact_multipliers(reading, rotation, np.zeros(3), 1.0, GRAVITY, normals)
    assert -raw[0] == pytest.approx(uncompensated, abs=1e-12)  # a push is λ < 0 (−∇φ λ = F)
    assert -compensated[0] == pytest.approx(10.0, abs=1e-12)


def test_the_compensation_recovers_lambda_whatever_the_frame_friction_and_bias():
    """Property: for random rotations, normals, friction in the tangent plane and biases, the
    zeroed and gravity-compensated reading of a tool at rest gives λ exactly; a tool in free
    fall (a_c = g) weighs nothing, so the raw reading is then the contact force alone."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        rotation = _random_rotation(rng)
        normal = rng.normal(size=3)
        normal *= rng.uniform(0.5, 2.0) / np.linalg.norm(normal)  # ∇φ of any length
        lam = rng.uniform(-30.0, 0.0)
        tangent = np.cross(normal, rng.normal(size=3))
        force = -normal * lam + tangent
        bias = rng.normal(size=3)
        mass = rng.uniform(0.1, 5.0)
        reading = wrist_reading(force, rotation, np.zeros(3), mass, GRAVITY) + bias
        recovered = contact_multipliers(reading, rotation, bias, mass, GRAVITY, normal[None])
        assert recovered[0] == pytest.approx(lam, rel=1e-12, abs=1e-12)
        falling = wrist_reading(force, rotation, GRAVITY, mass, GRAVITY)
        np.testing.assert_allclose(rotation @ falling, force, atol=1e-12)


def test_the_compiled_tool_motion_matches_pinocchio_frame_functions():
    """R and ċ from Pinocchio's data (the compiled path) against the frame placement and the
    frame Jacobian at the centre of mass (the object path), at random states."""
    scenario = get_scenario("ur5-plane")
    robot, frame = scenario.plant.robot, scenario.constraint.frame
    views = robot.views(robot.frame_id(frame))
    com = np.array([0.01, -0.02, 0.1])
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, v = robot.random_configuration(rng), rng.normal(size=robot.nv)
        robot.compute_terms(q, v)
        rotation, velocity = tool_motion(views, com)
        np.testing.assert_allclose(rotation, robot.frame_placement(q, frame)[:3, :3], atol=1e-13)
        np.testing.assert_allclose(velocity, robot.frame_jacobian(q, frame, com) @ v, atol=1e-12)


def _tool_world(compensation: str, **force: float) -> World:
    return World.from_table(
        {
            "preset": "realistic",
            "tool": {"mass": 1.0, "com": [0.0, 0.0, 0.1], "compensation": compensation},
            "sensors": {"force": {"noise": 0.05, "latency": 1, **force}},
        }
    )


@pytest.fixture(scope="module")
def tool_runs():
    """ur5-plane for 1.2 s in realistic with a 1 kg tool on a wrist sensor with a 2 N bias,
    compensated and not."""
    runs = {}
    for compensation in ("gravity", "none"):
        world = _tool_world(compensation, bias=2.0)
        scenario = get_scenario("ur5-plane", t_end=1.2, world=world)
        runs[compensation] = scenario.run(progress=False)
    return runs


def _mean_push(result, start: float = 0.6) -> tuple[float, float]:
    """The true push −λ and the desired one, averaged over t ≥ start [N]."""
    window = result.t >= start
    return float(-result.lam[window, 0].mean()), float(-result.lam_d[window, 0].mean())


def test_the_compensated_wrist_sensor_holds_the_desired_push(tool_runs):
    result = tool_runs["gravity"]
    push, desired = _mean_push(result)
    assert push == pytest.approx(desired, abs=0.1)
    assert result.metadata["sensor"]["kind"] == "wrist"
    assert result.metadata["sensor"]["zeroing_offset"] == pytest.approx([2.0] * 3, abs=0.02)
    assert result.in_contact[result.t >= 0.2].all()


def test_without_compensation_the_arm_pushes_the_tool_weight_more(tool_runs):
    """Tool below the sensor on a table: the reading is the push less 9.81 N (plus the 2 N bias
    along the sensor's axes), so the force loop pushes harder by the weight. The sign: the arm
    presses the table with about 19.8 N, not 0.2 N."""
    push, desired = _mean_push(tool_runs["none"])
    result = tool_runs["none"]
    rotation = result.plant_constraint.robot.frame_placement(
        result.q[-1], result.plant_constraint.frame
    )[:3, :3]
    bias_along_normal = float((rotation @ np.full(3, 2.0))[2])  # the table's normal is +z
    assert push - desired == pytest.approx(9.81 - bias_along_normal, abs=0.15)


def test_the_object_path_reads_what_the_compiled_step_reads():
    """The same run through the object stepper (the reading from Pinocchio's frame functions)
    and the compiled one (from its data arrays): the same measured force."""
    world = _tool_world("gravity", resolution=0.01)
    scenario = get_scenario("ur5-plane", t_end=0.1, world=world)
    results = {}
    for stepper in ("object", "compiled"):
        setup = world_run(world, scenario.plant, scenario.q0, scenario.dt)
        results[stepper] = simulate(
            setup.plant,
            scenario.controller,
            setup.q0,
            scenario.v0,
            t_end=scenario.t_end,
            dt=scenario.dt,
            hardware=setup.hardware,
            progress=False,
            options=SimulationOptions(stepper=stepper),
        )
    measured = [results[s].lam_measured[:, 0] for s in ("object", "compiled")]
    assert np.abs(measured[0]).max() > 5.0
    np.testing.assert_allclose(measured[0], measured[1], rtol=0, atol=1e-9)


def test_the_zeroing_offset_is_the_bias_and_the_averaged_noise():
    scenario = get_scenario("ur5-plane")
    robot = scenario.plant.robot
    sensor = WristForceSensor(
        robot, scenario.constraint.frame, scenario.q0, 1.5, (0, 0, 0.05), noise=0.3,
        bias=[1.0, -2.0, 0.5], seed=4, drift=0.01,
    )  # fmt: skip
    sensor.reset(1, 5e-4)
    np.testing.assert_allclose(sensor.offset, [1.0, -2.0, 0.5], atol=4 * 0.3 / ZEROING_SAMPLES**0.5)
    left = sensor.describe()["uncompensated"]
    assert left["zeroing_noise_N"] == pytest.approx(0.03)
    assert (left["drift_N_per_sqrt_s"], left["resolution_N"]) == (0.01, 0.0)
    assert "weight_N" not in left
    with pytest.raises(Exception, match=r"bias must be a scalar or have 3 entries \(one per"):
        WristForceSensor(robot, scenario.constraint.frame, scenario.q0, 1.0, bias=[1, 2]).reset(
            1, 5e-4
        )


def test_a_tool_is_refused_where_it_means_nothing():
    with pytest.raises(
        WorldError, match=r"^world\.tool\.com: a centre of mass is given for a tool of mass 0"
    ):
        World.from_table({"tool": {"com": [0, 0, 0.1]}})
    with pytest.raises(WorldError, match=r"^world\.tool\.mass"):
        World.from_table({"tool": {"mass": -1.0}})
    with pytest.raises(WorldError, match=r"^world\.tool\.com"):
        World.from_table({"tool": {"mass": 1.0, "com": [0, 0]}})
    assert world_from_option("realistic+tool-1kg").tool.mass == 1.0
    assert World.from_table({"tool": "tool-1kg-uncompensated"}).tool.compensation == "none"


def test_a_mujoco_world_run_writes_the_model_it_simulated(tmp_path):
    """plant.xml of a run in a world is the true arm's model (perturbed masses, the tool), not
    the scenario's nominal one."""
    pytest.importorskip("mujoco")
    from hybridctl.results.outputs import run_scenario

    world = world_from_option("realistic+tool-1kg")
    scenario = get_scenario("ur5-plane", t_end=0.01, plant="mujoco", world=world)
    run_scenario(scenario, tmp_path, replay=False, progress=False, world=world)
    written = (tmp_path / "plant.xml").read_text()
    assert 'name="hybridctl_tool"' in written
    assert written != scenario.plant._xml
