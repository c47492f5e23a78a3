"""Physically absurd URDFs are refused at loading, in one line naming the element and the value.

Each case starts from one valid 3-joint arm (:func:`_arm`) and changes one number of it. An
inertia that no rigid body has but the dynamics can use, and a missing mesh, load with a warning
instead; the valid variants check that the rules do not refuse what real models ship (point
masses, marker frames, equal limits, a thin rod, rounding, dummy inertias welded to the world).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from conftest import PANDA_FINGERS

import robots
from constraints import Plane, SurfaceConstraint
from robots.exceptions import MalformedURDF, UnphysicalURDF
from robots.urdf import read_urdf

_VALID = {
    "base_inertial": "",
    "l2_com": "0 0 0.15",
    "l2_mass": "1.0",
    "l2_ixx": "0.01",
    "l2_ixy": "0",
    "l2_iyy": "0.01",
    "l2_izz": "0.01",
    "l2_visual": "<cylinder radius='0.03' length='0.3'/>",
    "l2_collision": "<cylinder radius='0.03' length='0.3'/>",
    "j2_xyz": "0 0 0.3",
    "j2_rpy": "0 0 0",
    "j2_axis": "0 1 0",
    "j2_lower": "-2",
    "j2_upper": "2",
    "j2_effort": "10",
    "j2_velocity": "2",
    "j3_lower": "-0.1",
    "j3_upper": "0.1",
}

_ARM = """<robot name='three'>
  <link name='base'>{base_inertial}</link>
  <link name='l1'>
    <inertial><origin xyz='0 0 0.1'/><mass value='2'/>
      <inertia ixx='0.02' ixy='0' ixz='0' iyy='0.02' iyz='0' izz='0.01'/></inertial>
  </link>
  <link name='l2'>
    <inertial><origin xyz='{l2_com}' rpy='0 0 0'/><mass value='{l2_mass}'/>
      <inertia ixx='{l2_ixx}' ixy='{l2_ixy}' ixz='0' iyy='{l2_iyy}' iyz='0' izz='{l2_izz}'/>
    </inertial>
    <visual><origin xyz='0 0 0.15'/><geometry>{l2_visual}</geometry></visual>
    <collision><origin xyz='0 0 0.15'/><geometry>{l2_collision}</geometry></collision>
  </link>
  <link name='l3'>
    <inertial><origin xyz='0 0 0.1'/><mass value='0.5'/>
      <inertia ixx='0.002' ixy='0' ixz='0' iyy='0.002' iyz='0' izz='0.001'/></inertial>
  </link>
  <link name='tool'/>
  <link name='sensor'>
    <inertial><mass value='0'/><inertia ixx='0' ixy='0' ixz='0' iyy='0' iyz='0' izz='0'/>
    </inertial>
  </link>
  <joint name='j1' type='revolute'><parent link='base'/><child link='l1'/>
    <origin xyz='0 0 0.1'/><axis xyz='0 0 1'/>
    <limit lower='-3' upper='3' effort='20' velocity='2'/></joint>
  <joint name='j2' type='revolute'><parent link='l1'/><child link='l2'/>
    <origin xyz='{j2_xyz}' rpy='{j2_rpy}'/><axis xyz='{j2_axis}'/>
    <limit lower='{j2_lower}' upper='{j2_upper}' effort='{j2_effort}' velocity='{j2_velocity}'/>
  </joint>
  <joint name='j3' type='prismatic'><parent link='l2'/><child link='l3'/>
    <origin xyz='0 0 0.3'/><axis xyz='0 0 1'/>
    <limit lower='{j3_lower}' upper='{j3_upper}' effort='50' velocity='0.5'/></joint>
  <joint name='flange' type='fixed'><parent link='l3'/><child link='tool'/>
    <origin xyz='0 0 0.2'/></joint>
  <joint name='sensor_joint' type='fixed'><parent link='l2'/><child link='sensor'/></joint>
