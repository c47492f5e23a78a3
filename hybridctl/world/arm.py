r"""The true arm: a perturbed copy of the nominal URDF, written with yourdfpy (``plant.urdf``).

Link i of the world (:mod:`hybridctl.world.spec`) is the body Pinocchio builds for joint i of the
loaded :class:`~robots.Robot`: the joint's child link and every link fixed to it (through fixed
joints, or joints locked at loading, taken at their neutral value). For each URDF link ℓ of
body i, with T_ℓ = (R_ℓ, p_ℓ) its pose in the joint's frame:

- mass m_ℓ → s_i m_ℓ (``mass_scale``), so that the body's mass is s_i times the nominal one;
- centre of mass c_ℓ → c_ℓ + R_ℓᵀ Δc_i (``com_shift`` Δc_i, in the joint's frame), so that the
  body's centre of mass moves by Δc_i;
- rotational inertia about the centre of mass I_ℓ → k_i I_ℓ (``inertia_scale``), in its frame.

Joint i's origin translation t_i (from its parent link's frame) → t_i (1 + δ_i/‖t_i‖)
(``length_offset`` δ_i): the distance from the parent link's frame to the joint grows by δ_i,
its direction kept. Joint friction goes into ``<dynamics damping="b_i" friction="f_c,i"/>``.
Mesh file names are made absolute where they resolve (``package://`` URIs, relative paths), so
that the copy loads from any folder. Links before the first joint and links of no moved body are
left as they are. A world's tool (``[world.tool]``) becomes the link ``hybridctl_tool``, fixed to
the constrained frame's link, with the tool's mass at its centre of mass and the inertia of a
solid sphere of :data:`~hybridctl.hardware.sensors.TOOL_RADIUS`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridctl.hardware.sensors import TOOL_RADIUS
from hybridctl.plant.friction import JointFriction
from hybridctl.world.exceptions import WorldError
from hybridctl.world.spec import DrawnWorld, ToolSpec
from robots import Robot
from robots.urdf import resolve_mesh

__all__ = ["TOOL_LINK", "ArmBodies", "PerturbedArm", "arm_bodies", "perturbed_urdf"]

TOOL_LINK = "hybridctl_tool"
"""The name of the tool's link in ``plant.urdf``."""

_ZERO_LENGTH = 1e-12
"""‖t‖ [m] below which a joint origin has no translation (no length to change)."""


@dataclass(frozen=True)
class ArmBodies:
    """Which URDF links make each body of the loaded arm, and where they sit in it."""

    body_of_link: dict[str, int]
    """URDF link name → index of its body (the velocity index of its joint); links of no body
    (before the first joint) are absent."""
    pose_in_body: dict[str, np.ndarray]
    """URDF link name → its pose (4, 4) in the frame of its body's joint."""
    origin_lengths: np.ndarray
    """‖t_i‖ of each joint's origin translation (nv,) [m]."""


@dataclass(frozen=True)
class PerturbedArm:
    """The true arm's URDF and what was applied."""

    urdf_text: str
    """The perturbed URDF (``plant.urdf``)."""
    drawn: DrawnWorld
    """The values applied: the world's draws, with the length offsets of joints whose origin
    has no translation set to 0 (they have no length to change)."""
    friction: JointFriction | None
    """The joint friction written into the URDF and to be simulated: the world's where it gives
    one, else the nominal friction given (None when neither)."""


def _load(path: str) -> Any:
    import yourdfpy  # imported here: loading it costs ~0.2 s, which only realising needs

    return yourdfpy.URDF.load(
        path,
        build_scene_graph=False,
        build_collision_scene_graph=False,
        load_meshes=False,
        load_collision_meshes=False,
    )


def _moving_joints(robot: Robot) -> dict[str, int]:
    """Joint name → velocity index, for the joints of the loaded arm."""
    return {name: int(robot.model.joints[robot.model.getJointId(name)].idx_v)
            for name in robot.joint_names}  # fmt: skip


