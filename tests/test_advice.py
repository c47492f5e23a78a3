"""The advice after a run (hybridctl.results.advice.after_run): one line per failing cause, naming
the law, the key and its value; nothing when the bounded claims hold."""

from __future__ import annotations

import pytest

from hybridctl.registry import DEFAULT_CONTROLLER
from hybridctl.results.advice import after_run
from hybridctl.scenarios.base import Claim

SIZED = {
    "name": DEFAULT_CONTROLLER,
    "gains": {"omega": 60.0, "k_i_force": 1500.0, "force_loop_fraction": 0.5, "preload": 1.0},
    "sized_for": {"control_period_s": 5e-4, "loop_delay": 1},
}


def _claims(tool=True, force=True, constraint=True, saturated=False, away=0.0):
    return [
        Claim("tool", "≤ 1 mm", 0.5 if tool else 4.0, "mm", tool, kind="tool"),
        Claim("force", "≤ 0.5 N", 0.1 if force else 3.0, "N", force, kind="force"),
        Claim("phi", "≤ 1e-06 m", 1e-9 if constraint else 1e-4, "m", constraint, kind="constraint"),
        Claim("time out of contact", "—", away, "s", None, kind="contact"),
        Claim("peak torque / limit", "≤ 1", 1.0 if saturated else 0.3, "", None if saturated
              else True, verdict="at the limit" if saturated else "", kind="torque"),
        Claim("joint tracking error", "—", 0.01, "rad", None),
    ]  # fmt: skip


def test_nothing_to_change_when_the_bounded_claims_hold():
    assert after_run(_claims(), {"controller": SIZED, "plant": {"kind": "rigid"}}) == []


def test_another_law_is_pointed_to_the_default_one():
    (line,) = after_run(_claims(tool=False), {"controller": {"name": "fnn-smc", "gains": {}}})
    assert f"try the default law, {DEFAULT_CONTROLLER}" in line and "fnn-smc keeps" in line


def test_the_default_law_s_tool_error_names_its_bandwidth_and_the_control_period():
    (line,) = after_run(_claims(tool=False), {"controller": SIZED})
    assert "ω = 60 1/s" in line and "control period 0.0005 s" in line
    assert "[reference] period" in line and "[world.control] rate" in line


@pytest.mark.parametrize(
    "away, expected",
    [(0.12, "left the surface for 0.12 s"), (0.0, "k_i_force = 1500 1/s is 0.5 of its discrete")],
)
def test_the_default_law_s_force_error_names_its_cause(away, expected):
    (line,) = after_run(_claims(force=False, away=away), {"controller": SIZED})
    assert expected in line


def test_saturated_torques_come_first_whatever_the_law():
    lines = after_run(_claims(tool=False, saturated=True), {"controller": SIZED})
    assert lines[0].startswith("the torques reached their limits") and len(lines) == 2


def test_a_rigid_plant_off_its_surface_is_told_to_shorten_the_step():
    meta = {"controller": SIZED, "plant": {"kind": "rigid"}, "dt": 5e-4}
    assert after_run(_claims(constraint=False), meta) == [
        "the arm drifts off its surface: shorten [simulation] dt (now 0.0005 s)"
    ]
