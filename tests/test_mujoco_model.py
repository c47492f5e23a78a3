"""The MuJoCo model of an arm against Pinocchio: M, C v + G, the tool point, surfaces, contact."""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip(
    "mujoco", reason="mujoco is not installed (pip install 'hybridctl[mujoco]')"
)

from conftest import ARMS, load_arm  # noqa: E402

import robots  # noqa: E402
from constraints import Cylinder, ImplicitSurface, Plane, Sphere, SurfaceConstraint  # noqa: E402
from hybridctl.plant.friction import JointFriction  # noqa: E402
from hybridctl.plant.mujoco_model import (  # noqa: E402
    TOOL_GEOM,
    ContactParameters,
    MjcfOptions,
    MujocoModelError,
    UnsupportedSurface,
    build_mjcf,
    compile_mjcf,
    contact_geoms,
    mass_matrix,
    state_map,
    surface_geom_name,
    tool_contact_force,
)
from robots import HybridControlError  # noqa: E402

# The arms of the scenarios, and the Kinova (continuous joints) when example-robot-data has it.
MODEL_ARMS = [*ARMS, "kinova"]
SCENARIO_FRAMES = {
    "paper_2link": "tip",
    "ur5": "tool0",
    "panda": "panda_hand_tcp",
    "z1": "gripperStator",
}
OFFSET = np.array([0.01, -0.02, 0.03])  # m


def arm_or_skip(name: str) -> robots.Robot:
    try:
        return load_arm(name)
    except robots.RobotModelNotFound:
        pytest.skip(f"{name} is not available in this installation of example-robot-data")


def compiled(arm, surfaces=(), **kwargs):
    model = compile_mjcf(build_mjcf(arm, surfaces, dt=1e-4, **kwargs))
    return model, mujoco.MjData(model), state_map(arm, model)


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("name", MODEL_ARMS)
def test_mass_matrix_and_bias_match_pinocchio(name, rng):
    arm = arm_or_skip(name)
    model, data, mapping = compiled(arm)
    assert (model.nv, model.nu) == (arm.nv, arm.nv)
    order = mapping.qvel_index  # Pinocchio's velocity index i is MuJoCo's dof order[i]
    assert np.array_equal(mapping.v_index, np.arange(arm.nv))
    for _ in range(20):
        q, v = arm.random_configuration(rng), rng.normal(size=arm.nv)
        data.qpos[:], data.qvel[:] = mapping.to_mujoco(q, v)
        mujoco.mj_forward(model, data)
        M = mass_matrix(model, data)[np.ix_(order, order)]
        assert relative(M, arm.mass_matrix(q)) < 1e-8
        assert relative(data.qfrc_bias[order], arm.bias_forces(q, v)) < 1e-8


@pytest.mark.parametrize("name", MODEL_ARMS)
def test_actuators_apply_tau_in_pinocchio_order(name, rng):
    arm = arm_or_skip(name)
    model, data, mapping = compiled(arm)
    q, v = arm.random_configuration(rng), rng.normal(size=arm.nv)
    tau = rng.normal(size=arm.nv)
    data.qpos[:], data.qvel[:] = mapping.to_mujoco(q, v)
    data.ctrl[:] = tau
    mujoco.mj_forward(model, data)
    order = mapping.qvel_index
    assert np.allclose(data.qfrc_actuator[order], tau, rtol=0, atol=1e-12)
    a = np.linalg.solve(arm.mass_matrix(q), tau - arm.bias_forces(q, v))
    assert relative(data.qacc[order], a) < 1e-8


@pytest.mark.parametrize("name", MODEL_ARMS)
def test_state_conversion_round_trips(name, rng):
    arm = arm_or_skip(name)
    model, _, mapping = compiled(arm)
    q, v = arm.random_configuration(rng), rng.normal(size=arm.nv)
    qpos, qvel = mapping.to_mujoco(q, v)
    assert qpos.shape == (model.nq,) and qvel.shape == (model.nv,)
    q_back, v_back = mapping.from_mujoco(qpos, qvel)
    assert np.allclose(q_back, q, atol=1e-14) and np.array_equal(v_back, v)


