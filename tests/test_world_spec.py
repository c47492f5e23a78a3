"""The world specification: presets, overrides, one-line errors naming the key, reproducible
draws, descriptions that read back, world files."""

from __future__ import annotations

import json
import math
import zlib

import numpy as np
import pytest

from hybridctl import ScenarioError
from hybridctl.world import (
    PRESETS,
    ArmSpec,
    ContactSpec,
    Normal,
    Uniform,
    World,
    WorldError,
)
from hybridctl.world.presets import EFFECTIVE_MASS


def test_nominal_is_the_default_world_and_changes_nothing():
    nominal = World.preset("nominal")
    assert nominal == World()
    assert nominal.contact.model == "bilateral" and nominal.control.rate == "every-step"
    assert nominal.control.delay == 0 and nominal.actuators.torque_limit is None
    force = nominal.sensors.force
    assert (force.rate, force.latency, force.noise, force.bias, force.filter) == (
        "control", 0, 0.0, 0.0, 0.0,
    )  # fmt: skip
    assert nominal.sensors.encoder.resolution is None
    drawn = nominal.draw(6, 2)
    assert (drawn.mass_scale == 1.0).all() and (drawn.inertia_scale == 1.0).all()
    assert not drawn.com_shift.any() and not drawn.length_offset.any()
    assert drawn.viscous is None and drawn.coulomb is None
    assert not drawn.surface_offset.any() and not drawn.tilt.any()


def test_realistic_preset_holds_what_its_docstring_says():
    world = World.preset("realistic")
    assert world.control.rate == 1000.0 and world.control.delay == 0
    force = world.sensors.force
    assert (force.rate, force.latency, force.noise) == (1000.0, 1, 0.05)
    assert world.sensors.encoder.resolution == 2**17
    assert world.arm.mass_scale == Uniform(low=0.9, high=1.1)
    assert world.surface.offset == 0.002
    contact = world.contact
    assert (contact.model, contact.stiffness, contact.friction) == ("compliant", 1e5, 0.2)
    assert contact.damping == pytest.approx(2.0 * math.sqrt(1e5 * EFFECTIVE_MASS))
    assert contact.damping == pytest.approx(1000.0)  # critical for m_eff = 2.5 kg
    assert world.actuators.torque_limit == "urdf"
    drawn = world.draw(7, 1)
    assert ((drawn.mass_scale >= 0.9) & (drawn.mass_scale <= 1.1)).all()
    assert len(set(drawn.mass_scale.tolist())) == 7  # one draw per link
    assert set(PRESETS) == {
        "nominal",
        "realistic",
        "paper-realistic",
        "paper-wall",
        "pad-realistic",
        "probe-realistic",
    }


@pytest.mark.parametrize(
    ("name", "model"), [("paper-realistic", "groove"), ("paper-wall", "compliant")]
)
def test_the_papers_worlds_are_realistic_with_its_wall_unmoved(name, model):
    paper, realistic = World.preset(name), World.preset("realistic")
    assert paper.contact.model == model and paper.surface.offset == 0.0
    assert paper.contact.stiffness == realistic.contact.stiffness
    assert paper.contact.friction == realistic.contact.friction
    assert (paper.sensors, paper.control, paper.arm) == (
        realistic.sensors, realistic.control, realistic.arm,
    )  # fmt: skip


def test_realistic_means_the_groove_for_the_papers_case():
    from hybridctl.world.components import world_from_option

    assert world_from_option("realistic", "paper") == World.preset("paper-realistic")
    assert world_from_option("realistic", "paper-push") == World.preset("paper-wall")
    assert world_from_option("realistic", "ur5-plane") == World.preset("realistic")


