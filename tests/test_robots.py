"""The robot layer against closed forms, a second URDF parser and finite differences."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from conftest import load_arm

import robots
from robots.robot import PinocchioPoint

ERD_ARMS = ["ur5", "panda", "z1", "xarm7", "so101"]
MODELS = robots.available_models()  # every name load() accepts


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


_MIXED_JOINTS_URDF = """<robot name="mixed">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0.02 0.05"/><mass value="1.3"/>
    <inertia ixx="0.02" iyy="0.03" izz="0.01" ixy="0.001" ixz="0" iyz="0.002"/></inertial></link>
  <link name="b"><inertial><origin xyz="0 0.2 0"/><mass value="0.7"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.05 0 0.1"/><mass value="0.5"/>
    <inertia ixx="0.004" iyy="0.005" izz="0.006" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.3" rpy="0.2 0 0.1"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="1"/></joint>
  <joint name="tilt" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0.2 0 0.1" rpy="0 0.4 0"/><axis xyz="0.3 0.4 -0.866"/>
    <limit lower="-3" upper="3" effort="100" velocity="1"/></joint>
  <joint name="spin" type="continuous"><parent link="b"/><child link="c"/>
    <origin xyz="0 0.4 0" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/></joint>
  <joint name="flange" type="fixed"><parent link="c"/><child link="tool"/>
    <origin xyz="0.1 -0.05 0.2" rpy="0.5 -0.3 0.2"/></joint>
</robot>
"""


@pytest.mark.parametrize("name", ["paper_2link", "ur5", "panda", "kinova", "mixed"])
def test_frame_state_of_pinocchio_data_equals_pinocchio_frame_functions(name, rng, tmp_path):
    """What the compiled step reads of Pinocchio's data after its two passes (CRBA in the world
    convention, the nonlinear effects) equals Pinocchio's own frame functions and M⁻¹, on every
    frame of the arm (revolute, prismatic and continuous joints, fixed frames)."""
    if name == "mixed":
        path = tmp_path / "mixed.urdf"
        path.write_text(_MIXED_JOINTS_URDF)
        arm = robots.load(path, ee_frame="tool")
    else:
        arm = load_arm(name)
    model = arm.model
    reference = model.createData()
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for _ in range(5):
        q, v = arm.random_configuration(rng), rng.normal(size=arm.nv)
        M = arm.mass_matrix(q)
        pin.forwardKinematics(model, reference, q, v, np.zeros(arm.nv))
        pin.computeJointJacobians(model, reference, q)
        pin.updateFramePlacements(model, reference)
        for frame_id in range(1, len(model.frames)):
            state = PinocchioPoint(*arm.evaluate_point(q, v, frame_id))
            np.testing.assert_allclose(state.M, M, atol=1e-13)
            np.testing.assert_allclose(state.M_inv @ M, np.eye(arm.nv), atol=1e-9)
            np.testing.assert_allclose(state.bias, arm.bias_forces(q, v), atol=1e-12)
            expected = (
                reference.oMf[frame_id].homogeneous,
                pin.getFrameJacobian(model, reference, frame_id, world),
                pin.getFrameClassicalAcceleration(model, reference, frame_id, world).vector,
                pin.getFrameVelocity(model, reference, frame_id, world).vector,
            )
            actual = (state.placement, state.J6, state.acceleration, state.velocity)
            for got, want in zip(actual, expected, strict=True):
                np.testing.assert_allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("arm_name", ["ur5", "kinova"])  # kinova: continuous joints, nq > nv
@pytest.mark.parametrize("batched", [True, False], ids=["batched-rnea", "rnea-per-state"])
@pytest.mark.parametrize("offset", [None, np.array([0.03, -0.02, 0.05])])
def test_the_batch_passes_equal_the_single_state_ones(offset, batched, arm_name, rng, monkeypatch):
    """What dynamics_residual and the tool-point metrics evaluate along a log equals the
    validated one-state methods."""
    if not batched:
        monkeypatch.setattr("robots.robot._BATCHED_RNEA", None)  # a build without rneaInParallel
    arm = load_arm(arm_name)
    Q = np.array([arm.random_configuration(rng) for _ in range(6)])
    V, A = rng.normal(size=(6, arm.nv)), rng.normal(size=(6, arm.nv))
    torques = arm.inverse_dynamics_along(Q, V, A)
    jacobians = arm.point_jacobians_along(Q, offset=offset)
    points = arm.points_along(Q, offset=offset)
    for k in range(6):
        np.testing.assert_allclose(torques[k], arm.inverse_dynamics(Q[k], V[k], A[k]), atol=1e-12)
        expected = arm.frame_jacobian(Q[k], offset=offset)
        np.testing.assert_allclose(jacobians[k], expected, atol=1e-12)
        np.testing.assert_allclose(points[k], arm.frame_position(Q[k], offset=offset), atol=1e-14)
    assert arm.points_along(Q[:0]).shape == (0, 3)
    assert arm.inverse_dynamics_along(Q[:0], V[:0], A[:0]).shape == (0, arm.nv)
    with pytest.raises(ValueError, match="one of each per state"):
        arm.inverse_dynamics_along(Q, V[:5], A)


def test_a_copied_robot_reads_its_own_pinocchio_data(rng):
    """The views compiled code reads alias the robot's own data, also for a deep copy (whose
    data is a new object): a copy evaluates its own state, not a snapshot or the original's."""
    arm = load_arm("ur5")
    frame_id = arm.frame_id()
    states = [(arm.random_configuration(rng), rng.normal(size=arm.nv)) for _ in range(3)]
    arm.evaluate_point(*states[0], frame_id)  # the views are made
    copied = copy.deepcopy(arm)
    expected = PinocchioPoint(*arm.evaluate_point(*states[1], frame_id))
    arm.evaluate_point(*states[2], frame_id)
    actual = PinocchioPoint(*copied.evaluate_point(*states[1], frame_id))
    for got, want in zip(actual, expected, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)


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


