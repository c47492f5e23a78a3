"""Worlds that cannot be: every key refused beyond its physical range and warned of beyond its
plausible band, strict types, through the parsing the command line uses (a world file given to
``--world``, a scenario's ``[world]`` table); every shipped preset and study inside every band;
the ranges of docs/worlds.md § Ranges the ones the code declares."""

from __future__ import annotations

import ast
import inspect
import itertools
import logging
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import tomllib

from hybridctl.validation import Quantity
from hybridctl.world import World, WorldError
from hybridctl.world.components import world_from_option
from hybridctl.world.presets import CONTROL_PRESETS, PRESETS, SENSOR_PRESETS, TOOL_PRESETS
from hybridctl.world.values import quantity_of, section_of

ROOT = Path(__file__).resolve().parents[1]


def _keys(model: type = World, prefix: str = "world") -> dict[str, Quantity]:
    """Every key path of the world that declares a range, and its range."""
    found = {}
    for name in model.model_fields:
        section = section_of(model, name)
        if section is not None:
            found.update(_keys(section, f"{prefix}.{name}"))
        elif (key := quantity_of(model, name)) is not None:
            found[f"{prefix}.{name}"] = key
    return found


KEYS = _keys()


def _refused(text: str, tmp_path: Path) -> list[WorldError]:
    """The errors of a world's TOML text given as a table and as a ``--world`` file."""
    errors = []
    with pytest.raises(WorldError) as by_table:
        World.from_table(tomllib.loads(text))
    errors.append(by_table.value)
    path = tmp_path / "world.toml"
    path.write_text(text)
    with pytest.raises(WorldError) as by_file:
        world_from_option(str(path))
    assert str(path) in str(by_file.value)  # the file is named
    errors.append(by_file.value)
    return errors


# ----------------------------------------------------------------------------- out of range
OUT_OF_RANGE = [
    ("seed = -1", "world.seed", "-1"),
    ("[arm]\nmass_scale = 1e6", "world.arm.mass_scale", "1000000.0"),
    ("[arm]\nmass_scale = 0.0", "world.arm.mass_scale", "0.0"),
    ("[arm]\ncom_shift = 1000.0", "world.arm.com_shift", "1000.0"),
    (
        "[arm]\ncom_shift = [[0.0, 2.0, 0.0]]",
        "world.arm.com_shift",
        r"[0.0, 2.0, 0.0], of length 2",
    ),
    ("[arm]\ninertia_scale = 1e4", "world.arm.inertia_scale", "10000.0"),
    ("[arm]\nlength_offset = 100.0", "world.arm.length_offset", "100.0"),
    ("[arm]\nviscous = [0.1, 1e5]", "world.arm.viscous", "100000.0"),
    ("[arm]\ncoulomb = 5000.0", "world.arm.coulomb", "5000.0"),
    ("[arm]\nfriction_scale = 1e3", "world.arm.friction_scale", "1000.0"),
    ("[surface]\noffset = -2.0", "world.surface.offset", "-2.0"),
    ("[surface]\ntilt = 1000.0", "world.surface.tilt", "1000.0"),
    ("[contact]\nrestitution = 1.5", "world.contact.restitution", "1.5"),
    (
        '[contact]\nmodel = "compliant"\nstiffness = 1e12',
        "world.contact.stiffness",
        "1000000000000.0",
    ),
    (
        '[contact]\nmodel = "groove"\nstiffness = 1e5\ndamping = 1e11',
        "world.contact.damping",
        "100000000000.0",
    ),
    ("[contact]\nfriction = 1e6", "world.contact.friction", "1000000.0"),
    (
        '[contact]\nmodel = "groove"\nstiffness = 1e5\npad_radius = 2.0',
        "world.contact.pad_radius",
        "2.0",
    ),
    ("[actuators]\ntorque_limit = [10.0, 1e9]", "world.actuators.torque_limit", "1000000000.0"),
    ("[actuators]\nlag = 10.0", "world.actuators.lag", "10.0"),
    ("[sensors.encoder]\nresolution = 0", "world.sensors.encoder.resolution", "0"),
    ("[sensors.encoder]\nnoise = 1.0", "world.sensors.encoder.noise", "1.0"),
    ("[sensors.encoder]\nvelocity_filter = 5.0", "world.sensors.encoder.velocity_filter", "5.0"),
    ("[sensors.force]\nrate = 1e9", "world.sensors.force.rate", "1000000000.0"),
    ("[sensors.force]\nrate = 0.5", "world.sensors.force.rate", "0.5"),
    ("[sensors.force]\nlatency = 1_000_000_000", "world.sensors.force.latency", "1000000000"),
    ("[sensors.force]\nnoise = 1e3", "world.sensors.force.noise", "1000.0"),
    ("[sensors.force]\nbias = [0.0, -5e3]", "world.sensors.force.bias", "-5000.0"),
    ("[sensors.force]\ndrift = 100.0", "world.sensors.force.drift", "100.0"),
    ("[sensors.force]\nresolution = 50.0", "world.sensors.force.resolution", "50.0"),
    ("[sensors.force]\nfilter = 1e9", "world.sensors.force.filter", "1000000000.0"),
    ("[control]\nrate = 1e7", "world.control.rate", "10000000.0"),
    ("[tool]\nmass = 1e3", "world.tool.mass", "1000.0"),
    (
        "[tool]\nmass = 1.0\ncom = [0.0, 0.0, 3.0]",
        "world.tool.com",
        r"[0.0, 0.0, 3.0], of length 3",
    ),
]
DISTRIBUTIONS = [
    (
        '[arm]\nmass_scale = { dist = "uniform", low = 0.5, high = 200.0 }',
        "world.arm.mass_scale",
        "draws [0.5, 200] must be ≤ 100",
    ),
    (
        '[arm]\nfriction_scale = { dist = "log-uniform", low = 1e-4, high = 1e3 }',
        "world.arm.friction_scale",
        "draws [0.0001, 1000] must be ≤ 100",
    ),
    (
        '[surface]\ntilt = { dist = "normal", mean = 2.0, std = 0.01 }',
        "world.surface.tilt",
        "mean 2 must be ≤ π/2",
    ),
    (  # 30 samples of 1 ms are fine (a warning); 5000 are 5 s
        "[sensors.force]\nrate = 1000.0\nlatency = 5000",
        "world.sensors.force.latency",
        "5000 samples at 1000 Hz are 5 s, which is not ≤ 1 s",
    ),
    (  # at rate = "control", the control rate sets the sample period
        "[control]\nrate = 100.0\n[sensors.force]\nlatency = 200",
        "world.sensors.force.latency",
        "200 samples at 100 Hz are 2 s",
    ),
]