</robot>
"""


def _arm(tmp_path, **changes: str) -> str:
    """The valid arm with ``changes`` (keys of ``_VALID``) written to ``tmp_path``."""
    unknown = set(changes) - set(_VALID)
    if unknown:
        raise KeyError(f"no such placeholder: {unknown}")
    path = tmp_path / "arm.urdf"
    path.write_text(_ARM.format(**{**_VALID, **changes}))
    return str(path)


def _robot_warnings(caplog) -> list[str]:
    return [
        record.getMessage()
        for record in caplog.records
        if record.levelno >= logging.WARNING and record.name.startswith("robots")
    ]


def test_the_valid_arm_loads_without_a_warning(tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        arm = robots.load(_arm(tmp_path))
    assert arm.nv == 3 and arm.ee_frame == "tool"
    assert _robot_warnings(caplog) == []


# one case per check: (changes, error type, the words the one-line message must hold)
_REFUSED = {
    "negative-mass": ({"l2_mass": "-1"}, UnphysicalURDF, ["link 'l2'", "mass -1 kg", "> 0 kg"]),
    "nan-mass": ({"l2_mass": "nan"}, MalformedURDF, ["link 'l2' mass", "finite", "'nan'"]),
    "infinite-mass": ({"l2_mass": "inf"}, MalformedURDF, ["link 'l2' mass", "'inf'"]),
    "negative-moment": (
        {"l2_ixx": "-0.01"},
        UnphysicalURDF,
        ["link 'l2'", "(-0.01, 0.01, 0.01)", "one negative", "≥ 0"],
    ),
    "indefinite-products": (  # every diagonal entry positive, the matrix still indefinite
        {"l2_ixy": "0.02"},
        UnphysicalURDF,
        ["link 'l2'", "(-0.01, 0.01, 0.03)", "one negative"],
    ),
    "nan-inertia": ({"l2_iyy": "nan"}, MalformedURDF, ["link 'l2' inertia iyy", "'nan'"]),
    "nan-inertial-origin": (
        {"l2_com": "0 0 nan"},
        MalformedURDF,
        ["link 'l2' inertial origin xyz", "3 finite numbers", "'0 0 nan'"],
    ),
    "limits-reversed": (
        {"j2_lower": "2", "j2_upper": "-2"},
        UnphysicalURDF,
        ["joint 'j2'", "lower limit 2 rad above its upper limit -2 rad", "lower ≤ upper"],
    ),
    "prismatic-limits-reversed": (
        {"j3_lower": "0.1", "j3_upper": "-0.1"},
        UnphysicalURDF,
        ["joint 'j3'", "lower limit 0.1 m above its upper limit -0.1 m"],
    ),
    "negative-velocity-limit": (
        {"j2_velocity": "-2"},
        UnphysicalURDF,
        ["joint 'j2'", "velocity limit -2 rad/s", "≥ 0"],
    ),
    "negative-effort-limit": (
        {"j2_effort": "-10"},
        UnphysicalURDF,
        ["joint 'j2'", "effort limit -10 N·m", "≥ 0"],
    ),
    "infinite-effort-limit": (
        {"j2_effort": "inf"},
        MalformedURDF,
        ["joint 'j2' limit effort", "finite", "'inf'"],
    ),
    "zero-axis": (
        {"j2_axis": "0 0 0"},
        UnphysicalURDF,
        ["joint 'j2'", "axis '0 0 0' of length 0", "e.g. '0 0 1'"],
    ),
    "tiny-axis": ({"j2_axis": "1e-12 0 0"}, UnphysicalURDF, ["joint 'j2'", "length 1e-12"]),
    "nan-axis": (  # urdfdom's own report, which names the joint and the component
        {"j2_axis": "0 nan 1"},
        MalformedURDF,
        ["Malformed axis element for joint [j2]", "[nan]"],
    ),
    "nan-origin": (
        {"j2_xyz": "0 nan 0.3"},
        MalformedURDF,
        ["joint 'j2' origin xyz", "3 finite numbers", "'0 nan 0.3'"],
    ),
    "infinite-rpy": ({"j2_rpy": "0 inf 0"}, MalformedURDF, ["joint 'j2' origin rpy", "'0 inf 0'"]),
    "nan-shape-size": (
        {"l2_collision": "<sphere radius='nan'/>"},
        MalformedURDF,
        ["link 'l2' collision sphere radius", "'nan'"],
    ),
}


@pytest.mark.parametrize("changes, error, words", _REFUSED.values(), ids=_REFUSED.keys())
def test_an_absurd_number_is_refused_naming_the_element_and_the_value(
    tmp_path, capfd, changes, error, words
):
    path = _arm(tmp_path, **changes)
    with pytest.raises(error) as info:
        robots.load(path)
    message = str(info.value)
    assert isinstance(info.value, robots.RobotError)
    assert "\n" not in message and path in message
    for word in words:
        assert word in message, (word, message)
    if error is UnphysicalURDF:
        assert message.startswith(f"the URDF '{path}' describes no physical arm: ")
    assert "Error" not in capfd.readouterr().err  # refused before urdfdom reads the file


_ACCEPTED = {
    "point-mass": {"l2_ixx": "0", "l2_iyy": "0", "l2_izz": "0"},  # the paper's arm
    "thin-rod": {"l2_ixx": "0.01", "l2_iyy": "0.01", "l2_izz": "0"},  # finger_edu's lower link
    "rounding": {"l2_ixx": "-1e-12"},  # iCub's ±1e-20 kg·m² moments, at this arm's scale
    "triangle-equality": {"l2_izz": "0.02"},  # a flat plate: Izz = Ixx + Iyy
    "equal-limits": {"j2_lower": "0", "j2_upper": "0"},  # no limit: the double pendulum's
    "zero-velocity-and-effort": {"j2_velocity": "0", "j2_effort": "0"},  # none given
    "unnormalised-axis": {"j2_axis": "0 3 0"},
    "welded-dummy-inertia": {  # a fixed base's root link never moves: anymal's, b1's, go1's
        "base_inertial": "<inertial><mass value='1e-6'/><inertia ixx='1e-6' ixy='1e-6' "
        "ixz='1e-6' iyy='1e-6' iyz='1e-6' izz='1e-6'/></inertial>"
    },
    "welded-massless-inertia": {
        "base_inertial": "<inertial><mass value='0'/><inertia ixx='0.1' ixy='0' ixz='0' "
        "iyy='0.1' iyz='0' izz='0.1'/></inertial>"
    },
}


@pytest.mark.parametrize("changes", _ACCEPTED.values(), ids=_ACCEPTED.keys())
def test_what_real_models_ship_still_loads_without_a_warning(tmp_path, caplog, changes):
    with caplog.at_level(logging.WARNING):
        arm = robots.load(_arm(tmp_path, **changes))
    assert arm.nv == 3
    assert _robot_warnings(caplog) == []
    assert np.isfinite(arm.mass_matrix(arm.neutral())).all()


# inertias the dynamics can use but no rigid body has: loaded, with a warning naming the link
_WARNED = {
    "zero-mass-with-inertia": (
        {"l2_mass": "0"},
        ["link 'l2'", "mass 0 kg", "(0.01, 0.01, 0.01) kg·m²", "marker frame"],
    ),
    "triangle-inequality": (
        {"l2_izz": "0.05"},
        ["link 'l2'", "(0.01, 0.01, 0.05)", "0.01 + 0.01 < 0.05", "Ixx + Iyy ≥ Izz"],
    ),
}


@pytest.mark.parametrize("changes, words", _WARNED.values(), ids=_WARNED.keys())
def test_an_inertia_no_rigid_body_has_is_reported_at_loading(tmp_path, caplog, changes, words):
    path = _arm(tmp_path, **changes)
    (error,) = read_urdf(path).implausible
    assert isinstance(error, UnphysicalURDF) and error.element == "link 'l2'"
    with caplog.at_level(logging.WARNING):
        arm = robots.load(path)
    (warning,) = _robot_warnings(caplog)
    assert warning.startswith("arm: link 'l2' ") and "\n" not in warning
    for word in words:
        assert word in warning and word in str(error), (word, warning)
    assert np.linalg.eigvalsh(arm.mass_matrix(arm.neutral())).min() > 0.0  # still usable


@pytest.mark.parametrize("element", ["visual", "collision"])
def test_a_missing_mesh_is_reported_at_loading(tmp_path, caplog, element):
    mesh = f"<mesh filename='meshes/{element}.stl'/>"
    path = _arm(tmp_path, **{f"l2_{element}": mesh})
    with caplog.at_level(logging.WARNING):
        arm = robots.load(path)  # the dynamics do not need it: loaded, with the warning
    (warning,) = _robot_warnings(caplog)
    assert f"the {element} mesh 'meshes/{element}.stl' of link 'l2' is not on disk" in warning
    assert arm.nv == 3
    caplog.clear()
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / f"{element}.stl").write_text("solid empty\nendsolid empty\n")
    with caplog.at_level(logging.WARNING):
        robots.load(path)
    assert _robot_warnings(caplog) == []  # the same file, with its mesh: no warning


def test_example_robot_data_inertias_no_body_has_are_reported_by_name_and_by_path(caplog, tmp_path):
    """The Allegro hand's finger tips break the triangle inequality (example-robot-data's file):
    by its name and by its path (a saved run reloads its arm so) it loads, naming the links at
    INFO (the user cannot correct a listed model); a copy of the file, the user's own, warns."""
    with caplog.at_level(logging.INFO, logger="robots"):
        hand = robots.load("allegro_right_hand")
        robots.load(hand.source)
    assert [w for w in _robot_warnings(caplog) if "principal moments" in w] == []
    reported = [r for r in caplog.records if "principal moments" in r.getMessage()]
    assert len(reported) == 8 and {r.levelname for r in reported} == {"INFO"}
    caplog.clear()
    own = tmp_path / "hand.urdf"
    own.write_text(Path(hand.source).read_text())
    with caplog.at_level(logging.WARNING):
        robots.load(own)
    warnings = [w for w in _robot_warnings(caplog) if "principal moments" in w]
    assert len(warnings) == 4
    assert any("link 'link_3.0'" in w and "2.3e-06 + 3.49e-06 < 7.27e-06" in w for w in warnings)