def arm_bodies(robot: Robot, urdf: Any | None = None) -> ArmBodies:
    """The bodies of ``robot`` in terms of its URDF's links (module docstring).

    Args:
        robot: an arm loaded from a URDF (:func:`robots.load`).
        urdf: its URDF already read by yourdfpy; read from :attr:`robots.Robot.source` if None.
    """
    urdf = _load(robot.source) if urdf is None else urdf
    moving = _moving_joints(robot)
    joint_of_child = {joint.child: joint for joint in urdf.robot.joints}
    body_of_link: dict[str, int] = {}
    pose_in_body: dict[str, np.ndarray] = {}
    for link in urdf.robot.links:
        pose = np.eye(4)
        current = link.name
        while current in joint_of_child:
            joint = joint_of_child[current]
            if joint.name in moving:
                body_of_link[link.name] = moving[joint.name]
                pose_in_body[link.name] = pose
                break
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
            pose = origin @ pose  # a fixed or locked joint (at its neutral value: no motion)
            current = joint.parent
    lengths = np.zeros(robot.nv)
    for joint in urdf.robot.joints:
        if joint.name in moving and joint.origin is not None:
            lengths[moving[joint.name]] = float(np.linalg.norm(np.asarray(joint.origin)[:3, 3]))
    return ArmBodies(body_of_link, pose_in_body, lengths)


def _package_dirs(urdf_path: Path) -> list[str]:
    """Where the loader looks for ``package://`` meshes (:func:`robots.load`)."""
    folders = [str(p) for p in urdf_path.resolve().parents[:5]]
    return folders + [p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]


def _absolute_meshes(urdf: Any, urdf_path: Path) -> None:
    package_dirs = _package_dirs(urdf_path)
    for link in urdf.robot.links:
        for element in [*link.visuals, *link.collisions]:
            mesh = None if element.geometry is None else element.geometry.mesh
            if mesh is None or not mesh.filename:
                continue
            found = resolve_mesh(mesh.filename, urdf_path.resolve(), package_dirs)
            if found is not None:
                mesh.filename = str(found.resolve())


def _applied_lengths(
    drawn: DrawnWorld, lengths: np.ndarray, robot: Robot, explicit: bool
) -> np.ndarray:
    applied = drawn.length_offset.copy()
    zero = lengths < _ZERO_LENGTH
    if explicit and (applied[zero] != 0.0).any():
        i = int(np.flatnonzero(zero & (applied != 0.0))[0])
        raise WorldError(
            "world.arm.length_offset",
            f"joint '{robot.velocity_joint_names[i]}' has an origin without translation, so no "
            f"length to change, but its offset is {applied[i]:g} m",
            "give 0 for it",
        )
    applied[zero] = 0.0
    for i in np.flatnonzero(applied < -lengths).tolist():
        raise WorldError(
            "world.arm.length_offset",
            f"joint '{robot.velocity_joint_names[i]}' is {lengths[i]:.6g} m from its parent "
            f"link; an offset of {applied[i]:g} m would turn it around",
            f"give an offset > {-lengths[i]:.6g} m",
        )
    return applied


def _friction(drawn: DrawnWorld, nominal: JointFriction | None, nv: int) -> JointFriction | None:
    """The world's joint friction: its viscous and Coulomb values (the nominal ones where it
    gives none) times its friction factors; the nominal friction itself where it changes
    nothing."""
    scale = drawn.friction_scale
    if drawn.viscous is None and drawn.coulomb is None and np.all(scale == 1.0):
        return nominal
    base = (nominal or JointFriction()).parameters(nv)
    smoothing = 0.01 if nominal is None else nominal.smoothing_velocity
    return JointFriction(
        scale * (base.viscous if drawn.viscous is None else drawn.viscous),
        scale * (base.coulomb if drawn.coulomb is None else drawn.coulomb),
        smoothing,
    )