def test_continuous_joints_are_unlimited_hinges():
    arm = arm_or_skip("kinova")
    model, _, mapping = compiled(arm)
    assert arm.nq > arm.nv and mapping.continuous.sum() == arm.nq - arm.nv
    for name, continuous in zip(mapping.joint_names, mapping.continuous, strict=True):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        assert bool(model.jnt_limited[j]) != bool(continuous)
    q = arm.neutral()
    i = int(mapping.q_index[np.flatnonzero(mapping.continuous)[0]])
    q[i : i + 2] = np.cos(3.0), np.sin(3.0)
    qpos, _ = mapping.to_mujoco(q, np.zeros(arm.nv))
    assert qpos[mapping.qpos_index[np.flatnonzero(mapping.continuous)[0]]] == pytest.approx(3.0)


def test_model_is_the_urdfs_without_damping_limits_or_collisions():
    arm = load_arm("panda")  # its URDF has damping 0.003 and effort limits
    model, _, mapping = compiled(arm)
    assert not model.dof_damping.any() and not model.dof_frictionloss.any()
    assert not model.dof_armature.any()
    assert not model.actuator_ctrllimited.any() and not model.jnt_actfrclimited.any()
    assert np.array_equal(model.actuator_gear[:, 0], np.ones(arm.nv))
    assert model.neq == 0  # the fingers' mimic coupling is dropped, as in Pinocchio
    assert model.npair == 0 and not model.geom_contype.any() and not model.geom_conaffinity.any()
    assert np.allclose(model.opt.gravity, arm.gravity, rtol=0, atol=0)
    assert model.opt.timestep == 1e-4
    lower = arm.model.lowerPositionLimit[mapping.q_index]
    assert np.array_equal(model.jnt_range[mapping.qpos_index, 0], lower)


def test_joint_friction_maps_to_damping_and_frictionloss():
    arm = load_arm("ur5")
    friction = JointFriction(viscous=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], coulomb=0.25)
    model, _, mapping = compiled(arm, friction=friction)
    assert np.array_equal(model.dof_damping[mapping.qvel_index], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert np.array_equal(model.dof_frictionloss, np.full(6, 0.25))


@pytest.mark.parametrize("name", MODEL_ARMS)
def test_tool_sphere_is_at_the_constrained_point(name, rng):
    arm = arm_or_skip(name)
    frames = [SCENARIO_FRAMES.get(name, arm.ee_frame), arm.joint_names[-1]]
    for frame in frames:
        model, data, mapping = compiled(
            arm, frame=frame, offset=OFFSET, options=MjcfOptions(tool_radius=0.01)
        )
        tool = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TOOL_GEOM)
        assert model.geom_size[tool, 0] == 0.01
        for _ in range(20):
            q = arm.random_configuration(rng)
            data.qpos[:], _ = mapping.to_mujoco(q, np.zeros(arm.nv))
            mujoco.mj_kinematics(model, data)
            expected = arm.frame_position(q, frame, OFFSET)
            assert np.linalg.norm(data.geom_xpos[tool] - expected) < 1e-9


def _true_distance(surface, x: np.ndarray) -> float:
    if isinstance(surface, Plane):
        return surface.value(x)
    if isinstance(surface, Sphere):
        return float(np.linalg.norm(x - surface.center)) - surface.radius
    d = x - surface.point
    return float(np.linalg.norm(d - (d @ surface.axis) * surface.axis)) - surface.radius


def _assert_geom_distances(model, data, mapping, constraint, surfaces, q0, spread, offset, rng):
    """At 20 configurations q0 + spread N(0, 1) [rad], each surface geom's distance to the tool
    geom is the constrained point's true distance to the surface less ``offset`` [m]."""
    nv = constraint.robot.nv
    geoms = contact_geoms(model)
    for _ in range(20):
        q = q0 + spread * rng.normal(size=nv)
        data.qpos[:], _ = mapping.to_mujoco(q, np.zeros(nv))
        mujoco.mj_kinematics(model, data)
        x = constraint.point(q)
        for surface, geom in zip(surfaces, geoms.surfaces, strict=True):
            distance = mujoco.mj_geomDistance(model, data, geom, geoms.tool, 1.0, None)
            assert distance == pytest.approx(_true_distance(surface, x) - offset, abs=1e-6)


