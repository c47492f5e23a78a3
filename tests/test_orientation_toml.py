"""``[[constraint.orientation]]`` in scenario files: each kind builds the constraint class of
its name, held with the surfaces as one CombinedConstraint; a bad key gets a typed one-line
error naming its path and what would be right, before anything runs; and the two shipped task
scenarios hold the point and the orientation on the rigid plant."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from test_bad_inputs import assert_refused_before_anything_runs

from constraints import (
    AxisAlignment,
    CombinedConstraint,
    FixedAxis,
    FixedOrientation,
    SurfaceConstraint,
    SurfaceOrientation,
)
from hybridctl.exceptions import ScenarioError
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, get_scenario, load_spec
from hybridctl.scenarios.schema import ORIENTATION_TABLES, ScenarioKeyError, validate_spec

DOWN = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
"""A rotation world ← tool0 with tool0's z pointing down."""


def _with(*orientation: dict) -> dict:
    """ur5-plane with these [[constraint.orientation]] tables."""
    spec = copy.deepcopy(load_spec(SCENARIO_FILES["ur5-plane"]))
    spec["constraint"]["orientation"] = list(orientation)
    return spec


def test_the_kinds_are_named_as_the_constraint_classes() -> None:
    classes = (AxisAlignment, FixedAxis, FixedOrientation, SurfaceOrientation)
    assert set(ORIENTATION_TABLES) == {kind.kind for kind in classes}


@pytest.mark.parametrize(
    "table, kind, m",
    [
        ({"kind": "axis-alignment", "axis": "-z"}, AxisAlignment, 2),
        ({"kind": "axis-alignment", "axis": [0, 0, -1], "tilt": 0.1}, AxisAlignment, 2),
        ({"kind": "fixed-axis", "axis": "z", "direction": "-z"}, FixedAxis, 2),
        ({"kind": "fixed-orientation", "rotation": DOWN}, FixedOrientation, 3),
        (
            {"kind": "surface-orientation", "direction": "x", "rotation": DOWN},
            SurfaceOrientation,
            3,
        ),
    ],
)
def test_each_kind_is_held_with_the_surfaces(table: dict, kind: type, m: int) -> None:
    scenario = build_scenario(_with(table), t_end=0.01)
    constraint = scenario.constraint
    assert isinstance(constraint, CombinedConstraint) and constraint.m == 1 + m
    point, part = constraint.parts
    assert isinstance(point, SurfaceConstraint) and isinstance(part, kind)
    assert part.frame == "tool0"  # [constraint] frame, the default
    assert np.abs(constraint.phi(scenario.q0)).max() <= 1e-10
    lam_d = scenario.controller.reference.at(1.0).lam
    assert lam_d[0] == pytest.approx(-10.0) and not lam_d[1:].any()  # no torque asked


def test_an_axis_alignment_reads_its_tilt_and_its_surface() -> None:
    spec = _with({"kind": "axis-alignment", "axis": "-z", "tilt": 0.05, "surface": 0})
    part = build_scenario(spec, t_end=0.01).constraint.parts[1]
    assert part.tilt == 0.05
    assert part.surface.describe() == spec["constraint"]["surfaces"][0] | {"normal": [0, 0, 1.0]}