@pytest.mark.parametrize(("text", "path", "value"), OUT_OF_RANGE, ids=[c[1] for c in OUT_OF_RANGE])
def test_a_value_out_of_its_range_is_refused_naming_key_value_and_range(
    text, path, value, tmp_path
):
    for error in _refused(text, tmp_path):
        message = str(error)
        assert error.path == path and "\n" not in message
        assert re.search(rf"got {re.escape(value)}\b", message), message
        assert KEYS[path].text() in message, message  # the valid range


@pytest.mark.parametrize(
    ("text", "path", "problem"), DISTRIBUTIONS, ids=[c[2] for c in DISTRIBUTIONS]
)
def test_a_distribution_or_a_latency_out_of_range_is_refused(text, path, problem, tmp_path):
    for error in _refused(text, tmp_path):
        assert error.path == path and problem in str(error), str(error)


def test_every_key_with_a_range_has_an_out_of_range_case():
    assert {path for _, path, _ in OUT_OF_RANGE} == set(KEYS)


def test_a_normal_draw_out_of_range_is_refused_when_drawn():
    world = World.from_table({"arm": {"mass_scale": {"dist": "normal", "mean": 99.0, "std": 10.0}}})
    with pytest.raises(
        WorldError, match=r"^world\.arm\.mass_scale: the draw for link \d+ is 1\d\d"
    ):
        world.draw(20, 1)


def test_the_command_line_refuses_an_impossible_world_in_one_line(tmp_path, capsys):
    from hybridctl.cli.commands import main

    world = tmp_path / "lab.toml"
    world.write_text('preset = "realistic"\n[arm]\nmass_scale = 1e6\n')
    code = main(["run", "ur5-plane", "--world", str(world), "--out", str(tmp_path / "run")])
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1, error
    assert "world.arm.mass_scale: (in" in error and "got 1000000.0, which is not ≤ 100" in error