def test_surfaces_are_where_the_constraint_says(rng):
    arm = load_arm("ur5")
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    x0 = arm.frame_position(q0, "tool0")
    surfaces = [
        Plane(x0 - [0, 0, 0.02], [0.2, 0.3, 1.0]),
        Sphere(x0 - [0.0, 0.0, 0.31], 0.3),
        Cylinder(x0 - [0.0, 0.0, 0.07], [0.0, 1.0, 0.0], 0.05),
    ]
    radius = 0.005
    constraint = SurfaceConstraint(arm, surfaces, "tool0")
    model, data, mapping = compiled(
        arm, surfaces, frame="tool0", options=MjcfOptions(tool_radius=radius)
    )
    geoms = contact_geoms(model)
    assert model.npair == 3 and len(geoms.surfaces) == 3
    mujoco.mj_kinematics(model, data)
    plane = geoms.surfaces[0]
    assert surfaces[0].value(data.geom_xpos[plane]) == pytest.approx(0.0, abs=1e-15)
    assert np.allclose(data.geom_xmat[plane].reshape(3, 3)[:, 2], surfaces[0].normal)
    _assert_geom_distances(model, data, mapping, constraint, surfaces, q0, 0.1, radius, rng)


def test_tool_on_the_surface_has_phi_zero_and_touches(rng):
    arm = load_arm("ur5")
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    radius = 0.005
    x0 = arm.frame_position(q0, "tool0")
    plane = Plane(x0, [0.0, 0.0, 1.0])  # φ = 0 at the constrained point
    model, data, mapping = compiled(
        arm, plane, frame="tool0", options=MjcfOptions(tool_radius=radius)
    )
    data.qpos[:], _ = mapping.to_mujoco(q0, np.zeros(arm.nv))
    mujoco.mj_forward(model, data)
    geoms = contact_geoms(model)
    distance = mujoco.mj_geomDistance(model, data, geoms.surfaces[0], geoms.tool, 1.0, None)
    assert distance == pytest.approx(-radius, abs=1e-12)  # the sphere is half sunk
    assert data.ncon == 1 and data.contact[0].dist == pytest.approx(-radius, abs=1e-12)


def test_implicit_surfaces_are_refused_naming_the_supported_ones():
    arm = load_arm("paper_2link")
    blob = ImplicitSurface(lambda x: float(x @ x) - 1.0, name="blob")
    with pytest.raises(UnsupportedSurface, match="Plane, Sphere, Cylinder") as caught:
        build_mjcf(arm, [Plane([0, 0, 0], [1, 0, 0]), blob], dt=1e-4)
    assert isinstance(caught.value, HybridControlError) and caught.value.surface is blob
    with pytest.raises(UnsupportedSurface, match="solid inside"):
        build_mjcf(
            arm, Sphere([0, 0, 0], 1.0), dt=1e-4, options=MjcfOptions(solid_sides=["positive"])
        )


def test_a_plane_solid_on_its_positive_side_faces_the_other_way():
    arm = load_arm("paper_2link")
    wall = Plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    model, data, _ = compiled(arm, wall, options=MjcfOptions(solid_sides=["positive"]))
    mujoco.mj_kinematics(model, data)
    geom = contact_geoms(model).surfaces[0]
    assert np.allclose(data.geom_xmat[geom].reshape(3, 3)[:, 2], [-1.0, 0.0, 0.0])