BAD = [
    ({"kind": "axis-alignment", "axis": "w"},
     '[[constraint.orientation]] #1 axis = \'w\': expected a frame axis: one of "x", "y", "z", '
     '"-x", "-y", "-z", or 3 finite numbers, not all zero'),
    ({"kind": "axis-alignment", "axis": [0, 0, 0]},
     "[[constraint.orientation]] #1 axis = [0, 0, 0]: expected a frame axis"),
    ({"kind": "axis-alignment", "axis": "-z", "surface": 1},
     "[[constraint.orientation]] #1 surface = 1: expected the index of one of the 1 "
     "[[constraint.surfaces]] entries, from 0 to 0"),
    ({"kind": "axis-alignment", "axis": "-z", "surface": 0.0},
     "[[constraint.orientation]] #1 surface = 0.0: expected the index of a "
     "[[constraint.surfaces]] entry, from 0"),
    ({"kind": "axis-alignment", "axis": "-z", "tilt": 2.0},
     "[[constraint.orientation]] #1 tilt = 2.0: expected a number in (-π/2, π/2) [rad]"),
    ({"kind": "axis-alignment", "axis": "-z", "tilt": "0.1"},
     "[[constraint.orientation]] #1 tilt = '0.1': expected a number in (-π/2, π/2) [rad]"),
    ({"kind": "axis-alignment"},
     "[[constraint.orientation]] #1 (axis-alignment) needs 'axis': a frame axis"),
    ({"kind": "axis-align", "axis": "z"},
     "[[constraint.orientation]] #1 kind = 'axis-align': expected one of axis-alignment, "
     "fixed-axis, fixed-orientation, surface-orientation"),
    ({"axis": "z"},
     "[[constraint.orientation]] #1 needs 'kind': one of axis-alignment, fixed-axis, "
     "fixed-orientation, surface-orientation"),
    ({"kind": "fixed-axis", "axis": "z", "direction": "down"},
     "[[constraint.orientation]] #1 direction = 'down': expected a world direction"),
    ({"kind": "fixed-orientation", "rotation": DOWN[:2]},
     "[[constraint.orientation]] #1 rotation = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]: expected a "
     "rotation matrix: 3 rows of 3 finite numbers"),
    ({"kind": "axis-alignment", "axis": "z", "rotation": DOWN},
     "unknown key 'rotation' in [[constraint.orientation]] #1 (axis-alignment); allowed: axis, "
     "frame, kind, surface, tilt, tilt_axis"),
]  # fmt: skip


@pytest.mark.parametrize("table, message", BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_a_bad_orientation_key_is_refused_in_one_line_before_anything_runs(
    table: dict, message: str
) -> None:
    assert_refused_before_anything_runs(_with(table), message)


def test_orientation_given_as_a_table_not_a_list_is_refused() -> None:
    spec = _with()
    spec["constraint"]["orientation"] = {"kind": "axis-alignment", "axis": "z"}
    with pytest.raises(ScenarioKeyError, match=r"expected a list of tables \(\[\[constraint"):
        validate_spec(spec)


@pytest.mark.parametrize(
    "table, message",
    [
        ({"kind": "fixed-orientation", "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]},
         r"^\[\[constraint.orientation\]\] #1 \(fixed-orientation\): .*rotation"),
        ({"kind": "axis-alignment", "axis": "-z", "tilt_axis": "z"},
         r"^\[\[constraint.orientation\]\] #1 \(axis-alignment\): .*perpendicular"),
        ({"kind": "axis-alignment", "axis": "-z", "frame": "no_such_frame"},
         r"^\[\[constraint.orientation\]\] #1 \(axis-alignment\): .*no_such_frame"),
    ],
)  # fmt: skip
def test_what_the_constraint_refuses_is_named_with_its_table(table: dict, message: str) -> None:
    with pytest.raises(ScenarioError, match=message) as error:
        build_scenario(_with(table), t_end=0.01)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("name", ["panda-polish", "ur5-probe"])
def test_a_shipped_task_holds_the_point_and_the_orientation_on_the_rigid_plant(name: str) -> None:
    """Nominal world, rigid plant: the orientation rows ≤ 1e-8 rad, the point ≤ 1e-9 m, the
    tool on its pattern within 1 mm."""
    scenario = get_scenario(name, t_end=0.1)
    constraint = scenario.constraint
    assert isinstance(constraint, CombinedConstraint)
    result = scenario.run()
    point = constraint.point_rows
    orientation = np.setdiff1d(np.arange(constraint.m), point)
    assert np.abs(result.phi[:, point]).max() <= 1e-9
    assert np.abs(result.phi[:, orientation]).max() <= 1e-8
    assert np.degrees(result.orientation_errors().max()) <= 1e-6
    claims = {claim.name: claim for claim in scenario.claims(result)}
    assert claims["tool-point error on the surface"].measured <= 1.0  # mm
    assert claims["orientation error on the surface"].measured <= 1e-6  # deg