def test_overrides_replace_values_and_merge_sections():
    world = World.from_table(
        {
            "preset": "realistic",
            "seed": 3,
            "arm": {"mass_scale": 1.05, "viscous": [0.1, 0.2]},
            "contact": {"friction": 0.5},
            "sensors": {"force": {"latency": 2}},
        }
    )
    assert world.seed == 3 and world.arm.mass_scale == 1.05 and world.arm.viscous == (0.1, 0.2)
    assert world.contact.friction == 0.5 and world.contact.stiffness == 1e5  # merged
    assert world.sensors.force.latency == 2 and world.sensors.force.noise == 0.05
    replaced = World.from_table(
        {"preset": "realistic", "arm": {"mass_scale": {"dist": "normal", "mean": 1, "std": 0.01}}}
    )
    assert replaced.arm.mass_scale == Normal(mean=1.0, std=0.01)  # a value as a whole


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"arm": {"mas_scale": 1.1}}, r"^world\.arm\.mas_scale: unknown key; allowed: .*mass_"),
        ({"arm": {"mass_scale": "x"}}, r"^world\.arm\.mass_scale: got 'x'; expected a number"),
        ({"arm": {"mass_scale": -1.0}}, r"^world\.arm\.mass_scale: got -1\.0, which is not > 0"),
        (
            {"arm": {"mass_scale": {"dist": "uniform", "low": -1, "high": 1}}},
            r"^world\.arm\.mass_scale: the distribution's draws \[-1, 1\] must be > 0",
        ),
        (
            {"arm": {"mass_scale": {"dist": "gauss", "mean": 1}}},
            r"^world\.arm\.mass_scale: a distribution needs dist = one of uniform, normal",
        ),
        (
            {"arm": {"com_shift": {"dist": "normal", "mean": 0.01}}},
            r"^world\.arm\.com_shift: a normal distribution takes mean, std; got no std",
        ),
        ({"arm": {"viscous": [0.1, -0.2]}}, r"^world\.arm\.viscous: got -0\.2, which is not ≥ 0"),
        (
            {"contact": {"model": "rigid"}},
            r"^world\.contact\.model: got 'rigid'; expected one of 'bilateral', 'unil",
        ),
        ({"contact": {"model": "compliant"}}, r"^world\.contact\.stiffness: the compliant model"),
        ({"contact": {"model": "groove"}}, r"^world\.contact\.stiffness: the groove model"),
        (
            {"contact": {"model": "groove", "stiffness": 1e5, "law": "hunt-crossley"}},
            r"^world\.contact\.law: a groove is a spring-damper",
        ),
        (
            {"contact": {"model": "bilateral", "stiffness": 1e5}},
            r"^world\.contact\.stiffness: the bilateral contact is rigid.*model = 'groove'",
        ),
        ({"contact": {"restitution": 1.5}}, r"^world\.contact\.restitution: got 1\.5.*\[0, 1\]"),
        ({"actuators": {"torque_limit": "max"}}, r"^world\.actuators\.torque_limit: got 'max'"),
        ({"sensors": {"force": {"rate": "fast"}}}, r"^world\.sensors\.force\.rate: got 'fast'"),
        ({"sensors": {"force": {"latency": 1.5}}}, r"^world\.sensors\.force\.latency: got 1\.5"),
        ({"sensors": {"encoder": {"resolution": 0}}}, r"^world\.sensors\.encoder\.resolution"),
        (
            {"control": {"delay": 2}},
            r"^world\.control\.delay: got 2, which is not ≤ 1; expected 0 or 1",
        ),
        ({"surface": {"tilt_axis": [0, 0, 0]}}, r"^world\.surface\.tilt_axis: .*not all zero"),
        ({"arm": 3}, r"^world\.arm: got 3; expected a table"),
        ({"seeds": 1}, r"^world\.seeds: unknown key; allowed: .*preset.*seed"),
        ({"preset": "lab"}, r"^world\.preset: 'lab' is not a preset; allowed: nominal, realistic"),
    ],
)
def test_a_bad_key_is_one_line_naming_its_path(table, message):
    with pytest.raises(WorldError, match=message) as caught:
        World.from_table(table)
    assert isinstance(caught.value, ScenarioError) and "\n" not in str(caught.value)