def _mount_tool(urdf: Any, frame: str, tool: ToolSpec) -> None:
    """Fix the tool's link to the link of ``frame`` (a URDF link, or the child link of a URDF
    joint, whose frames coincide)."""
    from yourdfpy import Inertial, Joint, Link

    links = {link.name for link in urdf.robot.links}
    child_of_joint = {joint.name: joint.child for joint in urdf.robot.joints}
    parent = frame if frame in links else child_of_joint.get(frame)
    if parent is None:
        raise WorldError(
            "world.tool",
            f"the constrained frame {frame!r} is neither a link nor a joint of the URDF, so the "
            "tool has nothing to be fixed to",
            "a scenario whose frame is a URDF link (its end effector)",
        )
    origin = np.eye(4)
    origin[:3, 3] = tool.com
    inertia = 0.4 * tool.mass * TOOL_RADIUS**2 * np.eye(3)
    urdf.robot.links.append(Link(TOOL_LINK, Inertial(origin, tool.mass, inertia)))
    urdf.robot.joints.append(Joint(f"{TOOL_LINK}_mount", "fixed", parent, TOOL_LINK, np.eye(4)))


def perturbed_urdf(
    robot: Robot,
    drawn: DrawnWorld,
    *,
    nominal_friction: JointFriction | None = None,
    explicit_lengths: bool = False,
    tool: ToolSpec | None = None,
    frame: str | None = None,
) -> PerturbedArm:
    """The nominal arm's URDF with the world's arm values applied (module docstring).

    Args:
        robot: the nominal arm, loaded from a URDF (its :attr:`~robots.Robot.source`).
        drawn: the world's values for this arm (:meth:`~hybridctl.world.World.draw`).
        nominal_friction: the scenario's joint friction, kept where the world gives none.
        explicit_lengths: whether the length offsets were given joint by joint (a non-zero one
            for a joint without translation is then refused rather than dropped).
        tool: the world's tool, fixed to ``frame``'s link where its mass is > 0.
        frame: the constrained frame (needed with a tool).

    Raises:
        WorldError: a non-zero length offset given for a joint whose origin has no translation,
            an offset that would make a length negative, or a tool on a frame that is no link.
    """
    from yourdfpy import Dynamics

    source = Path(robot.source)
    urdf = _load(str(source))
    bodies = arm_bodies(robot, urdf)
    applied = _applied_lengths(drawn, bodies.origin_lengths, robot, explicit_lengths)
    for link in urdf.robot.links:
        body = bodies.body_of_link.get(link.name)
        inertial = link.inertial
        if body is None or inertial is None:
            continue
        if inertial.mass is not None:
            inertial.mass = float(inertial.mass) * float(drawn.mass_scale[body])
        if inertial.inertia is not None:
            inertial.inertia = np.asarray(inertial.inertia, float) * drawn.inertia_scale[body]
        shift = drawn.com_shift[body]
        if shift.any():
            origin = np.eye(4) if inertial.origin is None else np.array(inertial.origin, float)
            origin[:3, 3] += bodies.pose_in_body[link.name][:3, :3].T @ shift
            inertial.origin = origin
    friction = _friction(drawn, nominal_friction, robot.nv)
    moving = _moving_joints(robot)
    parameters = None if friction is None else friction.parameters(robot.nv)
    for joint in urdf.robot.joints:
        if joint.name not in moving:
            continue
        i = moving[joint.name]
        if applied[i] != 0.0:
            origin = np.array(joint.origin, dtype=float)
            origin[:3, 3] *= 1.0 + applied[i] / bodies.origin_lengths[i]
            joint.origin = origin
        if parameters is not None and friction is not nominal_friction:
            joint.dynamics = Dynamics(
                damping=float(parameters.viscous[i]), friction=float(parameters.coulomb[i])
            )
    if tool is not None and tool.mass > 0.0:
        _mount_tool(urdf, frame or robot.ee_frame, tool)
    _absolute_meshes(urdf, source)
    text = urdf.write_xml_string()
    return PerturbedArm(
        text.decode() if isinstance(text, bytes) else str(text),
        drawn._replace(length_offset=applied),
        friction,
    )