# ------------------------------------------------------------------------------ strict types
WRONG_TYPES = [
    ('seed = "3"', "world.seed", "'3'"),
    ("seed = 1.0", "world.seed", "1.0"),
    ('[arm]\nmass_scale = "1.1"', "world.arm.mass_scale", "'1.1'"),
    ("[arm]\nmass_scale = true", "world.arm.mass_scale", "True"),
    ("[arm]\nviscous = [0.1, true]", "world.arm.viscous", "True"),
    ('[arm]\ncom_shift = [[0.0, "0.01", 0.0]]', "world.arm.com_shift", "'0.01'"),
    (
        '[arm]\nmass_scale = { dist = "uniform", low = "0.9", high = 1.1 }',
        "world.arm.mass_scale",
        "'0.9'",
    ),
    ("[surface]\ntilt_axis = [true, 0, 0]", "world.surface.tilt_axis", "True"),
    ('[contact]\nfriction = "0.2"', "world.contact.friction", "'0.2'"),
    ("[contact]\nrestitution = true", "world.contact.restitution", "True"),
    ("[actuators]\ntorque_limit = true", "world.actuators.torque_limit", "True"),
    ('[sensors.encoder]\nresolution = "4096"', "world.sensors.encoder.resolution", "'4096'"),
    ("[sensors.encoder]\nresolution = 4096.0", "world.sensors.encoder.resolution", "4096.0"),
    ("[sensors.encoder]\nresolution = true", "world.sensors.encoder.resolution", "True"),
    ("[sensors.force]\nlatency = true", "world.sensors.force.latency", "True"),
    ("[sensors.force]\nlatency = 2.5", "world.sensors.force.latency", "2.5"),
    ('[sensors.force]\nnoise = "0.1"', "world.sensors.force.noise", "'0.1'"),
    ("[sensors.force]\nrate = true", "world.sensors.force.rate", "True"),
    ("[sensors.force]\nbias = [true]", "world.sensors.force.bias", "True"),
    ("[control]\ndelay = true", "world.control.delay", "True"),
    ("[control]\ndelay = 1.0", "world.control.delay", "1.0"),
    ("[tool]\nmass = true", "world.tool.mass", "True"),
    ('[tool]\nmass = 1.0\ncom = [0, 0, "0.1"]', "world.tool.com", "'0.1'"),
]


@pytest.mark.parametrize(("text", "path", "value"), WRONG_TYPES, ids=[c[0] for c in WRONG_TYPES])
def test_a_string_a_bool_or_a_fraction_is_not_taken_for_a_number(text, path, value, tmp_path):
    for error in _refused(text, tmp_path):
        assert error.path == path and "\n" not in str(error)
        assert f"got {value}" in str(error), str(error)


def test_python_construction_is_strict_too():
    from hybridctl.world import EncoderSpec, Uniform

    with pytest.raises(WorldError, match=r"^world\.sensors\.encoder\.resolution: got '4096'"):
        EncoderSpec(resolution="4096")
    with pytest.raises(WorldError, match=r"low"):
        Uniform(low="0.9", high=1.1)
    assert EncoderSpec(resolution=4096).resolution == 4096  # an int stays an int
    assert World(contact={"friction": 1}).contact.friction == 1.0  # an int is a number


# ----------------------------------------------------------------------------------- warnings
IMPLAUSIBLE = [
    ("[contact]\nfriction = 3.0", "world.contact.friction", "3 [-], outside the plausible ≤ 1.5"),
    ("[arm]\nmass_scale = 3.0", "world.arm.mass_scale", "3 [-], outside the plausible [0.5, 2]"),
    (
        '[arm]\nmass_scale = { dist = "normal", mean = 1.0, std = 0.5 }',
        "world.arm.mass_scale",
        "mean ± 2σ = [0, 2] [-], outside the plausible [0.5, 2]",
    ),
    (
        "[sensors.force]\nrate = 1000.0\nlatency = 30",
        "world.sensors.force.latency",
        "30 samples at 1000 Hz are 0.03 s, outside the plausible ≤ 0.02 s",
    ),
]


@pytest.mark.parametrize(("text", "path", "warning"), IMPLAUSIBLE, ids=[c[1] for c in IMPLAUSIBLE])
def test_an_implausible_value_is_taken_with_one_warning_naming_key_and_band(
    text, path, warning, tmp_path, caplog
):
    file = tmp_path / "world.toml"
    file.write_text(text)
    with caplog.at_level(logging.WARNING, logger="hybridctl"):
        world = world_from_option(str(file))
    records = [r for r in caplog.records if r.name.startswith("hybridctl.world")]
    assert len(records) == 1 and records[0].levelno == logging.WARNING
    assert records[0].getMessage().startswith(f"{path}: {warning}"), records[0].getMessage()
    assert world == World.from_table(tomllib.loads(text))  # taken as given
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="hybridctl"):
        World.from_table({"contact": {"friction": 1.5}, "arm": {"mass_scale": 2.0}})  # the edges
    assert not caplog.records


def test_the_command_line_prints_the_warning_on_stderr(tmp_path):
    world = tmp_path / "slippery.toml"
    world.write_text("[contact]\nfriction = 3.0\n")
    done = subprocess.run(
        [sys.executable, "-m", "hybridctl", "run", "ur5-plane", "--world", str(world),
         "--t-end", "-1", "--out", str(tmp_path / "run")],  # refused after the world is read
        capture_output=True, text=True, cwd=ROOT, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 2
    assert (
        "WARNING hybridctl.world.values: world.contact.friction: 3 [-], outside the plausible "
        "≤ 1.5" in done.stderr
    ), done.stderr


# ----------------------------------------------------------------------- shipped worlds
def _no_warning(caplog, build):
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="hybridctl"):
        world = build()
    assert not [r.getMessage() for r in caplog.records if r.name.startswith("hybridctl.world")]
    return world