# ------------------------------------------------------------------------- loading any URDF
_LINK = (
    "<link name='{name}'><inertial><mass value='1'/><inertia ixx='0.01' iyy='0.01' izz='0.01' "
    "ixy='0' ixz='0' iyz='0'/></inertial></link>"
)
_REVOLUTE = (
    "<joint name='{name}' type='revolute'><parent link='{parent}'/><child link='{child}'/>"
    "<origin xyz='0 0 0.3'/><axis xyz='0 1 0'/>"
    "<limit lower='-2' upper='2' effort='10' velocity='2'/></joint>"
)


def _urdf(tmp_path, body: str, name: str = "arm") -> str:
    path = tmp_path / f"{name}.urdf"
    path.write_text(f"<robot name='{name}'>{body}</robot>")
    return str(path)


@pytest.mark.parametrize(
    "gravity, message",
    [
        ([0.0, -9.81], "3 finite numbers"),
        ([0.0, 0.0, 0.0, -9.81], "3 finite numbers"),
        ([0.0, np.nan, -9.81], "3 finite numbers"),
        ([0.0, 0.0, np.inf], "3 finite numbers"),
        ("down", "got 'down'"),
        (-9.81, "e.g. \\[0, 0, -9.81\\]"),
    ],
)
def test_bad_gravity_raises_a_typed_error(gravity, message):
    with pytest.raises(robots.InvalidRobotParameter, match=message) as info:
        robots.load("paper_2link", gravity=gravity)
    assert isinstance(info.value, robots.RobotError) and "[m/s²]" in str(info.value)


def test_locked_joints_given_as_one_string_raise():
    with pytest.raises(robots.InvalidRobotParameter, match=r"write \['joint1'\]"):
        robots.load("paper_2link", locked_joints="joint1")


