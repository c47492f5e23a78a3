"""The true arm (plant.urdf) and the true surfaces: what the plant's model is made of changes
exactly as the world asks, as Pinocchio and yourdfpy read the written file."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from conftest import load_arm

import robots
from constraints import Cylinder, ImplicitSurface, Plane, Sphere, SurfaceConstraint
from hybridctl.plant import JointFriction
from hybridctl.world import World, WorldError
from hybridctl.world.realise import PLANT_URDF, realise
from hybridctl.world.surface import moved_surface, rotation


def _constraint(name: str) -> SurfaceConstraint:
    """A plane under each arm's end effector at its neutral configuration (10 cm below)."""
    arm = load_arm(name)
    x = arm.frame_position(arm.neutral())
    return SurfaceConstraint(arm, Plane(x - [0.0, 0.0, 0.1], [0.0, 0.0, 1.0]))


def _yourdfpy(path) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)


def _configurations(robot, count=5):
    rng = np.random.default_rng(3)
    return [robot.random_configuration(rng) for _ in range(count)]


@pytest.mark.parametrize("name", ["paper_2link", "ur5", "panda", "z1"])
def test_the_nominal_world_realises_the_nominal_arm_exactly(name, tmp_path):
    nominal = _constraint(name)
    true = realise(World.preset("nominal"), nominal, tmp_path)
    assert (tmp_path / PLANT_URDF).read_text() == true.urdf_text
    robot, arm = true.robot, nominal.robot
    assert robot is not arm and robot.joint_names == arm.joint_names
    assert robot.ee_frame == arm.ee_frame and np.array_equal(robot.gravity, arm.gravity)
    for q in _configurations(arm):
        np.testing.assert_array_equal(robot.mass_matrix(q), arm.mass_matrix(q))
        np.testing.assert_array_equal(robot.frame_position(q), arm.frame_position(q))
    assert true.constraint.surfaces == nominal.surfaces and true.friction is None
    assert true.torque_limit is None