def test_python_construction_raises_the_same_errors():
    with pytest.raises(WorldError, match=r"^world\.arm\.inertia_scale: got 0\.0, which is not"):
        World(arm=ArmSpec(inertia_scale=0.0))
    with pytest.raises(WorldError, match=r"^world\.contact\.friction"):
        World(contact={"friction": -0.1})
    with pytest.raises(WorldError, match=r"^world\.contact\.stiffness"):
        ContactSpec(model="compliant")
    with pytest.raises(WorldError, match=r"^plant\.world\.arm\.mass_scale"):
        World.from_table({"arm": {"mass_scale": 0}}, where="[plant.world]")


def test_draws_are_reproducible_per_key_and_item():
    table = {
        "seed": 11,
        "arm": {
            "mass_scale": {"dist": "uniform", "low": 0.8, "high": 1.2},
            "length_offset": {"dist": "normal", "mean": 0.0, "std": 0.001},
            "coulomb": {"dist": "log-uniform", "low": 0.01, "high": 1.0},
        },
        "surface": {"offset": {"dist": "uniform", "low": -0.002, "high": 0.002}},
    }
    first, again = World.from_table(table).draw(6, 2), World.from_table(table).draw(6, 2)
    for name, value in first._asdict().items():
        if value is not None:
            np.testing.assert_array_equal(value, getattr(again, name), err_msg=name)
    shorter = World.from_table(table).draw(3, 1)  # item i's draw does not depend on the count
    np.testing.assert_array_equal(shorter.mass_scale, first.mass_scale[:3])
    np.testing.assert_array_equal(shorter.surface_offset, first.surface_offset[:1])
    assert ((first.coulomb >= 0.01) & (first.coulomb <= 1.0)).all()
    assert np.ptp(first.mass_scale) > 0 and np.abs(first.surface_offset).max() <= 0.002
    other = World.from_table({**table, "seed": 12}).draw(6, 2)
    assert not np.array_equal(other.mass_scale, first.mass_scale)
    unchanged = World.from_table({**table, "arm": {**table["arm"], "inertia_scale": 1.1}})
    np.testing.assert_array_equal(unchanged.draw(6, 2).mass_scale, first.mass_scale)


def test_com_shift_lengths_have_isotropic_directions():
    lengths = [0.01, 0.0, 0.02, 0.005]
    shifts = World(arm={"com_shift": lengths}).draw(4, 1).com_shift
    np.testing.assert_allclose(np.linalg.norm(shifts, axis=1), lengths, rtol=1e-12)
    directions = shifts[[0, 2, 3]] / np.linalg.norm(shifts[[0, 2, 3]], axis=1)[:, None]
    assert np.abs(directions @ directions.T - np.eye(3)).max() > 0.01  # not one direction
    vectors = [[0.01, 0.0, 0.0], [0.0, -0.02, 0.0], [0.0, 0.0, 0.0], [0.001, 0.002, 0.003]]
    np.testing.assert_array_equal(World(arm={"com_shift": vectors}).draw(4, 1).com_shift, vectors)


def test_lists_of_the_wrong_length_and_draws_out_of_range_fail_when_drawn():
    with pytest.raises(WorldError, match=r"^world\.arm\.mass_scale: a list of 2 values for 6 li"):
        World(arm={"mass_scale": [1.0, 1.1]}).draw(6, 1)
    with pytest.raises(WorldError, match=r"^world\.surface\.tilt: a list of 3 values for 1 surf"):
        World(surface={"tilt": [0.0, 0.1, 0.2]}).draw(6, 1)
    wide = World(arm={"mass_scale": {"dist": "normal", "mean": 1.0, "std": 5.0}})
    with pytest.raises(WorldError, match=r"^world\.arm\.mass_scale: the draw for link \d+ is -"):
        wide.draw(20, 1)