@pytest.mark.parametrize(
    "body, message",
    [
        # lxml's own checks, naming the element at fault
        ("<link name='a'/><joint name='j' type='revolute'>", "not well-formed XML.*line 1"),
        (
            _LINK.format(name="a") + _REVOLUTE.format(name="j", parent="a", child="b"),
            "the child link 'b' of joint 'j' is not defined; the links are: a",
        ),
        (
            _LINK.format(name="a") + _LINK.format(name="b")
            + _REVOLUTE.format(name="j", parent="c", child="b"),
            "the parent link 'c' of joint 'j' is not defined",
        ),
        (
            _LINK.format(name="a") + _LINK.format(name="b")
            + "<joint name='j' type='hinge'><parent link='a'/><child link='b'/></joint>",
            "joint 'j' has type 'hinge'",
        ),
        (
            _LINK.format(name="a") + _LINK.format(name="b") + _LINK.format(name="c")
            + _REVOLUTE.format(name="j", parent="a", child="b"),
            "one root link; this one has 2: a, c",
        ),
        (
            _LINK.format(name="a") + "<link name='b'><inertial><mass value='heavy'/></inertial>"
            "</link>" + _REVOLUTE.format(name="j", parent="a", child="b"),
            "link 'b' mass must be a finite number; got 'heavy'",
        ),
        # urdfdom's own message, which it writes to the C-level stderr: captured
        (
            _LINK.format(name="a") + _LINK.format(name="b")
            + "<joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint>",
            r"Joint \[j\] is of type REVOLUTE but it does not specify limits",
        ),
        (
            _LINK.format(name="a") + _LINK.format(name="b")
            + _REVOLUTE.format(name="j", parent="a", child="b").replace("0 1 0", "0 one 0"),
            r"Malformed axis element for joint \[j\]",
        ),
    ],
    ids=["not-xml", "missing-child", "missing-parent", "bad-type", "two-roots", "bad-mass",
         "urdfdom-no-limits", "urdfdom-bad-axis"],
)  # fmt: skip
def test_urdf_errors_say_what_is_wrong(tmp_path, capfd, body, message):
    path = _urdf(tmp_path, body)
    with pytest.raises(robots.MalformedURDF, match=message) as info:
        robots.load(path)
    assert path in str(info.value)
    assert "Error" not in capfd.readouterr().err  # urdfdom's report is in the error, not stderr


def test_a_floating_base_is_refused_with_the_fix(tmp_path):
    body = (
        "<link name='world'/>" + _LINK.format(name="a") + _LINK.format(name="b")
        + "<joint name='base' type='floating'><parent link='world'/><child link='a'/></joint>"
        + _REVOLUTE.format(name="j", parent="a", child="b")
    )  # fmt: skip
    path = _urdf(tmp_path, body)
    with pytest.raises(robots.UnsupportedJoint, match="floating base") as info:
        robots.load(path)
    message = str(info.value)
    assert "'base'" in message and 'type="fixed"' in message and "locked_joints=['base']" in message
    fixed = robots.load(path, locked_joints=["base"])  # the fix the message gives
    assert fixed.nv == 1 and fixed.joint_names == ("j",)


def test_a_planar_joint_is_refused(tmp_path):
    body = (
        _LINK.format(name="a") + _LINK.format(name="b")
        + "<joint name='slide' type='planar'><parent link='a'/><child link='b'/>"
        "<axis xyz='0 0 1'/></joint>"
    )  # fmt: skip
    with pytest.raises(robots.UnsupportedJoint, match="'slide' is a planar joint"):
        robots.load(_urdf(tmp_path, body))


def test_a_gripper_s_mimic_fingers_are_locked_by_default_and_logged(caplog):
    with caplog.at_level("INFO", logger="robots.loading"):
        arm = robots.load("panda")
    assert arm.nv == 7 and "panda_finger_joint1" not in arm.joint_names
    assert "mimic) joints panda_finger_joint1, panda_finger_joint2 are locked" in caplog.text
    assert robots.load("baxter").nv == 15  # its four fingers, both arms and the head stay


@pytest.mark.parametrize(
    "name, chain, joints",
    [
        ("tiago", "hand_grasping_frame", ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)))),  # noqa: E501
        ("anymal", "LF_FOOT", ("LF_HAA", "LF_HFE", "LF_KFE")),
        ("baxter", "left_gripper", tuple(f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))),  # noqa: E501
    ],
    ids=["tiago-arm", "anymal-leg", "baxter-left-arm"],
)  # fmt: skip
def test_one_limb_of_a_larger_robot_is_its_chain_to_a_frame(name, chain, joints, caplog):
    """chain= keeps the joints from the root to the frame (the head, the wheels, the other legs
    and arms locked, and logged), and the frame is the end effector."""
    with caplog.at_level("INFO", logger="robots.loading"):
        arm = robots.load(name, chain=chain)
    assert arm.joint_names == joints and arm.ee_frame == chain
    assert f"the chain to '{chain}' keeps its {len(joints)} joints" in caplog.text


def test_a_chain_that_is_not_a_frame_is_named():
    with pytest.raises(robots.FrameNotFound, match="frame 'LF_HAND' does not exist"):
        robots.load("anymal", chain="LF_HAND")
    with pytest.raises(robots.InvalidRobotParameter, match="chain must be a frame name"):
        robots.load("anymal", chain=3)  # type: ignore[arg-type]