def test_masses_centres_of_mass_and_inertias_of_the_loaded_plant(tmp_path):
    """With inertia_scale = mass_scale on a link (the same shape made denser) every URDF link
    of its body scales alike, so the merged body Pinocchio builds is the nominal one with its
    centre of mass moved by the shift and its mass and inertia about it scaled."""
    nominal = _constraint("ur5")
    arm = nominal.robot
    scale = [1.1, 0.9, 1.05, 0.95, 1.2, 0.8]
    shifts = np.array([[0.01, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, -0.01],
                       [0.003, 0.004, 0.0], [0.0, 0.0, 0.0], [-0.002, 0.001, 0.005]])  # fmt: skip
    world = World(arm={"mass_scale": scale, "inertia_scale": scale, "com_shift": shifts.tolist()})
    true = realise(world, nominal, tmp_path)
    for i, name in enumerate(arm.joint_names):
        joint = arm.model.getJointId(name)
        before, after = arm.model.inertias[joint], true.robot.model.inertias[joint]
        assert after.mass == pytest.approx(scale[i] * before.mass, rel=1e-14)
        np.testing.assert_allclose(after.lever, before.lever + shifts[i], rtol=0, atol=1e-14)
        np.testing.assert_allclose(after.inertia, scale[i] * before.inertia, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(true.drawn.com_shift, shifts)


def test_each_urdf_link_is_scaled_and_shifted_in_its_own_frame(tmp_path):
    """yourdfpy reads plant.urdf: each link's mass × s, inertia × k, centre of mass + R_ℓᵀ Δc."""
    nominal = _constraint("panda")
    world = World(seed=1, arm={"mass_scale": 1.2, "inertia_scale": 0.7, "com_shift": 0.01})
    true = realise(world, nominal, tmp_path)
    before = _yourdfpy(nominal.robot.source)
    after = _yourdfpy(tmp_path / PLANT_URDF)
    links = {link.name: link for link in after.robot.links}
    checked = 0
    for link in before.robot.links:
        moved = links[link.name]
        if link.inertial is None or link.name in ("panda_link0",):  # the fixed base: no body
            continue
        assert moved.inertial.mass == pytest.approx(1.2 * link.inertial.mass, rel=1e-14)
        np.testing.assert_allclose(moved.inertial.inertia, 0.7 * link.inertial.inertia, rtol=1e-14)
        shift = moved.inertial.origin[:3, 3] - link.inertial.origin[:3, 3]
        assert np.linalg.norm(shift) == pytest.approx(0.01, rel=1e-9)  # a rotation of Δc
        checked += 1
    assert checked >= 7
    np.testing.assert_allclose(np.linalg.norm(true.drawn.com_shift, axis=1), 0.01, rtol=1e-12)


def test_link_lengths_change_by_the_offsets_in_pinocchio_and_in_yourdfpys_kinematics(tmp_path):
    nominal = _constraint("ur5")
    arm = nominal.robot
    offsets = [0.01, 0.0, -0.02, 0.005, 0.003, -0.001]
    true = realise(World(arm={"length_offset": offsets}), nominal, tmp_path)
    before, after = _yourdfpy(arm.source), _yourdfpy(tmp_path / PLANT_URDF)
    joints = {joint.name: joint for joint in before.robot.joints}
    for i, name in enumerate(arm.joint_names):
        t0 = arm.model.jointPlacements[arm.model.getJointId(name)].translation
        t1 = true.robot.model.jointPlacements[true.robot.model.getJointId(name)].translation
        assert np.linalg.norm(t1) == pytest.approx(np.linalg.norm(t0) + offsets[i], abs=1e-14)
        np.testing.assert_allclose(t1 / np.linalg.norm(t1), t0 / np.linalg.norm(t0), atol=1e-14)
    rng = np.random.default_rng(5)
    for _ in range(3):  # FK: the child link moves by δ t̂ in its parent link's frame, at any q
        cfg = {name: float(rng.uniform(-2.0, 2.0)) for name in before.actuated_joint_names}
        before.update_cfg(cfg)
        after.update_cfg(cfg)
        for i, name in enumerate(arm.joint_names):
            joint = joints[name]
            relative = [urdf.get_transform(joint.child, joint.parent) for urdf in (before, after)]
            t = joint.origin[:3, 3]
            expected = offsets[i] * t / np.linalg.norm(t)
            np.testing.assert_allclose(relative[1][:3, 3] - relative[0][:3, 3], expected,
                                       atol=1e-12)  # fmt: skip
            np.testing.assert_allclose(relative[1][:3, :3], relative[0][:3, :3], atol=1e-12)


def test_the_paper_arms_tip_moves_along_its_first_link(tmp_path):
    nominal = SurfaceConstraint(load_arm("paper_2link"), Plane([0, 0, 0], [1, 0, 0]))
    true = realise(World(arm={"length_offset": [0.0, 0.05], "mass_scale": [2.0, 0.5]}), nominal)
    for q in _configurations(nominal.robot):
        shift = true.robot.frame_position(q) - nominal.robot.frame_position(q)
        np.testing.assert_allclose(shift, 0.05 * np.array([np.cos(q[0]), np.sin(q[0]), 0.0]),
                                   atol=1e-14)  # fmt: skip
    masses = [true.robot.model.inertias[j].mass for j in (1, 2)]
    assert masses == [2.0, 0.5]


def test_joints_without_length_keep_it_and_a_listed_offset_for_them_is_refused():
    nominal = _constraint("panda")
    arm = nominal.robot
    lengths = np.array(
        [np.linalg.norm(arm.model.jointPlacements[j].translation) for j in range(1, 8)]
    )
    true = realise(World(arm={"length_offset": 0.002}), nominal)
    np.testing.assert_array_equal(true.drawn.length_offset, np.where(lengths > 0, 0.002, 0.0))
    listed = [0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0]  # panda_joint2's origin has no translation
    with pytest.raises(WorldError, match=r"^world\.arm\.length_offset: joint 'panda_joint2'"):
        realise(World(arm={"length_offset": listed}), nominal)
    with pytest.raises(WorldError, match=r"would turn it around"):
        realise(World(arm={"length_offset": -0.5}), nominal)


def test_friction_is_written_into_the_urdf_and_returned(tmp_path):
    nominal = _constraint("z1")
    scenario_friction = JointFriction(0.1, 0.05, smoothing_velocity=0.02)
    viscous = [0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
    true = realise(World(arm={"viscous": viscous}), nominal, tmp_path, friction=scenario_friction)
    np.testing.assert_array_equal(true.robot.model.damping, viscous)
    np.testing.assert_array_equal(true.robot.model.friction, np.full(6, 0.05))
    parameters = true.friction.parameters(6)
    np.testing.assert_array_equal(parameters.viscous, viscous)
    np.testing.assert_array_equal(parameters.coulomb, np.full(6, 0.05))
    assert true.friction.smoothing_velocity == 0.02
    kept = realise(World(), nominal, friction=scenario_friction)
    assert kept.friction is scenario_friction


def test_draws_are_reproducible_from_the_seed():
    nominal = _constraint("ur5")
    table = {"preset": "realistic", "arm": {"com_shift": 0.005, "length_offset": 0.001}}
    first = realise(World.from_table(table), nominal)
    again = realise(World.from_table(table), nominal)
    other = realise(World.from_table({**table, "seed": 1}), nominal)
    assert first.urdf_text == again.urdf_text and first.urdf_text != other.urdf_text
    for name, value in first.drawn._asdict().items():
        if value is not None:
            np.testing.assert_array_equal(value, getattr(again.drawn, name), err_msg=name)
    q = nominal.robot.neutral() + 0.3
    np.testing.assert_array_equal(first.robot.mass_matrix(q), again.robot.mass_matrix(q))
    assert not np.array_equal(first.robot.mass_matrix(q), other.robot.mass_matrix(q))
    np.testing.assert_array_equal(first.torque_limit, [150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


def test_the_true_constraint_keeps_the_frame_offset_partition_and_branch_hint():
    arm = load_arm("paper_2link")
    wall = SurfaceConstraint(
        arm, Plane([0, 0, 0], [1, 0, 0]), "tip", [0.0, 0.0, 0.0],
        independent_joints=["joint1"], branch_hint=[1, -2], rank_tolerance=1e-5,
    )  # fmt: skip
    true = realise(World(surface={"offset": 0.01}), wall)
    constraint = true.constraint
    assert constraint.robot is true.robot and constraint.frame == "tip"
    np.testing.assert_array_equal(constraint.offset, [0.0, 0.0, 0.0])
    assert constraint.independent_joints == ("joint1",)
    assert constraint.tangent.rank_tolerance == 1e-5
    # at the paper's singular start the hint picks the same branch as the nominal one
    np.testing.assert_array_equal(
        constraint.nullspace(np.array([0.0, np.pi])), wall.nullspace(np.array([0.0, np.pi]))
    )
    assert constraint.surfaces[0].point.tolist() == [0.01, 0.0, 0.0]


# ------------------------------------------------------------------------------- surfaces
def test_a_plane_moves_along_its_normal_and_tilts_about_an_axis_in_it():
    plane = Plane([0.1, 0.2, 0.3], [0.0, 0.0, 1.0])
    moved = moved_surface(plane, 0.002, 0.1)
    np.testing.assert_allclose(moved.point, [0.1, 0.2, 0.302], atol=1e-15)
    np.testing.assert_allclose(moved.normal, [0.0, -np.sin(0.1), np.cos(0.1)], atol=1e-15)
    about_y = moved_surface(plane, 0.0, 0.1, tilt_axis=[0.0, 1.0, 1.0])  # projected: y
    np.testing.assert_allclose(about_y.normal, [np.sin(0.1), 0.0, np.cos(0.1)], atol=1e-15)
    assert moved_surface(plane, 0.0, 0.0) is plane
    x_normal = moved_surface(Plane([0, 0, 0], [1, 0, 0]), 0.0, 0.2)  # x is the normal: y
    np.testing.assert_allclose(x_normal.normal, rotation(np.array([0, 1.0, 0]), 0.2)[:, 0])


def test_curved_surfaces_move_along_the_normal_at_the_contact_point():
    anchor = np.array([0.0, 0.3, 0.4])  # on the sphere, ∇φ = (0, 0.6, 0.8)
    sphere = moved_surface(Sphere([0, 0, 0], 0.5), 0.01, 0.0, anchor=anchor)
    np.testing.assert_allclose(sphere.center, [0.0, 0.006, 0.008], atol=1e-15)
    assert sphere.value(anchor + 0.01 * np.array([0.0, 0.6, 0.8])) == pytest.approx(0, abs=1e-15)
    pipe = Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.05)
    moved = moved_surface(pipe, -0.003, 0.05, anchor=np.array([0.0, 0.7, 0.05]))
    np.testing.assert_allclose(moved.point, [0.0, 0.0, -0.003], atol=1e-15)
    np.testing.assert_allclose(moved.axis, [0.0, np.cos(0.05), np.sin(0.05)], atol=1e-15)
    sheet = ImplicitSurface(lambda x: x[2] - 0.1 * x[0] ** 2, name="bowl")
    shifted = moved_surface(sheet, 0.02, 0.0, anchor=np.array([0.0, 0.0, 0.0]))
    x = np.array([0.3, -0.2, 0.009])
    up = x + np.array([0.0, 0.0, 0.02])
    assert shifted.value(up) == pytest.approx(sheet.value(x), abs=1e-15)
    with pytest.raises(WorldError, match=r"^world\.surface\.tilt: surface #1 is a Sphere"):
        moved_surface(Sphere([0, 0, 0], 0.5), 0.0, 0.1)
    with pytest.raises(WorldError, match=r"^world\.surface\.offset: .*pass q"):
        moved_surface(Sphere([0, 0, 0], 0.5), 0.01, 0.0)


def test_realise_moves_a_sphere_at_the_start_and_writes_plant_urdf_into_the_folder(tmp_path):
    arm = load_arm("panda")
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    x0 = arm.frame_position(q0)
    nominal = SurfaceConstraint(arm, Sphere(x0 - [0.0, 0.0, 0.3], 0.3))
    world = World(surface={"offset": 0.002}, actuators={"torque_limit": 50.0})
    folder = tmp_path / "run"
    true = realise(world, nominal, folder, q=q0)
    sphere = true.constraint.surfaces[0]
    assert np.linalg.norm(x0 - sphere.center) - 0.3 == pytest.approx(-0.002, abs=1e-12)
    assert (folder / PLANT_URDF).is_file() and true.urdf_path == folder / PLANT_URDF
    again = robots.load(folder / PLANT_URDF, ee_frame=arm.ee_frame, locked_joints=arm.locked_joints)
    np.testing.assert_array_equal(again.mass_matrix(q0), true.robot.mass_matrix(q0))
    assert pin.Model is type(again.model) and true.torque_limit.tolist() == [50.0] * 7
    with pytest.raises(WorldError, match=r"^world\.surface\.offset: .*pass q"):
        realise(world, nominal)
