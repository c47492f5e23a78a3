"""A scenario run in a world: the plant on the true arm (plant.urdf) and surfaces, the
controller on the nominal model, the world's sensor, control rate and actuators."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl.scenarios import get_scenario
from hybridctl.scenarios.paper import paper_constraint
from hybridctl.world import World, WorldError


def test_the_residual_holds_with_the_true_arm_and_fails_with_the_nominal_one(tmp_path):
    scenario = get_scenario("paper", t_end=0.2)
    world = World.from_table({"arm": {"mass_scale": 1.2}})
    result = scenario.run(progress=False, world=world, folder=tmp_path)
    assert (tmp_path / "plant.urdf").is_file()
    assert result.metadata["world"]["drawn"]["mass_scale"] == [1.2, 1.2]
    true_residual = result.dynamics_residual()  # the model rebuilt from the run: plant.urdf
    assert true_residual.passes(1e-6), true_residual
    nominal_residual = result.dynamics_residual(paper_constraint())
    assert nominal_residual.relative > 1e-2
    assert not nominal_residual.passes(1e-6)


def test_a_world_with_sampled_control_holds_the_torque_and_limits_it(tmp_path):
    scenario = get_scenario("paper", t_end=0.05, controller="fnn-smc-bl")
    scenario.controller = type(scenario.controller)(
        scenario.constraint,
        scenario.controller.reference,
        scenario.controller.gains.__class__(
            A_lambda=0.5, switching="boundary-layer", boundary_layer=0.05
        ),
    )
    world = World.from_table(
        {
            "control": {"rate": 1000.0},
            "sensors": {"force": {"latency": 1, "noise": 0.01}},
            "actuators": {"torque_limit": [40.0, 20.0]},
        }
    )
    result = scenario.run(progress=False, world=world, folder=tmp_path)
    assert result.metadata["control"]["period_steps"] == 10
    assert result.metadata["stepper"] == "compiled"
    blocks = result.tau[:500].reshape(-1, 10, 2)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], 10, axis=1))
    assert (np.abs(result.tau) <= np.array([40.0, 20.0])).all()


def test_what_is_not_simulated_is_said_before_the_run(tmp_path):
    scenario = get_scenario("paper", t_end=0.05)
    world = World.from_table({"contact": {"model": "bilateral", "friction": 0.2}})
    with pytest.raises(WorldError, match="friction on a bilateral constraint is not simulated"):
        scenario.run(progress=False, world=world, folder=tmp_path)


def test_the_command_line_refuses_what_is_not_simulated_in_one_line(tmp_path, capsys):
    from hybridctl.cli.commands import main

    world = tmp_path / "world.toml"
    world.write_text('[contact]\nmodel = "bilateral"\nfriction = 0.2\n')
    code = main(["paper", "--world", str(world), "--t-end", "0.05", "--out", str(tmp_path)])
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and "world.contact.friction" in error


def test_an_ideal_force_sensor_stays_ideal_under_sampled_control(tmp_path):
    """A world that only lowers the control rate keeps the force of the same instant (the
    sensor spec's latency 0 at the control rate): the held command's force feedback is solved
    with λ at every step."""
    scenario = get_scenario("paper", t_end=0.02)
    world = World.from_table({"control": {"rate": 1000.0}})
    result = scenario.run(progress=False, world=world, folder=tmp_path)
    assert result.metadata["sensor"]["kind"] == "ideal"
    assert result.metadata["control"]["period_steps"] == 10


def test_a_start_where_the_jacobian_vanishes_is_brought_onto_a_moved_wall(tmp_path):
    """The paper's folded start (0, π) has J_Φ = 0: Newton has no direction there, so the start
    is projected onto the wall moved by 2 mm from a nudged configuration, the nearest one."""
    scenario = get_scenario("paper", t_end=0.01)
    world = World.from_table({"surface": {"offset": 0.002}})
    result = scenario.run(progress=False, world=world, folder=tmp_path)
    assert abs(result.phi[0, 0]) <= 1e-10  # on the true wall
    assert np.linalg.norm(result.q[0] - scenario.q0) < 0.1  # the nearest branch, not a far one


def test_a_task_space_law_stopped_by_the_folded_arm_is_told_it_is_a_singularity(tmp_path):
    """The paper's arm folded (tip at its base, J_x → 0): a task-space law loses authority and
    its divergence names the kinematic singularity, not its force loop."""
    from hybridctl.exceptions import SimulationDiverged

    scenario = get_scenario("paper", t_end=0.05, controller="hybrid-rc", sensor="sampled")
    world = World.from_table(
        {
            "arm": {"mass_scale": 0.85},
            "surface": {"offset": -0.0012},
            "sensors": {"force": {"rate": 1000.0, "latency": 2}},
        }
    )
    with pytest.raises(SimulationDiverged, match="kinematic singularity: σ_min\\(J_x\\)") as error:
        scenario.run(progress=False, world=world, folder=tmp_path)
    assert "integral" not in str(error.value)


def test_a_state_the_correction_cannot_bring_back_is_a_divergence_not_a_crash(tmp_path):
    """A runaway that leaves the wall where the post-step correction's projection cannot bring
    it back (the paper's folded arm, a moved wall, computed torque's k_f = 10 through a delayed
    sensor) stops as a divergence that says so."""
    from hybridctl.exceptions import SimulationDiverged

    scenario = get_scenario("paper", t_end=0.05, controller="computed-torque", sensor="sampled")
    world = World.from_table(
        {
            "arm": {"mass_scale": 0.85},
            "surface": {"offset": -0.00125},
            "sensors": {"force": {"rate": 1000.0, "latency": 2}},
        }
    )
    with pytest.raises(SimulationDiverged, match="could not bring the state back onto"):
        scenario.run(progress=False, world=world, folder=tmp_path)
