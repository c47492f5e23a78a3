"""The robot layer against closed forms, a second URDF parser and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy
from conftest import load_arm

import robots

ERD_ARMS = ["ur5", "panda", "z1", "xarm7", "so101"]


def paper_closed_form(q, v, l1=1.0, l2=1.0, m1=1.0, m2=1.0, g=9.8):
    """M0, G0 of the paper and the corrected C(q, v) v of docs/paper-notes.md item 2."""
    c1, c2, c12, s2 = np.cos(q[0]), np.cos(q[1]), np.cos(q[0] + q[1]), np.sin(q[1])
    M = np.array(
        [
            [
                l2**2 * m2 + 2 * l1 * l2 * m2 * c2 + l1**2 * (m1 + m2),
                l2**2 * m2 + l1 * l2 * m2 * c2,
            ],
            [l2**2 * m2 + l1 * l2 * m2 * c2, l2**2 * m2],
        ]
    )
    G = np.array([m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1, m2 * l2 * g * c12])
    Cv = np.array([-m2 * l1 * l2 * s2 * v[1] * (2 * v[0] + v[1]), m2 * l1 * l2 * s2 * v[0] ** 2])
    return M, G, Cv


def test_paper_arm_matches_closed_form_on_random_states(rng):
    arm = robots.load("paper_2link")
    worst = 0.0
    for _ in range(250):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.uniform(-5, 5, 2)
        M, G, Cv = paper_closed_form(q, v)
        worst = max(
            worst,
            np.abs(arm.mass_matrix(q) - M).max(),
            np.abs(arm.gravity_torques(q) - G).max(),
            np.abs(arm.bias_forces(q, v) - (Cv + G)).max(),
        )
    assert worst <= 1e-10


def test_paper_arm_tip_and_wall_jacobian(rng):
    arm = robots.load("paper_2link")
    assert arm.ee_frame == "tip"
    np.testing.assert_allclose(arm.gravity, [0.0, -9.8, 0.0])
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 2)
        x = arm.frame_position(q)
        np.testing.assert_allclose(
            x, [np.cos(q[0]) + np.cos(q.sum()), np.sin(q[0]) + np.sin(q.sum()), 0.0], atol=1e-12
        )
        # the paper's printed J_Phi^T is the x row of the tip Jacobian
        J = arm.frame_jacobian(q)
        np.testing.assert_allclose(
            J[0], [-np.sin(q[0]) - np.sin(q.sum()), -np.sin(q.sum())], atol=1e-12
        )


@pytest.mark.parametrize("name", ["paper_2link", *ERD_ARMS])
def test_inverse_dynamics_is_mass_matrix_times_a_plus_bias(name, rng):
    arm = load_arm(name) if name in ("paper_2link", "ur5", "panda", "z1") else robots.load(name)
    for _ in range(10):
        q = arm.random_configuration(rng)
        v = rng.normal(size=arm.nv)
        a = rng.normal(size=arm.nv)
        M = arm.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        np.testing.assert_allclose(
            arm.inverse_dynamics(q, v, a), M @ a + arm.bias_forces(q, v), atol=1e-9
        )
        np.testing.assert_allclose(
            arm.bias_forces(q, np.zeros(arm.nv)), arm.gravity_torques(q), atol=1e-10
        )


@pytest.mark.parametrize("name", ["paper_2link", "ur5", "panda", "z1", "xarm7", "kinova"])
def test_forward_kinematics_agrees_with_yourdfpy(name, rng):
    arm = load_arm(name) if name == "panda" else robots.load(name)  # panda: fingers locked
    urdf = yourdfpy.URDF.load(
        arm.source,
        load_meshes=False,
        build_collision_scene_graph=False,
        load_collision_meshes=False,
    )
    links = [f for f in arm.frame_names if f in urdf.link_map]
    assert len(links) >= 3
    for _ in range(5):
        q = arm.random_configuration(rng)
        for joint in urdf.joint_map.values():  # Pinocchio ignores <mimic>: impose it on q
            if joint.mimic is not None and joint.name in arm.joint_names:
                leader = q[arm.model.joints[arm.model.getJointId(joint.mimic.joint)].idx_q]
                follower = arm.model.joints[arm.model.getJointId(joint.name)].idx_q
                q[follower] = joint.mimic.multiplier * leader + joint.mimic.offset
        theta = arm.coordinates(q)  # one number per joint: the angle of a continuous one
        configuration = {
            joint: theta[arm.model.joints[arm.model.getJointId(joint)].idx_v]
            for joint in urdf.actuated_joint_names
            if joint in arm.joint_names
        }
        urdf.update_cfg(configuration)
        for link in links:
            expected = urdf.get_transform(frame_to=link, frame_from=urdf.base_link)[:3, 3]
            np.testing.assert_allclose(arm.frame_position(q, link), expected, atol=1e-9)


def _central_difference(f, robot, q, direction, eps=1e-6):
    return (f(robot.integrate(q, eps * direction)) - f(robot.integrate(q, -eps * direction))) / (
        2 * eps
    )


@pytest.mark.parametrize("name", ["paper_2link", "ur5", "panda", "z1"])
@pytest.mark.parametrize("offset", [None, np.array([0.03, -0.02, 0.05])])
def test_frame_jacobian_and_acceleration_bias_by_finite_differences(name, offset, rng):
    arm = load_arm(name)
    for _ in range(5):
        q = arm.random_configuration(rng)
        v = rng.normal(size=arm.nv)
        J = arm.frame_jacobian(q, offset=offset)
        # x(q ⊕ εv) differentiated along v is J v
        dx = _central_difference(lambda qq: arm.frame_position(qq, offset=offset), arm, q, v)
        np.testing.assert_allclose(J @ v, dx, atol=1e-7)
        # d/dt (J(q) v) along q(t) = q ⊕ t v, at constant v, is J̇ v
        djv = _central_difference(lambda qq: arm.frame_jacobian(qq, offset=offset) @ v, arm, q, v)
        np.testing.assert_allclose(arm.frame_acceleration_bias(q, v, offset=offset), djv, atol=1e-6)
        pd = arm.point_dynamics(q, v, offset=offset)
        np.testing.assert_allclose(pd.jacobian, J, atol=1e-12)
        np.testing.assert_allclose(pd.M, arm.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(pd.bias, arm.bias_forces(q, v), atol=1e-12)


def test_integrate_and_difference_are_inverse(rng):
    arm = robots.load("so101")
    for _ in range(5):
        q0, q1 = arm.random_configuration(rng), arm.random_configuration(rng)
        np.testing.assert_allclose(arm.integrate(q0, arm.difference(q0, q1)), q1, atol=1e-10)


def test_random_configuration_is_reproducible_and_within_limits():
    arm = load_arm("ur5")
    a = arm.random_configuration(np.random.default_rng(3))
    b = arm.random_configuration(np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert np.all(a >= arm.model.lowerPositionLimit) and np.all(a <= arm.model.upperPositionLimit)


def test_locked_joints_reduce_the_model():
    panda = load_arm("panda")
    assert panda.nv == 7 and "panda_finger_joint1" not in panda.joint_names
    assert len(panda.visual_model.geometryObjects) > 5


def test_gravity_override():
    arm = robots.load("paper_2link", gravity=[0.0, 0.0, -9.81])
    np.testing.assert_allclose(arm.gravity_torques(np.array([0.3, 0.2])), 0.0, atol=1e-12)


def test_ee_frame_override_and_default():
    assert load_arm("ur5").ee_frame == "tool0"
    assert robots.load("ur5", ee_frame="wrist_3_link").ee_frame == "wrist_3_link"


def test_load_from_a_urdf_path(tmp_path):
    arm = robots.load(load_arm("paper_2link").source)
    assert arm.nv == 2 and arm.ee_frame == "tip"


# ------------------------------------------------------------------------------------ errors
def test_missing_file_raises(tmp_path):
    with pytest.raises(robots.URDFNotFound, match="no URDF file"):
        robots.load(tmp_path / "nothing.urdf")


def test_malformed_urdf_raises(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(robots.MalformedURDF, match="could not be parsed"):
        robots.load(bad)


def test_urdf_without_joints_raises(tmp_path):
    bad = tmp_path / "static.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(robots.MalformedURDF, match="no movable joint"):
        robots.load(bad)


def test_unknown_model_lists_known_names():
    with pytest.raises(robots.RobotModelNotFound) as info:
        robots.load("ur55")
    assert "paper_2link" in str(info.value) and "ur5" in str(info.value)
    assert isinstance(info.value, robots.HybridControlError)


def test_unknown_frame_lists_frames():
    with pytest.raises(robots.FrameNotFound) as info:
        robots.load("paper_2link", ee_frame="hand")
    assert "'hand'" in str(info.value) and "tip" in str(info.value)
    with pytest.raises(robots.FrameNotFound):
        load_arm("paper_2link").frame_position(np.zeros(2), "nope")


def test_unknown_locked_joint_lists_joints():
    with pytest.raises(robots.JointNotFound, match="joint1"):
        robots.load("paper_2link", locked_joints=["elbow"])


@pytest.mark.parametrize(
    "q, message",
    [
        (np.zeros(3), r"shape \(2,\)"),
        (np.array([0.0, np.nan]), "non-finite"),
        (np.array([np.inf, 0.0]), "non-finite"),
    ],
)
def test_bad_state_raises(q, message):
    arm = load_arm("paper_2link")
    with pytest.raises(robots.InvalidStateError, match=message):
        arm.mass_matrix(q)
    with pytest.raises(robots.InvalidStateError, match=message):
        arm.bias_forces(np.zeros(2), q)
