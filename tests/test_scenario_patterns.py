"""Patterns and force profiles from a scenario file's [reference]: the keys build the pattern
and the profile of hybridctl.references, and what is inconsistent is refused in one line."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec
from hybridctl.scenarios.schema import ScenarioKeyError

TABLE = [0.35, 0.11, 0.389]
"""ur5-plane's wiping circle's centre, on its table [m]."""


def _ur5_plane(reference: dict, t_end: float = 1.0) -> dict:
    spec = copy.deepcopy(load_spec(SCENARIO_FILES["ur5-plane"]))
    posture = spec["reference"]["posture"]
    spec["reference"] = {"center": TABLE, "posture": posture, **reference}
    spec["simulation"]["t_end"] = t_end
    spec["claims"] = {"t_from": 0.5}
    return spec


def test_a_raster_pushed_after_a_preload_is_tracked_from_its_file():
    raster = {"kind": "raster", "width": 0.04, "height": 0.01, "spacing": 0.01, "speed": 0.1}
    approach = {"kind": "approach", "preload": 2.0, "force": 10.0, "start": 0.3}
    spec = _ur5_plane({**raster, "force_profile": approach})
    scenario = build_scenario(spec)
    reference = scenario.controller.reference
    assert reference.describe()["path"]["kind"] == "raster"
    assert -reference.at(0.2).lam[0] == pytest.approx(2.0, abs=1e-9)  # the pre-load
    assert -reference.at(0.95).lam[0] == pytest.approx(10.0, abs=1e-9)
    result = scenario.run(progress=False)
    tool = np.linalg.norm(
        np.array([scenario.constraint.point(q) for q in result.q]) - reference.point(result.t),
        axis=1,
    )
    assert tool.max() < 1e-3 and result.max_constraint_violation() < 1e-6


@pytest.mark.parametrize(
    "reference, message",
    [
        ({"kind": "spiral", "inner_radius": 0.0, "outer_radius": 0.03, "pitch": 0.01,
          "speed": 0.05, "surface": 1},
         r"^reference\.surface = 1: expected the index of one of the constraint's 1 surface"),
        ({"kind": "waypoints", "points": [[0, 0], [0.02, 0]], "times": [0, 1], "speeds": [0.1]},
         r"needs 'times' \(one per waypoint\) or 'speeds'"),
        ({"kind": "lissajous", "a": 0.02, "b": 0.01, "frequency_u": 0.5, "frequency_v": 1.0,
          "duration": 2.0, "force": 5.0, "force_profile": {"kind": "constant", "value": 5.0}},
         r"reference\.force and \[reference\.force_profile\] both say the push"),
        ({"kind": "raster", "width": 0.04, "height": 0.01, "spacing": 0.01, "speed": 0.1,
          "force_profile": {"kind": "per-waypoint", "forces": [1.0, 2.0]}},
         r"per-waypoint needs kind = \"waypoints\""),
        ({"kind": "raster", "width": 0.04, "height": 0.01, "spacing": 0.01, "speed": 0.1,
          "force_profile": {"kind": "steps"}},
         r"\(steps\) needs 'steps'"),
    ],
    ids=["surface index", "times and speeds", "two forces", "per-waypoint", "steps missing"],
)  # fmt: skip
def test_an_inconsistent_pattern_or_profile_is_refused_in_one_line(reference, message):
    with pytest.raises(ScenarioKeyError, match=message):
        build_scenario(_ur5_plane(reference))