def test_contact_parameters_are_validated_stated_and_written():
    contact = ContactParameters(friction=0.5, margin=1e-3)
    assert contact.describe() == {
        "solref": [0.002, 1.0],
        "solimp": [0.99, 0.999, 1e-4],
        "friction": 0.5,
        "margin": 1e-3,
        "cone": "elliptic",
        "impratio": 1.0,
        "surface_friction": 0.0,
        "condim": 3,
    }
    assert ContactParameters().condim == 1
    assert ContactParameters(surface_friction=0.5).condim == 1  # the library's, not MuJoCo's
    for bad in (
        {"solref": (0.0, 1.0)},
        {"solimp": (0.9, 0.5, 1e-3)},
        {"friction": -1.0},
        {"surface_friction": math.nan},
        {"friction": 0.5, "surface_friction": 0.5},  # Coulomb twice
    ):
        with pytest.raises(MujocoModelError):
            ContactParameters(**bad)
    arm = load_arm("paper_2link")
    model, _, _ = compiled(arm, Plane([0, 0, 0], [1, 0, 0]), contact=contact)
    assert model.pair_dim[0] == 3 and model.pair_friction[0, 0] == 0.5
    assert np.allclose(model.pair_solref[0], [0.002, 1.0])
    assert np.allclose(model.pair_solimp[0, :3], [0.99, 0.999, 1e-4])
    assert model.pair_margin[0] == 1e-3
    pair = {model.pair_geom1[0], model.pair_geom2[0]}
    tool = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TOOL_GEOM)
    wall = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, surface_geom_name(0))
    assert pair == {tool, wall}


def test_mjcf_text_compiles_to_the_same_model_twice():
    arm = load_arm("panda")
    xml = build_mjcf(arm, Sphere([0.5, 0, 0.1], 0.3), dt=5e-4, frame="panda_hand_tcp")
    first, second = compile_mjcf(xml), compile_mjcf(xml)
    assert np.array_equal(first.body_inertia, second.body_inertia)
    with pytest.raises(MujocoModelError, match="could not compile"):
        compile_mjcf(xml.replace("<worldbody>", "<worldbody><nonsense/>"))


@pytest.mark.parametrize("surface_kind", ["plane", "cylinder", "sphere"])
def test_static_contact_force_pushes_out_with_the_static_balance(surface_kind):
    """The paper's arm (gravity −9.8 along y) held by constant torques that leave 5 N of its
    weight on a surface under the tip: at rest the surface pushes the tool up with 5 N."""
    arm = load_arm("paper_2link")
    radius = 0.005
    q = np.array([0.5, -1.0])
    x = arm.frame_position(q)
    below = x - [0.0, radius, 0.0]
    surface = {
        "plane": Plane(below, [0.0, 1.0, 0.0]),
        "cylinder": Cylinder(below - [0.0, 0.1, 0.0], [1.0, 0.0, 0.0], 0.1),
        "sphere": Sphere(below - [0.0, 0.2, 0.0], 0.2),
    }[surface_kind]
    weight_on_surface = 5.0  # N
    model, data, mapping = compiled(
        arm,
        surface,
        contact=ContactParameters(friction=1.0),
        friction=JointFriction(viscous=2.0),
        options=MjcfOptions(tool_radius=radius),
    )
    data.qpos[:], data.qvel[:] = mapping.to_mujoco(q, np.zeros(2))
    normal = np.array([0.0, 1.0, 0.0])  # out of the surface, against gravity
    data.ctrl[:] = arm.gravity_torques(q) - arm.frame_jacobian(q).T @ (weight_on_surface * normal)
    for _ in range(5000):  # 0.5 s
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    reading = tool_contact_force(model, data)
    assert reading.contacts == 1
    assert reading.normal == pytest.approx(weight_on_surface, rel=0.02)
    assert reading.per_surface == pytest.approx([reading.normal])
    assert reading.force @ normal == pytest.approx(weight_on_surface, rel=0.02)
    assert np.linalg.norm(reading.force - weight_on_surface * normal) < 0.02 * weight_on_surface


def test_no_contact_reads_zero():
    arm = load_arm("paper_2link")
    model, data, _ = compiled(arm, Plane([0.0, -3.0, 0.0], [0.0, 1.0, 0.0]))
    mujoco.mj_forward(model, data)
    reading = tool_contact_force(model, data)
    assert reading.contacts == 0 and reading.normal == 0.0 and not reading.force.any()


