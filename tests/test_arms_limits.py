"""Joint limits in the inverse kinematics of task-space references: a SCARA with a lift.

The arm has two vertical prismatic joints in series, the column lift [0, 0.6] m and the quill
[0, 0.4] m, so that the tool's height is shared between them. Damped least squares splits a
climb equally between the two (the posture keeps them equal) and sends the quill past 0.4 m;
within the limits the lift must take the rest.
"""

from __future__ import annotations

import numpy as np
import pytest

import robots
from constraints import Plane, SurfaceConstraint
from hybridctl.exceptions import ScenarioError
from hybridctl.references.task_space import TaskSpaceReference, line_path


def _inertial(mass: float, com: str = "0 0 0") -> str:
    return (
        f"<inertial><origin xyz='{com}'/><mass value='{mass}'/><inertia ixx='0.01' iyy='0.01'"
        " izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial>"
    )


def scara_urdf(quill_upper: float = 0.4, lift_upper: float = 0.6) -> str:
    return f"""<robot name="scara_lift">
  <link name="base">{_inertial(5.0)}</link>
  <link name="column">{_inertial(2.0)}</link>
  <link name="arm1">{_inertial(1.0, "0.2 0 0")}</link>
  <link name="arm2">{_inertial(1.0, "0.15 0 0")}</link>
  <link name="quill">{_inertial(0.5, "0 0 -0.1")}</link>
  <link name="tool0"/>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="column"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="{lift_upper}" effort="100" velocity="1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="column"/><child link="arm1"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <joint name="elbow" type="revolute"><parent link="arm1"/><child link="arm2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <joint name="quill" type="prismatic"><parent link="arm2"/><child link="quill"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="{quill_upper}" effort="100" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="quill"/><child link="tool0"/>
    <origin xyz="0 0 -0.2"/></joint>
</robot>"""


POSTURE = np.array([0.1, 0.3, 0.8, 0.1])  # m, rad, rad, m
SLOPE = np.deg2rad(70.0)


def _scara(tmp_path, **limits):
    path = tmp_path / "scara.urdf"
    path.write_text(scara_urdf(**limits))
    return robots.load(path)


def _climb(arm, rise: float, t_end: float = 1.0, posture=POSTURE):
    """A reference up a plane tilted by 70°, ``rise`` [m] along it from the posture's point."""
    x0 = arm.frame_position(posture)
    normal = np.array([np.sin(SLOPE), 0.0, np.cos(SLOPE)])
    uphill = np.array([-np.cos(SLOPE), 0.0, np.sin(SLOPE)])
    constraint = SurfaceConstraint(arm, Plane(x0, normal))
    path = line_path(x0, x0 + rise * uphill, 2.0 * t_end)
    return TaskSpaceReference(constraint, path, 5.0, t_end=t_end, posture=posture)


def test_the_scara_loads_with_its_limits_and_tool_frame(tmp_path):
    arm = _scara(tmp_path)
    assert arm.ee_frame == "tool0" and arm.joint_names == ("lift", "shoulder", "elbow", "quill")
    lower, upper = arm.joint_limits
    np.testing.assert_array_equal(lower, [0.0, -2.5, -2.5, 0.0])
    np.testing.assert_array_equal(upper, [0.6, 2.5, 2.5, 0.4])


def test_inverse_kinematics_keeps_the_quill_within_its_limit(tmp_path):
    arm = _scara(tmp_path)
    reference = _climb(arm, 0.75)  # 0.70 m higher: DLS would take the quill to 0.45 m
    quill, lift = reference.configurations[:, 3], reference.configurations[:, 0]
    assert quill.max() <= 0.4 + 1e-8
    assert quill.max() >= 0.4 - 1e-3  # the quill did go to its limit …
    assert lift.max() > 0.45  # … and the lift took the rest of the climb
    assert all(not arm.limit_violations(q) for q in reference.configurations)
    reached = np.array([arm.frame_position(q) for q in reference.configurations])
    np.testing.assert_allclose(reached, reference.points, atol=1e-6)
    assert np.abs([reference.constraint.phi(q)[0] for q in reference.configurations]).max() < 1e-9


