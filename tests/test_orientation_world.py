"""A pad held flat in a world: the push reaches the surface's row only, the pad rocks in the
groove of pad-realistic, the one-sided contacts refuse it by name, and the world metrics and
claims report the orientation error beside the point and force errors, re-derived here from the
true arm's frame rotation and the true surface's normal."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from hybridctl.plant import CompliantPlant
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec
from hybridctl.world import World, WorldError, push_to_multiplier, tool_sides
from hybridctl.world.components import world_run
from hybridctl.world.presets import PAD_RADIUS

PAD = {"kind": "axis-alignment", "axis": "-z"}


@pytest.fixture(scope="module")
def pad_scenario():
    """ur5-plane with the tool's −z held along the table's normal, 0.2 s."""
    spec = copy.deepcopy(load_spec(SCENARIO_FILES["ur5-plane"]))
    spec["constraint"]["orientation"] = [PAD]
    spec["claims"]["orientation_deg"] = 1.0
    return build_scenario(spec, t_end=0.2)


@pytest.fixture(scope="module")
def groove_run(pad_scenario, tmp_path_factory):
    world = World.from_table({"preset": "pad-realistic"})
    return pad_scenario.run(progress=False, world=world, folder=tmp_path_factory.mktemp("pad"))


def test_the_push_is_the_surface_s_and_the_sides_of_the_orientation_rows_are_plus(pad_scenario):
    constraint, posture = pad_scenario.constraint, np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.3])
    assert tool_sides(constraint, posture).tolist() == [1.0, 1.0, 1.0]
    assert push_to_multiplier(10.0, constraint, posture).tolist() == [-10.0, 0.0, 0.0]
    assert push_to_multiplier([10.0, 1.0, 2.0], constraint, posture).tolist() == [-10.0, -1, -2]


def test_the_groove_rocks_the_pad_and_the_one_sided_contacts_refuse_it(pad_scenario):
    def built(table: dict):
        scenario = pad_scenario
        world = World.from_table(table)
        return world_run(world, scenario.plant, scenario.q0, 5e-4, sides=scenario.sides)

    pad = built({"preset": "pad-realistic"})
    assert isinstance(pad.plant, CompliantPlant) and pad.plant.pad_radius == PAD_RADIUS
    k = pad.plant.stiffness[0]
    assert pad.plant.stiffness[1:] == pytest.approx([k * PAD_RADIUS**2 / 4] * 2)
    with pytest.raises(WorldError, match=r"world\.contact\.model: 'compliant' contact with rows"):
        built({"preset": "realistic"})
    with pytest.raises(WorldError, match=r"world\.contact\.friction"):
        built({"preset": "pad-realistic", "contact": {"friction": 0.2}})
    with pytest.raises(WorldError, match=r"world\.contact\.pad_radius"):
        World.from_table({"preset": "realistic", "contact": {"pad_radius": 0.02}})


def test_the_orientation_error_is_the_true_axis_to_the_true_normal(groove_run):
    result = groove_run
    true = result.rebuild_constraint()
    table = true.parts[0].surfaces[0]
    robot = true.robot
    expected = []
    for q in result.q[result.t >= 0.1]:
        x = robot.frame_position(q, "tool0")
        normal = table.gradient(x) / np.linalg.norm(table.gradient(x))
        held = -robot.frame_placement(q, "tool0")[:3, 2]
        expected.append(np.arccos(np.clip(held @ normal, -1.0, 1.0)))
    angles = result.orientation_errors(0.1)
    assert angles.shape == (len(expected), 1)
    np.testing.assert_allclose(angles[:, 0], expected, atol=1e-7)
    assert np.max(expected) > 1e-6  # the pad rocks: the check can fail
    metrics = result.world_metrics(0.1, constraint=true)
    assert metrics.orientation_error_max == pytest.approx(max(expected), abs=1e-7)
    assert np.isfinite([metrics.tool_error_max, metrics.force_error_max]).all()
    assert result.normal_push(true).shape == (len(result.t), 1)  # the surface's row only
    # what the contact bounds is the surface's row's: the pad's torques and angles left out
    push = -result.contact_sides()[0] * result.lam[:, 0]
    late = result.t >= 0.1
    assert result.time_pulling(0.1) == np.count_nonzero(late & (push < -1e-6)) * result.dt
    assert metrics.phi_max == np.abs(result.phi[late, 0]).max()


def test_the_claims_report_the_orientation_beside_the_point_and_the_force(pad_scenario, groove_run):
    from hybridctl.results.report import run_claims

    claims = {claim.name: claim for claim in run_claims(pad_scenario, groove_run)}
    true = claims["orientation error on the true surface"]
    assert true.unit == "deg" and true.claimed == "≤ 1.0 deg"
    assert true.measured == pytest.approx(np.degrees(groove_run.orientation_errors(0.1).max()))
    assert "tool-point error on the true surface" in claims
    assert "normal force error (true contact force)" in claims
    assert claims["orientation error on the nominal surface"].unit == "deg"


def test_a_moved_expression_surface_is_an_expression_rebuilt_from_its_text() -> None:
    """The true world moves an expression surface by its text, so a run's metadata rebuilds
    it (the true-world figures and replay of panda-polish): the same φ, ∇φ and ∇²φ as the
    nominal surface at x − shift."""
    from constraints import ImplicitSurface, surface_from_description
    from hybridctl.world.surface import _translated

    sheet = ImplicitSurface.from_expression("z - 0.40 + 0.8*(x - 0.484)**2 + 0.5*y**2 + sin(y)")
    shift = np.array([-1.3e-4, 3.0e-5, 0.002])
    moved = surface_from_description(_translated(sheet, shift).describe())
    for x in np.random.default_rng(1).normal(0.3, 0.2, size=(5, 3)):
        assert moved.value(x) == pytest.approx(sheet.value(x - shift), abs=1e-15)
        np.testing.assert_allclose(moved.gradient(x), sheet.gradient(x - shift), atol=1e-14)
        np.testing.assert_allclose(moved.hessian(x), sheet.hessian(x - shift), atol=1e-14)
