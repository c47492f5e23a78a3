"""Surfaces that move, in scenario files: ``[constraint.motion]`` builds a moving constraint and
a carried reference, the shipped conveyor runs on them, and bad motion keys are refused in one
line before anything runs."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from constraints import MovingSurface, MovingSurfaceConstraint, Plane
from constraints.motion import Rotation, Translation
from hybridctl.references import CarriedPathReference
from hybridctl.scenarios import SCENARIO_FILES, get_scenario
from hybridctl.scenarios.schema import ScenarioKeyError, validate_spec
from hybridctl.scenarios.spec import build_scenario, load_spec

BELT = Plane([0.0, 0.0, 0.389], [0.0, 0.0, 1.0])
BELT_MOTION = Translation([0.0, -0.1, 0.0], ramp=0.5)


@pytest.fixture(scope="module")
def conveyor():
    return get_scenario("conveyor", t_end=0.3)


def test_the_shipped_conveyor_is_a_belt_carrying_its_circle(conveyor):
    constraint, reference = conveyor.constraint, conveyor.controller.reference
    assert isinstance(constraint, MovingSurfaceConstraint)
    assert isinstance(reference, CarriedPathReference)
    assert constraint.moving_surfaces[0].motion.describe() == BELT_MOTION.describe()
    for t in (0.0, 0.1, 0.3):
        carried = reference.point(t) - reference.body_path(t)
        np.testing.assert_allclose(carried, BELT_MOTION.state(t).p, atol=1e-6)


def test_the_conveyor_keeps_the_tool_on_the_moving_belt(conveyor):
    """Φ re-evaluated along the log on an independent moving constraint, the tool on the
    carried circle and the force, from a scenario file (as examples/conveyor.py does in
    Python)."""
    result = conveyor.run()
    assert result.metadata["stepper"] == "object"
    check = MovingSurfaceConstraint(
        conveyor.constraint.robot, MovingSurface(BELT, BELT_MOTION), "tool0"
    )
    worst = 0.0
    for t, q in zip(result.t, result.q, strict=True):
        check.set_time(t)
        worst = max(worst, float(np.abs(check.phi(q)).max()))
    assert worst <= 1e-9 + 1e-15
    points = np.array([check.point(q) for q in result.q])
    reference = conveyor.controller.reference
    assert np.linalg.norm(points - reference.point(result.t), axis=1).max() <= 1e-3
    assert result.force_tracking_error(0.0) <= 0.5


def test_a_turntable_is_a_rotation_of_the_surfaces():
    spec = _spec(
        {"kind": "rotation", "axis": [0.0, 0.0, 1.0], "rate": 0.2, "centre": [0.35, 0.0, 0.0]}
    )
    scenario = build_scenario(spec, t_end=0.05)
    motion = scenario.constraint.moving_surfaces[0].motion
    assert motion.describe() == Rotation([0, 0, 1], 0.2, [0.35, 0.0, 0.0]).describe()


def _spec(motion: object) -> dict:
    spec = copy.deepcopy(load_spec(SCENARIO_FILES["conveyor"]))
    spec["constraint"]["motion"] = motion
    return spec


BAD = [
    ({"kind": "conveyor", "velocity": [0, -0.1, 0]},
     "constraint.motion.kind = 'conveyor': expected one of rotation, translation"),
    ({"kind": "translation", "velocity": [0, -0.1]},
     "constraint.motion.velocity = [0, -0.1]: expected 3 finite numbers [m/s]"),
    ({"kind": "translation", "velocity": [0, -0.1, 0], "ramp": -1.0},
     "constraint.motion.ramp = -1.0: expected a finite number ≥ 0 [s]"),
    ({"kind": "rotation", "axis": [0, 0, 0], "rate": 1.0, "centre": [0, 0, 0]},
     "constraint.motion.axis = [0, 0, 0]: expected a direction: 3 finite numbers, not all zero"),
    ({"kind": "translation", "velocity": [0, -0.1, 0], "speed": 1.0},
     "unknown key 'speed' in [constraint.motion] (translation); allowed: acceleration, kind, "
     "ramp, velocity"),
]  # fmt: skip


@pytest.mark.parametrize("motion, message", BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_a_bad_motion_key_is_refused_in_one_line_before_anything_runs(motion, message):
    spec = _spec(motion)
    with pytest.raises(ScenarioKeyError) as schema:
        validate_spec(spec)
    assert str(schema.value).startswith(message), str(schema.value)
    assert "\n" not in str(schema.value)


def test_a_motion_with_orientation_rows_is_refused_naming_both():
    spec = _spec({"kind": "translation", "velocity": [0.0, -0.1, 0.0], "ramp": 0.5})
    spec["constraint"]["orientation"] = [{"kind": "axis-alignment", "axis": "z"}]
    with pytest.raises(ScenarioKeyError, match=r"\[constraint.motion\] with \[\[constraint"):
        validate_spec(spec)


@pytest.mark.xdist_group("every-law")
def test_every_law_holds_a_belt_that_rises_as_it_holds_one_at_rest():
    """Every law of the library on a belt that runs along −y and rises along its normal at
    2 cm/s (∂Φ/∂t ≠ 0, and J̇_Φ v's time terms in the start-up): the tool on the moving belt to
    the correction's tolerance, and tool and force errors within those of the same law on the
    belt at rest, give or take the start-up's push (measured over t ≥ 0.1 s of 0.3 s: at most
    2.5× the tool error, +0.05 N; 3 s figures in docs/moving-surfaces.md)."""
    from hybridctl import registry

    def run(law: str, velocity: list[float]):
        spec = load_spec(SCENARIO_FILES["conveyor"])
        spec["constraint"]["motion"]["velocity"] = velocity
        scenario = build_scenario(spec, controller=law, t_end=0.3)
        result = scenario.run()
        window = np.flatnonzero(result.window(0.1))
        errors = result.tool_point_errors(window).max(), result.force_tracking_error(0.1)
        return scenario.constraint.robot, result, *errors

    rising = Translation([0.0, -0.1, 0.02], ramp=0.5)
    for law in registry.CONTROLLERS:
        arm, result, tool, force = run(law, [0.0, -0.1, 0.02])
        _, _, tool_at_rest, force_at_rest = run(law, [0.0, 0.0, 0.0])
        check = MovingSurfaceConstraint(arm, MovingSurface(BELT, rising), "tool0")
        worst = 0.0
        for t, q in zip(result.t, result.q, strict=True):
            check.set_time(t)
            worst = max(worst, float(np.abs(check.phi(q)).max()))
        assert worst <= 1e-9 + 1e-15, law
        assert tool <= 3.0 * tool_at_rest, (law, tool, tool_at_rest)
        assert force <= force_at_rest + 0.1, (law, force, force_at_rest)