def test_a_mimic_coupling_inside_the_arm_is_refused(tmp_path):
    """A joint that follows another, with a moving joint after it, is not a gripper's finger:
    locking it would lock the arm; it is refused with the fix."""
    revolute = (
        "<joint name='{n}' type='revolute'><parent link='{p}'/><child link='{c}'/>"
        "<axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/>{m}</joint>"
    )
    body = "".join(_LINK.format(name=n) for n in "abcd") + "".join(
        revolute.format(n=n, p=p, c=c, m=m)
        for n, p, c, m in (("j1", "a", "b", ""),
                           ("j2", "b", "c", "<mimic joint='j1' multiplier='1'/>"),
                           ("j3", "c", "d", ""))
    )  # fmt: skip
    with pytest.raises(robots.UnsupportedJoint, match="mimic") as info:
        robots.load(_urdf(tmp_path, body))
    assert "locked_joints=['j1', 'j2']" in str(info.value)


def test_example_robot_data_floating_bases_are_loaded_fixed(caplog):
    entry = MODELS["so101"]
    assert entry.floating_base and "loaded here with its root link fixed" in entry.description
    with caplog.at_level("INFO", logger="robots.loading"):
        arm = robots.load("so101")
    assert arm.nq == arm.nv == 6 and "root link fixed" in caplog.text


# ----------------------------------------------------------------------------- end effector
@pytest.mark.parametrize(
    "name, kwargs, frame, ties",
    [
        ("kinova", {}, "j2s6s200_end_effector", ()),  # not a finger tip
        ("double_pendulum", {}, "link2_tip", ()),  # not the elbow
        ("tiago", {}, "hand_grasping_frame", ("hand_tool_link",)),  # not the base laser
        (
            "baxter",
            {"locked_joints": [f"{s}_gripper_{f}_finger_joint" for s in "lr" for f in "lr"]},
            "left_gripper",
            ("right_gripper",),  # two arms: no single answer
        ),
        ("paper_2link", {}, "tip", ()),  # the shipped and known tool frames stay
        ("ur5", {}, "tool0", ()),
        ("z1", {"locked_joints": ["jointGripper"]}, "gripperStator", ()),
    ],
)
def test_default_end_effector_is_the_tip_of_the_longest_chain(name, kwargs, frame, ties, caplog):
    with caplog.at_level("INFO", logger="robots.loading"):
        arm = robots.load(name, **kwargs)
    assert arm.ee_frame == frame
    for tie in ties:
        assert tie in caplog.text and "no single end effector" in caplog.text
    if ties or name in ("kinova", "double_pendulum"):
        assert f"'{frame}'" in caplog.text  # the choice is logged


def test_a_bare_last_link_gives_the_far_end_of_its_geometry():
    arm = robots.load("double_pendulum")
    q = arm.integrate(arm.neutral(), np.array([0.4, -0.7]))
    elbow, tip = arm.frame_position(q, "link2"), arm.frame_position(q)
    assert np.linalg.norm(tip - elbow) == pytest.approx(0.22, abs=2e-3)  # the STL's length
    again = robots.load(arm.source, ee_frame="link2_tip")  # what a saved run rebuilds
    np.testing.assert_allclose(again.frame_position(q), tip, atol=1e-15)


def test_available_models_describe_the_choice_and_its_ties():
    models = MODELS
    assert "hand_grasping_frame" in models["tiago"].description
    assert "tied with hand_tool_link" in models["tiago"].description
    assert "gripper (mimic) joints panda_finger_joint2 locked" in models["panda"].description


# -------------------------------------------------------------------- names and their files
def _words(text: str) -> set[str]:
    words = {w for w in re.split(r"[^a-z0-9]+", text.lower()) if w}
    return {w[:-1] if len(w) > 3 and w.endswith("s") else w for w in words}