def test_description_is_json_and_reads_back():
    world = World.from_table({"preset": "realistic", "arm": {"com_shift": 0.003}})
    description = world.describe(6, 1)
    text = json.dumps(description)
    assert description["seed"] == 0 and description["drawn"]["mass_scale"] == pytest.approx(
        world.draw(6, 1).mass_scale.tolist()
    )
    assert World.from_table(json.loads(text)["spec"]) == world
    assert World.describe(World())["drawn"] is None


def test_world_files_standalone_or_in_a_scenario(tmp_path):
    standalone = tmp_path / "lab.toml"
    standalone.write_text(
        'preset = "realistic"\nseed = 4\n[arm]\nmass_scale = { dist = "uniform", low = 0.95, '
        "high = 1.05 }\n[contact]\nfriction = 0.3\n"
    )
    world = World.from_file(standalone)
    assert world.seed == 4 and world.arm.mass_scale == Uniform(low=0.95, high=1.05)
    assert world.contact.friction == 0.3 and world.control.rate == 1000.0
    scenario = tmp_path / "scenario.toml"
    scenario.write_text('name = "s"\n[robot]\nmodel = "ur5"\n[world]\nseed = 2\n')
    assert World.from_file(scenario) == World(seed=2)
    bad = tmp_path / "bad.toml"
    bad.write_text("[world.sensors.force]\nlatency = -1\n")
    with pytest.raises(WorldError, match=r"^world\.sensors\.force\.latency: \(in .*bad\.toml\)"):
        World.from_file(bad)
    with pytest.raises(WorldError, match="no world file"):
        World.from_file(tmp_path / "missing.toml")


def test_the_worlds_command_lists_every_preset_in_one_line(capsys):
    from hybridctl.cli.commands import main
    from hybridctl.world.presets import CONTROL_PRESETS, DESCRIPTIONS, SENSOR_PRESETS, TOOL_PRESETS

    assert main(["worlds"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert set(DESCRIPTIONS) == {*PRESETS, *SENSOR_PRESETS, *CONTROL_PRESETS, *TOOL_PRESETS}
    for name in DESCRIPTIONS:
        assert sum(line.startswith(f"{name} ") for line in lines) == 1


def test_two_arms_in_one_world_draw_independent_factors():
    """The arm's name seeds its draws (SeedSequence([seed, crc32(arm), crc32(key), i])): the
    UR5 and the Panda in `realistic` no longer share one sequence of mass factors."""
    world = World.preset("realistic")
    ur5, panda = world.draw(6, 1, "ur5"), world.draw(6, 1, "panda")
    assert not np.array_equal(ur5.mass_scale, panda.mass_scale)
    np.testing.assert_array_equal(ur5.mass_scale, world.draw(6, 1, "ur5").mass_scale)
    direct = np.random.default_rng(
        np.random.SeedSequence([0, zlib.crc32(b"ur5"), zlib.crc32(b"arm.mass_scale"), 2])
    ).uniform(0.9, 1.1)
    assert ur5.mass_scale[2] == direct
    assert world.describe(6, 1, "ur5")["drawn"]["mass_scale"] == ur5.mass_scale.tolist()


def test_the_friction_factor_scales_the_scenarios_friction_joint_by_joint():
    from hybridctl.plant import JointFriction
    from hybridctl.world.arm import _friction

    nominal = JointFriction(viscous=0.5, coulomb=0.3, smoothing_velocity=0.02)
    world = World(arm={"friction_scale": {"dist": "log-uniform", "low": 0.5, "high": 2.0}})
    drawn = world.draw(3, 1, "arm")
    assert ((drawn.friction_scale >= 0.5) & (drawn.friction_scale <= 2.0)).all()
    scaled = _friction(drawn, nominal, 3).parameters(3)
    np.testing.assert_allclose(scaled.viscous, 0.5 * drawn.friction_scale, rtol=1e-15)
    np.testing.assert_allclose(scaled.coulomb, 0.3 * drawn.friction_scale, rtol=1e-15)
    assert _friction(World().draw(3, 1), nominal, 3) is nominal  # nothing changed