# the arms the suite loads (tests/conftest.py, test_robots.py, test_arms_*.py, the scenarios)
_SHIPPED_ARMS = {
    "paper_2link": {},
    "ur5": {},
    "ur3": {},
    "panda": {"locked_joints": PANDA_FINGERS},
    "z1": {"locked_joints": ("jointGripper",)},
    "kinova": {},
    "xarm7": {},
    "so101": {},
    "double_pendulum": {},
    "double_pendulum_continuous": {},
}


@pytest.mark.parametrize("name", _SHIPPED_ARMS)
def test_every_shipped_arm_loads_cleanly(name, caplog):
    with caplog.at_level(logging.WARNING):
        arm = robots.load(name, **_SHIPPED_ARMS[name])
    assert _robot_warnings(caplog) == []
    assert read_urdf(arm.source).implausible == ()
    M = arm.mass_matrix(arm.neutral())
    assert np.linalg.eigvalsh(M).min() > 0.0  # what the checks are for: M(q) is positive definite


def _one_joint_arm(tmp_path) -> robots.Robot:
    path = tmp_path / "one.urdf"
    path.write_text(
        "<robot name='one'><link name='base'/><link name='l1'><inertial><origin xyz='0 0 0.15'/>"
        "<mass value='1'/><inertia ixx='0.01' ixy='0' ixz='0' iyy='0.01' iyz='0' izz='0.01'/>"
        "</inertial></link><link name='tool'/>"
        "<joint name='j1' type='revolute'><parent link='base'/><child link='l1'/>"
        "<axis xyz='0 1 0'/><limit lower='-2' upper='2' effort='10' velocity='2'/></joint>"
        "<joint name='flange' type='fixed'><parent link='l1'/><child link='tool'/>"
        "<origin xyz='0 0 0.3'/></joint></robot>"
    )
    return robots.load(path)  # a robot of one joint is a model (test_robots.py loads one)


def test_a_one_joint_arm_on_a_surface_is_refused_in_one_line(tmp_path):
    arm = _one_joint_arm(tmp_path)
    with pytest.raises(robots.HybridControlError) as info:
        constraint = SurfaceConstraint(arm, Plane([0.3, 0.0, 0.0], [1.0, 0.0, 0.0]), "tool")
        constraint.project(arm.neutral())
    message = str(info.value)
    assert "\n" not in message and "an arm of 1 joint(s): no motion is left" in message, message