def test_without_an_active_limit_the_reference_is_the_damped_least_squares_one(tmp_path):
    """Pink is only called where a limit is in the way: elsewhere the shipped references stay."""
    near = _climb(_scara(tmp_path), 0.2, t_end=0.4)  # a short climb: the quill stays at 0.19 m
    wide = tmp_path / "wide"
    wide.mkdir()
    free = _climb(_scara(wide, quill_upper=50.0, lift_upper=50.0), 0.2, t_end=0.4)
    assert near.configurations[:, 3].max() < 0.3
    np.testing.assert_array_equal(near.configurations, free.configurations)


def test_a_climb_beyond_both_prismatic_joints_names_the_joints_at_their_limits(tmp_path):
    arm = _scara(tmp_path)
    with pytest.raises(ScenarioError, match="within its joint limits") as info:
        _climb(arm, 1.2)  # 1.13 m higher: more than lift and quill can give together
    message = str(info.value)
    assert "'quill'" in message and "'lift'" in message and "limits [0, 0.4]" in message


def test_a_posture_outside_the_limits_is_refused(tmp_path):
    arm = _scara(tmp_path)
    with pytest.raises(ScenarioError, match=r"posture is outside the joint limits.*'quill' = 0.5"):
        _climb(arm, 0.1, posture=np.array([0.1, 0.3, 0.8, 0.5]))


def test_limited_point_ik_reaches_a_target_with_a_limit_active(tmp_path):
    from robots.inverse_kinematics import LimitedPointIK

    arm = _scara(tmp_path)
    target = arm.frame_position(POSTURE) + np.array([0.0, 0.0, 0.75])  # 0.75 m straight up
    solution = LimitedPointIK(arm).solve(POSTURE, target, POSTURE)
    assert solution.error <= 1e-9
    np.testing.assert_allclose(arm.frame_position(solution.q), target, atol=1e-9)
    assert not arm.limit_violations(solution.q)
    assert "quill" in solution.at_limit and solution.at_limit["quill"][0] <= 0.4
    with pytest.raises(robots.InvalidStateError, match="must start within them"):
        LimitedPointIK(arm).solve(np.array([0.1, 0.3, 0.8, 0.45]), target, POSTURE)


def test_limited_point_ik_on_an_offset_point_of_a_continuous_arm():
    from robots.inverse_kinematics import LimitedPointIK

    arm = robots.load("kinova")
    offset = np.array([0.0, 0.0, 0.05])
    start = arm.integrate(arm.neutral(), np.array([0.2, 2.5, 2.0, 0.3, 2.0, 0.1]))
    target = arm.frame_position(start, offset=offset) + np.array([0.05, -0.04, 0.03])
    solution = LimitedPointIK(arm, offset=offset).solve(start, target, start)
    assert solution.error <= 1e-9
    np.testing.assert_allclose(arm.frame_position(solution.q, offset=offset), target, atol=1e-9)
    arm.check_configuration(solution.q)  # the (cos, sin) pairs are still unit vectors


@pytest.mark.parametrize("rows, nv", [(3, 6), (4, 6), (3, 7), (3, 3)])
def test_the_inverse_kinematics_step_is_the_damped_step_with_the_pull_in_the_null_space(rows, nv):
    """task_newton_step (compiled) against its formula in numpy: J⁺_μ r + (I − J⁺J) p, the
    pseudo-inverse of the regularised Gram matrix by SVD; the pull moves nothing of the task
    (J times it vanishes), and with no pull the step is the damped least-squares one."""
    from constraints.linalg import damped_minimum_norm
    from hybridctl.references.task_space import task_newton_step

    rng = np.random.default_rng(rows * 10 + nv)
    for _ in range(20):
        J = rng.normal(size=(rows, nv))
        residual, pull = rng.normal(size=rows), rng.normal(size=nv)
        gram = J @ J.T + 1e-12 * np.eye(rows)
        expected = (
            damped_minimum_norm(J, residual, 1e-6)
            + (np.eye(nv) - J.T @ np.linalg.pinv(gram) @ J) @ pull
        )
        step = task_newton_step(J, residual, pull)
        np.testing.assert_allclose(step, expected, rtol=1e-10, atol=1e-12)
        damped = task_newton_step(J, residual, np.zeros(nv))
        np.testing.assert_array_equal(damped, damped_minimum_norm(J, residual, 1e-6))
        np.testing.assert_allclose(J @ (step - damped), 0.0, atol=1e-10 * np.abs(pull).max())