COMPOSED = [
    f"{world}+{sensor}+{control}+{tool}"
    for world, sensor, control, tool in itertools.product(
        PRESETS, SENSOR_PRESETS, CONTROL_PRESETS, TOOL_PRESETS
    )
]


@pytest.mark.parametrize("option", [*PRESETS, *COMPOSED])
def test_every_preset_and_composition_is_plausible(option, caplog):
    world = _no_warning(caplog, lambda: world_from_option(option))
    world.draw(7, 2, "arm")


@pytest.mark.parametrize("path", sorted((ROOT / "hybridctl/scenarios").glob("*.toml")), ids=str)
def test_every_shipped_scenarios_world_is_plausible(path, caplog):
    table = tomllib.loads(path.read_text()).get("world", {})
    _no_warning(caplog, lambda: World.from_table(table))


def _study_worlds(name: str) -> list[dict]:
    """The world tables a shipped study's trials take: its fixed world keys with every world
    axis at each of the values its validation builds (the bounds of a distribution)."""
    from hybridctl.studies.keys import set_value
    from hybridctl.studies.spec import SHIPPED_STUDIES, load_study
    from hybridctl.studies.tuning import load_tuning

    path = SHIPPED_STUDIES[name]
    study = (
        load_tuning(path).worlds if "tune" in tomllib.loads(path.read_text()) else load_study(path)
    )
    fixed = {k: v for k, v in study.fixed.items() if k.startswith("world.")}
    axes = [a for a in study.axes if a.path.startswith("world.")]
    worlds = []
    for values in itertools.product(*(a.representatives() for a in axes)):
        table: dict = {}
        for key, value in [*fixed.items(), *zip([a.path for a in axes], values, strict=True)]:
            set_value(table, key.removeprefix("world."), value)
        worlds.append(table)
    return worlds if fixed or axes else []


def _studies() -> list[str]:
    from hybridctl.studies.spec import SHIPPED_STUDIES

    return list(SHIPPED_STUDIES)


@pytest.mark.parametrize("name", _studies())
def test_every_shipped_studys_worlds_are_plausible(name, caplog):
    for table in _study_worlds(name):
        world = _no_warning(caplog, lambda table=table: World.from_table(table))
        world.draw(7, 1, "arm")  # the draws of the world's own distributions are in range


def test_the_studies_with_world_keys_are_seen():
    assert {"paper-robustness", "fnn-ablation-ur5", "fnn-ablation-paper"} <= {
        name for name in _studies() if _study_worlds(name)
    }
    assert len(_study_worlds("paper-robustness")) == 8  # 2 × 2 × 2 bounds


# ------------------------------------------------------------------------ declared once
def _docs_rows() -> dict[str, list[str]]:
    rows = {}
    for line in (ROOT / "docs/worlds.md").read_text().splitlines():
        if line.startswith("| `world."):
            cells = [cell.strip() for cell in line.strip("|").split("|")]
            rows[cells[0].strip("`")] = cells[1:]
    return rows


def test_the_docs_table_and_the_docstrings_hold_the_declared_ranges():
    rows = _docs_rows()
    assert set(rows) == {*KEYS, "world.control.delay"}
    for path, key in KEYS.items():
        unit, range_, plausible, why = rows[path]
        assert (unit, range_, plausible) == (
            key.unit, key.text().removeprefix("in "), key.plausible_text()
        ), path  # fmt: skip
        assert why, path
        section, name = path.rsplit(".", 1)
        description = " ".join(_description(section, name).split())
        assert key.text().removeprefix("in ") in description, (path, description)
        if key.plausible_text() != "—":
            assert f"plausible {key.plausible_text()}" in description, (path, description)


def _description(section: str, name: str) -> str:
    """The docstring under the field ``name`` of the table at ``section`` (read from its source:
    the tables do not keep their attributes' docstrings, which would cost every start the
    parsing of every table's source)."""
    model: type = World
    for part in section.split(".")[1:]:
        model = section_of(model, part)
    for owner in model.__mro__:
        if name not in vars(owner).get("__annotations__", {}):
            continue
        body = ast.parse(textwrap.dedent(inspect.getsource(owner))).body[0].body
        for statement, following in itertools.pairwise(body):
            if (
                isinstance(statement, ast.AnnAssign)
                and getattr(statement.target, "id", None) == name
                and isinstance(following, ast.Expr)
                and isinstance(following.value, ast.Constant)
            ):
                return str(following.value.value)
    return ""