# names whose file does not spell them, each checked another way
_SPELLED_ELSEWHERE = {"solo8": lambda arm: arm.nv == 8}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_listed_name_loads_the_urdf_it_names(name):
    entry = MODELS[name]
    assert entry.urdf.is_file()
    robot_name = (yourdfpy.URDF.load(str(entry.urdf), load_meshes=False,
                                     build_scene_graph=False, load_collision_meshes=False,
                                     build_collision_scene_graph=False).robot.name)  # fmt: skip
    spelled = _words(entry.urdf.stem) | _words(robot_name) | _words(entry.urdf.parent.parent.name)
    try:
        arm = robots.load(name)
    except robots.UnsupportedJoint:  # mimic joints: the URDF is still the named one
        arm = None
    except robots.MalformedURDF as error:  # a bare floating body (a quadrotor): no joint
        assert "no movable joint" in str(error) and "no movable joint" in entry.description
        arm = None
    if name in _SPELLED_ELSEWHERE:
        assert arm is not None and _SPELLED_ELSEWHERE[name](arm)
    else:
        assert _words(name) <= spelled, (name, entry.urdf.name, robot_name)
    if arm is not None:
        assert arm.source == str(entry.urdf)


def test_ur3_is_the_ur3():
    ur3, ur5 = robots.load("ur3"), load_arm("ur5")
    assert ur3.source.endswith("ur3_robot.urdf") and ur3.ee_frame == "tool0"
    q = ur5.integrate(ur5.neutral(), np.full(6, 0.4))
    reach = np.linalg.norm(ur3.frame_position(q)), np.linalg.norm(ur5.frame_position(q))
    assert reach[0] < 0.8 * reach[1]  # the UR3 is the smaller arm
    assert "talos_legs" not in MODELS  # built in code, from another file


# ------------------------------------------------------------------------ relative paths
def test_relative_urdf_paths_resolve_against_base_dir(tmp_path, monkeypatch):
    folder = tmp_path / "scenarios" / "models"
    folder.mkdir(parents=True)
    (folder / "arm.urdf").write_text(Path(load_arm("paper_2link").source).read_text())
    monkeypatch.chdir(tmp_path.parent)  # somewhere else
    arm = robots.load("models/arm.urdf", base_dir=tmp_path / "scenarios")
    assert arm.nv == 2 and arm.source == str((folder / "arm.urdf").resolve())
    with pytest.raises(robots.URDFNotFound):
        robots.load("models/arm.urdf")  # relative to the current folder: not there
    base = tmp_path / "scenarios"
    assert robots.resolve_model("models/arm.urdf", base) == str((folder / "arm.urdf").resolve())
    assert robots.resolve_model("ur5", base) == "ur5"  # names stay names
    assert robots.resolve_model(str(folder / "arm.urdf"), tmp_path) == str(folder / "arm.urdf")
    assert robots.resolve_model({"not": "a path"}, base) == {"not": "a path"}
    with pytest.raises(robots.InvalidRobotParameter, match="existing folder"):
        robots.resolve_model("models/arm.urdf", tmp_path / "nowhere")


def test_a_robot_refuses_a_model_with_a_free_flyer():
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    with pytest.raises(robots.UnsupportedJoint, match="'base' is a JointModelFreeFlyer joint"):
        robots.Robot(model, name="floating", ee_frame="universe", source="(built)")


def test_joint_limits_treat_an_empty_urdf_range_as_no_limit(rng):
    pendulum = robots.load("double_pendulum")  # its URDF gives lower = upper = 0
    lower, upper = pendulum.joint_limits
    assert np.isneginf(lower).all() and np.isposinf(upper).all()
    draws = np.array([pendulum.random_configuration(rng) for _ in range(20)])
    assert draws.std(axis=0).min() > 0.5  # drawn over [-π, π], not pinned at 0
    assert not pendulum.limit_violations(draws[0])
    ur5 = load_arm("ur5")
    q = ur5.neutral()
    q[2] = 3.5  # the elbow's limits are ±π
    assert list(ur5.limit_violations(q)) == ["elbow_joint"]
    np.testing.assert_allclose(ur5.limit_violations(q)["elbow_joint"], (3.5, -np.pi, np.pi))


def test_the_listing_says_why_an_example_robot_data_loader_is_left_out(capsys):
    from hybridctl.cli.commands import main

    left_out = robots.left_out_models()
    assert "talos_legs" in left_out and "talos_reduced.urdf" in left_out["talos_legs"]
    assert not set(left_out) & set(MODELS)
    assert main(["robots"]) == 0
    listing = capsys.readouterr().out
    assert "Left out of example-robot-data's" in listing
    for name, reason in left_out.items():
        assert f"{name}" in listing and reason in listing