def test_errors_name_what_is_wrong():
    arm = load_arm("paper_2link")
    with pytest.raises(MujocoModelError, match="dt"):
        build_mjcf(arm, dt=0.0)
    with pytest.raises(MujocoModelError, match="solid sides"):
        build_mjcf(arm, Plane([0, 0, 0], [1, 0, 0]), dt=1e-4, options=MjcfOptions(solid_sides=[]))
    with pytest.raises(robots.FrameNotFound):
        build_mjcf(arm, dt=1e-4, frame="nowhere")
    for options, message in [
        ({"tool_radius": 0.0}, "tool_radius must be > 0"),
        ({"cylinder_half_length": math.inf}, "cylinder_half_length must be > 0"),
        ({"integrator": "Verlet"}, "unknown MuJoCo integrator 'Verlet'"),
        ({"inertia_floor": 1e-16}, "inertia_floor must be ≥ 1e-15"),
        ({"solid_sides": ["inside"]}, "a solid side is 'negative'"),
    ]:
        with pytest.raises(MujocoModelError, match=message):
            MjcfOptions(**options)
    _, _, mapping = compiled(arm)
    with pytest.raises(MujocoModelError, match="shapes"):
        mapping.to_mujoco(np.zeros(3), np.zeros(2))


def test_contact_at_centre_touches_when_the_constrained_point_is_on_phi_zero(rng):
    """With ``contact_at_centre`` the geoms are moved by the tool radius into their solid side:
    the tool sphere's distance to each surface is its centre's φ (to first order off it)."""
    arm = load_arm("ur5")
    q0 = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    x0 = arm.frame_position(q0, "tool0")
    surfaces = [
        Plane(x0, [0.2, 0.3, 1.0]),
        Sphere(x0 - [0.0, 0.0, 0.3], 0.3),
        Cylinder(x0 - [0.0, 0.0, 0.05], [0.0, 1.0, 0.0], 0.05),
    ]
    radius = 0.01
    constraint = SurfaceConstraint(arm, surfaces, "tool0")
    model, data, mapping = compiled(
        arm,
        surfaces,
        frame="tool0",
        options=MjcfOptions(tool_radius=radius, contact_at_centre=True),
    )
    geoms = contact_geoms(model)
    _assert_geom_distances(model, data, mapping, constraint, surfaces, q0, 0.05, 0.0, rng)
    data.qpos[:], _ = mapping.to_mujoco(q0, np.zeros(arm.nv))
    mujoco.mj_kinematics(model, data)
    plane = geoms.surfaces[0]
    assert mujoco.mj_geomDistance(model, data, plane, geoms.tool, 1.0, None) == pytest.approx(
        0.0, abs=1e-12
    )
    with pytest.raises(UnsupportedSurface, match="smaller tool_radius"):
        build_mjcf(
            arm,
            Sphere(x0, 0.01),
            dt=1e-4,
            options=MjcfOptions(tool_radius=0.01, contact_at_centre=True),
        )


def test_surface_normals_are_each_surfaces_push_on_the_tool():
    """Two walls of the paper's arm's tip (solid below y and beyond x): the normal parts of
    their forces on the tool are along each surface's outward normal and add up to the total."""
    arm = load_arm("paper_2link")
    q = np.array([0.5, -1.0])
    x = arm.frame_position(q)
    radius = 0.005
    floor = Plane(x - [0.0, radius - 1e-4, 0.0], [0.0, 1.0, 0.0])  # 0.1 mm deep
    wall = Plane(x + np.array([radius - 1e-4, 0.0, 0.0]), [-1.0, 0.0, 0.0])
    model, data, mapping = compiled(arm, [floor, wall], options=MjcfOptions(tool_radius=radius))
    data.qpos[:], _ = mapping.to_mujoco(q, np.zeros(2))
    mujoco.mj_forward(model, data)
    reading = tool_contact_force(model, data)
    assert reading.contacts == 2 and (reading.per_surface > 0).all()
    normals = reading.surface_normals
    assert np.allclose(normals[0], [0.0, reading.per_surface[0], 0.0], atol=1e-12)
    assert np.allclose(normals[1], [-reading.per_surface[1], 0.0, 0.0], atol=1e-12)
    assert np.allclose(normals.sum(axis=0), reading.force, atol=1e-9)
