r"""A MuJoCo model of a constrained arm: the MJCF of an independent plant.

:func:`build_mjcf` turns a :class:`~robots.Robot`, its constrained point and the surfaces into
MJCF text. The arm comes from MuJoCo's own URDF import (``mujoco.MjSpec.from_string``) of the
robot's URDF file (:attr:`robots.Robot.source`), not from Pinocchio's model, so that the two
engines only share the file:

- visual and collision geometry, transmissions and Gazebo tags are stripped before the import;
  the inertias are the URDF's ``<inertial>`` elements, never the geoms'
  (``inertiafromgeom="false"``, ``balanceinertia="false"``, ``boundmass = boundinertia = 0``);
  static links are not fused (``fusestatic="false"``), so every URDF link is a MuJoCo body;
- one exception: MuJoCo refuses a moving body whose principal inertia is below 1e-15 kg·m²
  (the paper's arm has point masses), so an inertia tensor with a principal moment below
  ``inertia_floor`` (1e-12 kg·m² by default) is raised by ``inertia_floor · I``; the change of
  M is at most ``inertia_floor`` per entry, and the tests check M against Pinocchio's to 1e-8;
- the base is fixed; revolute joints become limited hinges, continuous joints unlimited hinges,
  prismatic joints slides; the robot's locked joints are removed (their bodies are welded at
  the joint's zero, Pinocchio's neutral); URDF ``<dynamics>`` damping and friction and
  ``<mimic>`` couplings are dropped, as the robot's Pinocchio model has neither;
- joint damping and ``frictionloss`` are zero unless a
  :class:`~hybridctl.plant.friction.JointFriction` is given (see :func:`build_mjcf`);
- one ``motor`` actuator per joint, gear 1, no control or force limits (a world's torque limits
  clamp the command before it reaches any plant, :class:`~hybridctl.hardware.actuators.Actuators`),
  in the order of
  Pinocchio's v: ``data.ctrl[:] = tau`` applies τ [N·m or N]. Actuators rather than
  ``qfrc_applied``: the torque is then part of the model file (``plant.xml`` runs in MuJoCo's
  own viewer with the same inputs), it is reported separately as ``qfrc_actuator``, and
  ``qfrc_applied`` stays free for disturbances;
- gravity is the robot's, the time step the simulation's.

The MJCF is written by this module, every number in full precision (``repr`` of the double;
``MjSpec.to_xml`` prints 6 significant digits, which would change M by about 1e-6): the bodies,
joint axes and ranges of the compiled import, and the inertials read from the URDF and put on
principal axes with numpy (MuJoCo 3.3 diagonalises a full tensor with relative errors up to
1e-7).

The model-building choices are one record, :class:`MjcfOptions` (``tool_radius``,
``solid_sides``, ``cylinder_half_length``, ``integrator``, ``inertia_floor``,
``contact_at_centre``). The tool is a sphere of radius ``tool_radius`` centred on the
constrained point, a geom of the body that carries the frame's parent joint. Each surface is a
geom of the world body: ``Plane`` a plane, ``Sphere`` a sphere, ``Cylinder`` a finite cylinder
of half-length ``cylinder_half_length``; :class:`~constraints.surfaces.ImplicitSurface` and
other surfaces are refused with :class:`UnsupportedSurface`. The solid side of a surface is
φ < 0 by default (a table under its upward normal, a ball or a pipe touched from outside); a
plane may be solid on φ > 0 instead. With ``contact_at_centre`` the geoms are moved by the tool
radius into their solid side, so that the sphere touches exactly when its centre is on φ = 0 (the
plant's choice: MuJoCo's contact is then the constraint Φ = 0). Collisions happen only in
explicit ``<contact><pair>`` elements between the tool and each surface (every geom has
``contype = conaffinity = 0``), so the links never collide.
MuJoCo's contacts are unilateral: a reference force that changes sign (the paper's
λ_d = 10 sin t on its wall) needs a bilateral constraint instead (an equality, as in
``benchmarks/mujoco_peer.py``).

Names in the MJCF: the tool geom is :data:`TOOL_GEOM`, surface i is ``surface_geom_name(i)``,
actuators are named after their joints.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import mujoco
import numpy as np

from constraints.surfaces import Cylinder, Plane, Sphere, Surface
from hybridctl.plant.base import UnsupportedConstraintRows, refuse_torque_rows
from robots import HybridControlError, Robot

if TYPE_CHECKING:
    from hybridctl.plant.friction import JointFriction

__all__ = [
    "MATCHED_IMPEDANCE",
    "SLIP_VELOCITY",
    "TOOL_GEOM",
    "ContactGeoms",
    "ContactParameters",
    "MjcfOptions",
    "MujocoModelError",
    "StateMap",
    "ToolContactForce",
    "UnsupportedOrientation",
    "UnsupportedSurface",
    "build_mjcf",
    "compile_mjcf",
    "contact_geoms",
    "geom_shape",
    "mass_matrix",
    "matched_contact",
    "refuse_orientation_rows",
    "state_map",
    "surface_geom_name",
    "tool_contact_force",
]

TOOL_GEOM = "hybridctl_tool"
"""Name of the tool sphere's geom in the MJCF."""

SUPPORTED_SURFACES = ("Plane", "Sphere", "Cylinder")
"""Surface classes that have a MuJoCo geom."""

_MJ_MINVAL = 1e-15


class MujocoModelError(HybridControlError):
    """The MuJoCo model of an arm could not be built or does not match the robot."""


class UnsupportedSurface(MujocoModelError, TypeError):
    """A surface has no MuJoCo geometry (an implicit surface), or not on the side asked for."""

    def __init__(self, surface: Surface, reason: str = "") -> None:
        self.surface = surface
        detail = reason or (
            f"{type(surface).__name__} has no MuJoCo geometry; supported surfaces: "
            f"{', '.join(SUPPORTED_SURFACES)} (an ImplicitSurface would need a mesh or an SDF)"
        )
        super().__init__(detail)


class UnsupportedOrientation(MujocoModelError, UnsupportedConstraintRows):
    """Rows of a constraint that MuJoCo's model of the tool cannot hold: an orientation's
    (:func:`refuse_orientation_rows`)."""


def refuse_orientation_rows(constraint: Any) -> None:
    """Refuse a constraint with an orientation's rows (torques about the tool's axes: a pad
    held flat), naming them.

    The MJCF's tool is a sphere (:data:`TOOL_GEOM`) touching the surfaces' geoms at one point:
    its contact has no torque but torsional and rolling *friction* (condim 4 and 6), which
    resists a turn with a dry-friction torque bounded by μ_t F_n, not a stiffness towards an
    axis. A flat pad would be a box or a cylinder geom whose contact with a plane MuJoCo
    resolves into several points; mapping their forces onto the orientation rows' torques
    (and the λ the log and the laws read) is not written.

    Raises:
        UnsupportedOrientation: the constraint has rows whose λ is a torque.
    """
    refuse_torque_rows(
        constraint,
        "MujocoPlant",
        lambda kinds: (
            f"they are {', '.join(kinds)} rows (torques about the tool's axes), and the MuJoCo "
            "tool is a sphere in point contact, whose torsional and rolling friction bound a "
            "turn but hold no axis; use the rigid plant, or the compliant plant with pad_radius "
            "for a pad's rocking"
        ),
        UnsupportedOrientation,
    )


def surface_geom_name(index: int) -> str:
    """Name of the geom of surface ``index`` in the MJCF."""
    return f"hybridctl_surface_{index}"


# ------------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class ContactParameters:
    """Contact between the tool sphere and the surfaces, as MuJoCo's soft-constraint model.

    Attributes:
        solref: (timeconst [s], dampratio): the constraint's reference dynamics. 2 ms and
            critical damping by default, stiff; MuJoCo raises timeconst to 2 dt if it is smaller.
            Negative, (−k, −b): MuJoCo's direct stiffness and damping (:func:`matched_contact`
            sizes them to a spring-damper of given k and c).
        solimp: (d_min, d_max, width [m]) of the impedance, optionally (…, midpoint, power);
            (0.99, 0.999, 1e-4) by default: the constraint is 99 % to 99.9 % "hard" within
            0.1 mm of penetration.
        friction: Coulomb coefficient μ of sliding friction; 0 (frictionless) by default, as
            the rigid plant's constraint, which has no tangential force. μ > 0 uses condim 3.
        margin: distance [m] at which contacts become active; 0 by default.
        cone: ``"elliptic"`` (the default, the exact Coulomb cone) or ``"pyramidal"``.
        impratio: MuJoCo's ratio of the friction rows' impedance to the normal row's (1, its
            default).
        surface_friction: Coulomb's μ of the tool on the surfaces applied by the library at the
            tool point between ``mj_step``s (:meth:`~hybridctl.plant.mujoco.MujocoPlant.
            surface_friction`), with MuJoCo's contact frictionless (``friction`` 0): what
            :func:`matched_contact` uses; 0 by default.
    """

    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, ...] = (0.99, 0.999, 1e-4)
    friction: float = 0.0
    margin: float = 0.0
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    impratio: float = 1.0
    surface_friction: float = 0.0

    def __post_init__(self) -> None:
        solref = tuple(float(x) for x in self.solref)
        solimp = tuple(float(x) for x in self.solimp)
        object.__setattr__(self, "solref", solref)
        object.__setattr__(self, "solimp", solimp)
        direct = len(solref) == 2 and solref[0] < 0 and solref[1] <= 0
        if (
            len(solref) != 2
            or not all(math.isfinite(x) for x in solref)
            or not (solref[0] > 0 or direct)
        ):
            raise MujocoModelError(
                "solref must be (timeconst > 0 [s], dampratio) or (−stiffness < 0, −damping ≤ 0); "
                f"got {self.solref!r}"
            )
        if len(solimp) not in (3, 5) or not all(math.isfinite(x) for x in solimp):
            raise MujocoModelError(
                "solimp must be 3 or 5 finite numbers (d_min, d_max, width[, midpoint, power]); "
                f"got {self.solimp!r}"
            )
        if not (0.0 < solimp[0] <= solimp[1] < 1.0) or solimp[2] <= 0.0:
            raise MujocoModelError(
                f"solimp needs 0 < d_min ≤ d_max < 1 and width > 0 [m]; got {self.solimp!r}"
            )
        if not (math.isfinite(self.friction) and self.friction >= 0.0):
            raise MujocoModelError(f"friction μ must be finite and ≥ 0; got {self.friction!r}")
        if not (math.isfinite(self.surface_friction) and self.surface_friction >= 0.0):
            raise MujocoModelError(
                f"surface_friction μ must be finite and ≥ 0; got {self.surface_friction!r}"
            )
        if self.friction > 0.0 and self.surface_friction > 0.0:
            raise MujocoModelError(
                f"friction = {self.friction!r} (MuJoCo's) and surface_friction = "
                f"{self.surface_friction!r} (the library's) would apply Coulomb friction twice; "
                "give one of them"
            )
        if not (math.isfinite(self.margin) and self.margin >= 0.0):
            raise MujocoModelError(f"margin must be finite and ≥ 0 [m]; got {self.margin!r}")
        if self.cone not in ("elliptic", "pyramidal"):
            raise MujocoModelError(f"cone must be 'elliptic' or 'pyramidal'; got {self.cone!r}")
        if not (math.isfinite(self.impratio) and self.impratio > 0.0):
            raise MujocoModelError(f"impratio must be finite and > 0; got {self.impratio!r}")

    @property
    def condim(self) -> int:
        """MuJoCo's contact dimension: 1 (normal only) when μ = 0, 3 (sliding friction) else."""
        return 1 if self.friction == 0.0 else 3

    def describe(self) -> dict[str, Any]:
        """The parameters (JSON-serialisable), with the condim they imply."""
        return {
            "solref": list(self.solref),
            "solimp": list(self.solimp),
            "friction": self.friction,
            "margin": self.margin,
            "cone": self.cone,
            "impratio": self.impratio,
            "surface_friction": self.surface_friction,
            "condim": self.condim,
        }


@dataclass(frozen=True)
class MjcfOptions:
    """How :func:`build_mjcf` builds the model beyond the arm and its surfaces.

    Attributes:
        tool_radius: radius of the tool sphere [m].
        solid_sides: per surface, ``"negative"`` (the solid is φ < 0) or ``"positive"``
            (planes only); None: every surface solid on φ < 0.
        cylinder_half_length: half-length of a cylinder's geom along its axis [m].
        integrator: MuJoCo's integrator (``"Euler"`` is semi-implicit, as the project's).
        inertia_floor: lower bound of the principal inertias [kg·m²] (see the module docstring).
        contact_at_centre: move every surface's geom by ``tool_radius`` into its solid side (a
            plane shifted along its normal, a sphere's or a cylinder's radius reduced), so that
            the tool sphere touches a surface exactly when its centre, the constrained point,
            is on φ = 0: MuJoCo's contact is then the constraint Φ = 0 (what
            :class:`~hybridctl.plant.mujoco.MujocoPlant` builds). False by default: the geoms
            are the surfaces themselves and the sphere is half sunk at φ = 0.

    Raises:
        MujocoModelError: a value out of its range, an unknown integrator or solid side.
    """

    tool_radius: float = 0.005
    solid_sides: Sequence[Literal["negative", "positive"]] | None = None
    cylinder_half_length: float = 5.0
    integrator: Literal["Euler", "implicitfast", "implicit", "RK4"] = "Euler"
    inertia_floor: float = 1e-12
    contact_at_centre: bool = False

    def __post_init__(self) -> None:
        if self.solid_sides is not None:
            object.__setattr__(self, "solid_sides", tuple(self.solid_sides))
            for side in self.solid_sides:
                if side not in ("negative", "positive"):
                    raise MujocoModelError(
                        f"a solid side is 'negative' (φ < 0) or 'positive'; got {side!r}"
                    )
        tool_radius, half_length = self.tool_radius, self.cylinder_half_length
        if not (math.isfinite(tool_radius) and tool_radius > 0.0):
            raise MujocoModelError(f"tool_radius must be > 0 [m]; got {tool_radius!r}")
        if not (math.isfinite(half_length) and half_length > 0.0):
            raise MujocoModelError(f"cylinder_half_length must be > 0 [m]; got {half_length}")
        if self.integrator not in ("Euler", "implicitfast", "implicit", "RK4"):
            raise MujocoModelError(f"unknown MuJoCo integrator {self.integrator!r}")
        floor = self.inertia_floor
        if not (math.isfinite(floor) and floor >= _MJ_MINVAL):
            raise MujocoModelError(f"inertia_floor must be ≥ {_MJ_MINVAL} [kg·m²]; got {floor}")

    def sides(self, count: int) -> tuple[str, ...]:
        """The solid side of each of ``count`` surfaces.

        Raises:
            MujocoModelError: :attr:`solid_sides` does not give one side per surface.
        """
        if self.solid_sides is None:
            return ("negative",) * count
        if len(self.solid_sides) != count:
            raise MujocoModelError(
                f"{len(self.solid_sides)} solid sides given for {count} surfaces"
            )
        return tuple(self.solid_sides)


# ----------------------------------------------------------------------------- the MJCF text
def _num(x: float) -> str:
    """The shortest text that reads back as the same double ("1", "0.0001", "1e-12")."""
    value = float(x)
    return "0" if value == 0.0 else repr(value).removesuffix(".0")


def _vec(values: Any) -> str:
    return " ".join(_num(x) for x in np.asarray(values, dtype=float).reshape(-1))


class _Inertial(NamedTuple):
    """A link's inertia in its own frame, on principal axes (MJCF's ``<inertial>``)."""

    mass: float
    pos: np.ndarray
    quat: np.ndarray
    diaginertia: np.ndarray


class _ImportedURDF(NamedTuple):
    model: mujoco.MjModel
    """MuJoCo's compiled import: the kinematic tree, joint axes and ranges."""
    inertials: dict[str, _Inertial]
    """The URDF's inertials by link, diagonalised here (MuJoCo 3.3's eigensolver has errors
    of 1e-7 relative on full tensors)."""
    continuous: frozenset[str]
    """Names of the URDF's continuous joints (MuJoCo 3.3 imports them as limited)."""


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(x) for x in (text or default).split()])


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: R = R_z(y) R_y(p) R_x(r)."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _inertial(element: ET.Element, inertia_floor: float) -> _Inertial:
    """Mass, centre of mass and principal axes of a URDF ``<inertial>`` in the link's frame.

    A tensor whose smallest principal moment is below ``inertia_floor`` is raised by
    ``inertia_floor · I`` (MuJoCo refuses moving bodies without inertia).
    """
    origin = element.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), "0 0 0")
    rpy = _floats(None if origin is None else origin.get("rpy"), "0 0 0")
    mass_element = element.find("mass")
    mass = 0.0 if mass_element is None else float(mass_element.get("value", "0"))
    inertia = element.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = {k: 0.0 if inertia is None else float(inertia.get(k, "0")) for k in keys}
    local = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    rotation = _rpy_matrix(rpy)
    tensor = rotation @ local @ rotation.T
    moments, axes = np.linalg.eigh(tensor)
    if moments.min() < inertia_floor:
        moments = moments + inertia_floor
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.reshape(-1))
    return _Inertial(mass, xyz, quat, moments)


def _import_urdf(robot: Robot, inertia_floor: float) -> _ImportedURDF:
    """MuJoCo's import of the robot's URDF without geometry, simulator tags and dynamics."""
    path = Path(robot.source)
    if path.suffix.lower() != ".urdf" or not path.is_file():
        raise MujocoModelError(
            f"robot '{robot.name}' has source '{robot.source}', not a URDF file; the MuJoCo "
            "model is built from the robot's URDF"
        )
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as error:
        raise MujocoModelError(f"cannot read the URDF '{path}': {error}") from None
    for tag in ("transmission", "gazebo", "material", "mujoco"):
        for element in root.findall(tag):
            root.remove(element)
    inertials = {}
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
        inertial = link.find("inertial")
        if inertial is not None:
            inertials[link.get("name", "")] = value = _inertial(inertial, inertia_floor)
            link.remove(inertial)  # the import only needs valid principal moments
            placed = ET.SubElement(link, "inertial")
            ET.SubElement(placed, "origin", {"xyz": _vec(value.pos)})
            ET.SubElement(placed, "mass", {"value": _num(value.mass)})
            diagonal = dict(zip(("ixx", "iyy", "izz"), value.diaginertia, strict=True))
            ET.SubElement(
                placed,
                "inertia",
                {k: _num(diagonal.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
            )
    continuous = frozenset(
        joint.get("name", "") for joint in root.iter("joint") if joint.get("type") == "continuous"
    )
    for joint in root.iter("joint"):
        for tag in ("dynamics", "mimic", "safety_controller", "calibration"):
            for element in joint.findall(tag):
                joint.remove(element)
    mujoco_tag = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mujoco_tag,
        "compiler",
        {
            "fusestatic": "false",
            "inertiafromgeom": "false",
            "balanceinertia": "false",
            "discardvisual": "false",
            "boundmass": "0",
            "boundinertia": "0",
        },
    )
    try:
        model = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode")).compile()
    except ValueError as error:
        raise MujocoModelError(f"MuJoCo's URDF import of '{path}' failed: {error}") from None
    return _ImportedURDF(model, inertials, continuous)


def _tool_placement(robot: Robot, frame: str, offset: np.ndarray | None) -> tuple[str, np.ndarray]:
    """Parent joint of the frame ('' for the world) and the point in that joint's frame [m]."""
    model = robot.model  # read only: the frame's parent joint and placement
    pin_frame = model.frames[robot.frame_id(frame)]
    point = np.zeros(3) if offset is None else np.asarray(offset, dtype=float).reshape(3)
    placement = pin_frame.placement
    position = placement.translation + placement.rotation @ point
    joint_id = int(pin_frame.parentJoint)
    return ("" if joint_id == 0 else str(model.names[joint_id])), position


def _surface_geom(
    surface: Surface,
    index: int,
    side: str,
    cylinder_half_length: float,
    inset: float = 0.0,
) -> dict[str, str]:
    """The geom of one surface, moved by ``inset`` [m] into its solid side (see
    :attr:`MjcfOptions.contact_at_centre`)."""
    attributes = {
        "name": surface_geom_name(index),
        "contype": "0",
        "conaffinity": "0",
        "rgba": "0.6 0.6 0.65 0.5",
    }
    return attributes | geom_shape(surface, side, inset, cylinder_half_length)


@functools.singledispatch
def geom_shape(
    surface: Surface, side: str, inset: float, cylinder_half_length: float
) -> dict[str, str]:
    """A surface's MuJoCo geom: its type, size and placement, solid on ``side`` (``"negative"``:
    where φ < 0), moved by ``inset`` [m] into the solid; one implementation per surface type
    (register one for a new type).

    Raises:
        UnsupportedSurface: the type has no geom (this default: an implicit surface would need a
            mesh), or not solid on that side.
    """
    raise UnsupportedSurface(surface)


def _solid_inside(surface: Sphere | Cylinder, side: str, inset: float) -> None:
    if side != "negative":
        raise UnsupportedSurface(
            surface,
            f"a {type(surface).__name__} is solid inside (φ < 0) in MuJoCo; a solid outside "
            "(the tool inside a hollow) would need a mesh",
        )
    if not surface.radius > inset:
        raise UnsupportedSurface(
            surface,
            f"a {type(surface).__name__} of radius {surface.radius} m cannot be touched at its "
            f"surface by the centre of a tool sphere of radius {inset} m (the geom would have "
            "radius ≤ 0): use a smaller tool_radius",
        )


@geom_shape.register
def _(surface: Plane, side: str, inset: float, cylinder_half_length: float) -> dict[str, str]:
    normal = surface.normal if side == "negative" else -surface.normal
    return {
        "type": "plane",
        "size": "0 0 0.05",
        "pos": _vec(surface.point - inset * normal),
        "zaxis": _vec(normal),
    }


@geom_shape.register
def _(surface: Sphere, side: str, inset: float, cylinder_half_length: float) -> dict[str, str]:
    _solid_inside(surface, side, inset)
    return {"type": "sphere", "size": _num(surface.radius - inset), "pos": _vec(surface.center)}


@geom_shape.register
def _(surface: Cylinder, side: str, inset: float, cylinder_half_length: float) -> dict[str, str]:
    _solid_inside(surface, side, inset)
    return {
        "type": "cylinder",
        "size": f"{_num(surface.radius - inset)} {_num(cylinder_half_length)}",
        "pos": _vec(surface.point),
        "zaxis": _vec(surface.axis),
    }


def _friction_vectors(friction: JointFriction | None, nv: int) -> tuple[np.ndarray, np.ndarray]:
    if friction is None:
        return np.zeros(nv), np.zeros(nv)
    description = friction.describe()
    vectors = []
    for key in ("viscous", "coulomb"):
        value = np.asarray(description[key], dtype=float).reshape(-1)
        if value.size not in (1, nv):
            raise MujocoModelError(f"friction {key} has {value.size} entries; expected 1 or {nv}")
        vectors.append(np.broadcast_to(value, (nv,)).copy())
    return vectors[0], vectors[1]


def build_mjcf(
    robot: Robot,
    surfaces: Surface | Sequence[Surface] = (),
    *,
    dt: float,
    frame: str | None = None,
    offset: Any = None,
    contact: ContactParameters | None = None,
    friction: JointFriction | None = None,
    options: MjcfOptions | None = None,
) -> str:
    r"""The MJCF text of the arm, its tool sphere and the surfaces (see the module docstring).

    Args:
        robot: the arm; its URDF file (:attr:`~robots.Robot.source`), gravity and locked joints
            are used.
        surfaces: the surfaces the constrained point touches (none: the arm alone).
        dt: MuJoCo's time step [s], the simulation's.
        frame, offset: the constrained point, as in
            :class:`~constraints.surface_constraint.SurfaceConstraint` (the end effector's origin
            by default; offset (3,) [m] in the frame's coordinates).
        contact: contact parameters; :class:`ContactParameters`'s defaults if None.
        friction: joint friction mapped to MuJoCo per joint (in Pinocchio's v order): the viscous
            b becomes ``damping`` [N·m·s/rad], exact; the Coulomb f_c becomes ``frictionloss``
            [N·m], an approximation: MuJoCo's frictionloss is a dry-friction constraint (the
            joint sticks below f_c, and the force is solved with the other constraints), not
            the project's smooth f_c tanh(q̇ / v_s), which always lets the joint creep.
        options: the tool sphere, the surfaces' solid sides and geoms, the integrator and the
            inertia floor (:class:`MjcfOptions`); its defaults if None.

    Returns:
        The MJCF document, every number written to full double precision.

    Raises:
        UnsupportedSurface: an implicit surface, or a sphere or cylinder solid outside.
        MujocoModelError: the URDF cannot be imported, a joint is of a type MuJoCo's import or
            this mapping does not support, dt is not a positive step, or the solid sides are
            not one per surface.
    """
    surfaces = (surfaces,) if isinstance(surfaces, Surface) else tuple(surfaces)
    contact = ContactParameters() if contact is None else contact
    options = MjcfOptions() if options is None else options
    if not (math.isfinite(dt) and dt > 0.0):
        raise MujocoModelError(f"dt must be a finite positive time step [s]; got {dt!r}")
    sides = options.sides(len(surfaces))
    inset = options.tool_radius if options.contact_at_centre else 0.0
    surface_geoms = [
        _surface_geom(s, i, side, options.cylinder_half_length, inset)
        for i, (s, side) in enumerate(zip(surfaces, sides, strict=True))
    ]
    frame = robot.ee_frame if frame is None else frame
    tool_joint, tool_position = _tool_placement(robot, frame, offset)
    damping, frictionloss = _friction_vectors(friction, robot.nv)

    urdf = _import_urdf(robot, options.inertia_floor)
    imported = urdf.model
    locked = set(robot.locked_joints)
    mj_joints = {imported.joint(j).name: j for j in range(imported.njnt)}
    missing = [name for name in robot.joint_names if name not in mj_joints]
    if missing:
        raise MujocoModelError(
            f"joints {missing} of the Pinocchio model are not in MuJoCo's import of "
            f"'{robot.source}' (its joints: {sorted(mj_joints)})"
        )
    extra = sorted(set(mj_joints) - set(robot.joint_names) - locked)
    if extra:
        raise MujocoModelError(f"MuJoCo's import has joints {extra} that the robot does not have")
    per_joint = {
        name: (float(damping[i]), float(frictionloss[i]))
        for i, name in enumerate(robot.joint_names)
    }
    tool_body = 0 if tool_joint == "" else int(imported.jnt_bodyid[mj_joints[tool_joint]])

    root = ET.Element("mujoco", {"model": robot.name})
    ET.SubElement(
        root,
        "compiler",
        {
            "angle": "radian",
            "autolimits": "true",
            "inertiafromgeom": "false",
            "balanceinertia": "false",
            "boundmass": "0",
            "boundinertia": "0",
            "fusestatic": "false",
            "discardvisual": "false",
        },
    )
    ET.SubElement(
        root,
        "option",
        {
            "timestep": _num(dt),
            "gravity": _vec(robot.gravity),
            "integrator": options.integrator,
            "cone": contact.cone,
            "impratio": _num(contact.impratio),
        },
    )
    world = ET.SubElement(root, "worldbody")
    children: dict[int, list[int]] = {}
    for body in range(1, imported.nbody):
        children.setdefault(int(imported.body_parentid[body]), []).append(body)

    def write_body(parent: ET.Element, body: int) -> None:
        if body == 0:
            element = parent
        else:
            element = ET.SubElement(
                parent,
                "body",
                {
                    "name": imported.body(body).name,
                    "pos": _vec(imported.body_pos[body]),
                    "quat": _vec(imported.body_quat[body]),
                },
            )
            inertial = urdf.inertials.get(imported.body(body).name)
            if inertial is not None and (inertial.mass > 0.0 or inertial.diaginertia.any()):
                ET.SubElement(
                    element,
                    "inertial",
                    {
                        "pos": _vec(inertial.pos),
                        "quat": _vec(inertial.quat),
                        "mass": _num(inertial.mass),
                        "diaginertia": _vec(inertial.diaginertia),
                    },
                )
            start = int(imported.body_jntadr[body])
            for j in range(start, start + int(imported.body_jntnum[body])):
                _write_joint(element, urdf, j, locked, per_joint)
        if body == tool_body:
            ET.SubElement(
                element,
                "geom",
                {
                    "name": TOOL_GEOM,
                    "type": "sphere",
                    "size": _num(options.tool_radius),
                    "pos": _vec(tool_position),
                    "contype": "0",
                    "conaffinity": "0",
                    "rgba": "0.9 0.2 0.2 1",
                },
            )
        for child in children.get(body, []):
            write_body(element, child)

    write_body(world, 0)
    for attributes in surface_geoms:
        ET.SubElement(world, "geom", attributes)
    if surfaces:
        pairs = ET.SubElement(root, "contact")
        mu = contact.friction
        for i in range(len(surfaces)):
            ET.SubElement(
                pairs,
                "pair",
                {
                    "name": f"tool_on_surface_{i}",
                    "geom1": surface_geom_name(i),
                    "geom2": TOOL_GEOM,
                    "condim": str(contact.condim),
                    "friction": f"{_num(mu)} {_num(mu)} 0 0 0",
                    "solref": _vec(contact.solref),
                    "solimp": _vec(contact.solimp),
                    "margin": _num(contact.margin),
                },
            )
    actuators = ET.SubElement(root, "actuator")
    for name in robot.joint_names:
        ET.SubElement(actuators, "motor", {"name": name, "joint": name, "gear": "1"})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


MATCHED_IMPEDANCE = 0.01
"""MuJoCo's impedance d of a contact matched to a spring-damper (:func:`matched_contact`): small,
so that its regulariser R = (1 − d)/d · A_diag dwarfs the true inverse inertia A of the contact
and the soft constraint's force is the reference spring's (to ~d A/A_diag)."""

SLIP_VELOCITY = 1e-3
"""The slip speed [m/s] below which the library's surface friction on a MuJoCo plant
(:meth:`~hybridctl.plant.mujoco.MujocoPlant.surface_friction`) is a viscous damper instead of
Coulomb's constant force, at least (it is raised where the step needs it)."""


def matched_contact(
    stiffness: float, damping: float, friction: float, diag_approx: float
) -> ContactParameters:
    r"""MuJoCo contact parameters whose force is the spring-damper F = k δ + c δ̇ of a world.

    With direct solref (−k_m, −b_m) and a constant impedance d (solimp d_min = d_max), MuJoCo's
    reference acceleration is a_ref = −(b_m/d) δ̇ − (k_m/d) δ and its contact force
    f = (A + R)⁻¹ (a_ref − a_0), R = (1 − d)/d · A_diag, where A_diag is the normal row's
    diagonal approximation (the bodies' inverse weights at the model's reference configuration).
    For d ≪ 1, R ≫ A and f ≈ R⁻¹ a_ref = −(k_m δ + b_m δ̇) / ((1 − d) A_diag), so that

    .. math:: k_m = k (1 − d) A_{diag}, \qquad b_m = c (1 − d) A_{diag}

    give k and c whatever the arm's inertia (d = :data:`MATCHED_IMPEDANCE`; the static
    penetration is exactly F/k, the dynamics within ~d A/A_diag).

    Coulomb's μ is applied by the library (``surface_friction``), and MuJoCo's contact is
    frictionless: its soft contact cannot hold a spring-damper normal and Coulomb friction
    together. With its own friction rows a sliding cone raises the normal force above the
    spring's (the contact's normal and tangential residuals are traded in one cost), and the
    tool is lifted off: 1.26 s of 3 out of contact for the Z1 on its cylinder in ``realistic``
    (elliptic cone, friction rows softened to impratio 0.01, which also leaves sliding friction
    at 0.6 μ F_n), 2.0–2.5 s for the UR5 at impratio 0.03–100; the pyramidal cone changes the
    normal stiffness by a factor of 2.06 and still loses the Z1's contact once it is rescaled
    (docs/worlds.md, "MuJoCo in a world").

    Args:
        stiffness: k [N/m] (> 0); damping: c [N·s/m] (≥ 0); friction: Coulomb's μ (≥ 0).
        diag_approx: A_diag of the contact's normal row [1/kg] (> 0).
    """
    if not (math.isfinite(diag_approx) and diag_approx > 0.0):
        raise MujocoModelError(f"the contact's inverse weight must be > 0; got {diag_approx!r}")
    d = MATCHED_IMPEDANCE
    scale = (1.0 - d) * diag_approx
    return ContactParameters(
        solref=(-stiffness * scale, -damping * scale),
        solimp=(d, d, 1e-3),
        surface_friction=friction,
    )


def _write_joint(
    body: ET.Element,
    urdf: _ImportedURDF,
    j: int,
    locked: set[str],
    per_joint: dict[str, tuple[float, float]],
) -> None:
    imported = urdf.model
    name = imported.joint(j).name
    if name in locked:
        return  # welded at its zero, Pinocchio's neutral
    kind = int(imported.jnt_type[j])
    if kind not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
        raise MujocoModelError(
            f"joint '{name}' has MuJoCo type {mujoco.mjtJoint(kind).name}; only hinge and "
            "slide joints (URDF revolute, continuous, prismatic) are mapped"
        )
    damping, frictionloss = per_joint[name]
    attributes = {
        "name": name,
        "type": "hinge" if kind == mujoco.mjtJoint.mjJNT_HINGE else "slide",
        "pos": _vec(imported.jnt_pos[j]),
        "axis": _vec(imported.jnt_axis[j]),
        "damping": _num(damping),
        "frictionloss": _num(frictionloss),
        "armature": "0",
    }
    if imported.jnt_limited[j] and name not in urdf.continuous:
        attributes["range"] = _vec(imported.jnt_range[j])
    else:
        attributes["limited"] = "false"
    ET.SubElement(body, "joint", attributes)


def compile_mjcf(xml: str) -> mujoco.MjModel:
    """Compile MJCF text (from :func:`build_mjcf` or a run folder's ``plant.xml``).

    Raises:
        MujocoModelError: MuJoCo's compiler refused the text (its message is kept).
    """
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as error:
        raise MujocoModelError(f"MuJoCo could not compile the MJCF: {error}") from None


# ---------------------------------------------------------------------------- state mapping
@dataclass(frozen=True)
class StateMap:
    r"""Pinocchio's (q, v) ↔ MuJoCo's (qpos, qvel), joint by name.

    A continuous joint has two coordinates in Pinocchio's q, (cos θ, sin θ), and one in
    MuJoCo's qpos, θ = atan2(sin, cos) ∈ (−π, π]; every other joint one in each. Velocities
    map one to one. Actuator i of :func:`build_mjcf` drives Pinocchio's velocity index i.

    Attributes:
        joint_names: joints in Pinocchio's order.
        q_index: start of each joint in q (k,).
        v_index: index of each joint in v (k,).
        qpos_index: index of each joint in qpos (k,).
        qvel_index: index of each joint in qvel (k,).
        continuous: True for the joints stored as (cos θ, sin θ) in q (k,).
        nq, nv: sizes of Pinocchio's q and v.
        nqpos, nqvel: sizes of MuJoCo's qpos and qvel.
    """

    joint_names: tuple[str, ...]
    q_index: np.ndarray
    v_index: np.ndarray
    qpos_index: np.ndarray
    qvel_index: np.ndarray
    continuous: np.ndarray
    nq: int
    nv: int
    nqpos: int
    nqvel: int

    def to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(qpos (nqpos,), qvel (nqvel,)) of Pinocchio's (q (nq,), v (nv,))."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        if q.shape != (self.nq,) or v.shape != (self.nv,):
            raise MujocoModelError(
                f"q and v must have shapes ({self.nq},), ({self.nv},); got {q.shape}, {v.shape}"
            )
        qpos, qvel = np.zeros(self.nqpos), np.zeros(self.nqvel)
        angle = np.arctan2(q[np.minimum(self.q_index + 1, self.nq - 1)], q[self.q_index])
        qpos[self.qpos_index] = np.where(self.continuous, angle, q[self.q_index])
        qvel[self.qvel_index] = v[self.v_index]
        return qpos, qvel

    def from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q (nq,), v (nv,)) of MuJoCo's (qpos (nqpos,), qvel (nqvel,))."""
        qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
        if qpos.shape != (self.nqpos,) or qvel.shape != (self.nqvel,):
            raise MujocoModelError(
                f"qpos and qvel must have shapes ({self.nqpos},), ({self.nqvel},); "
                f"got {qpos.shape}, {qvel.shape}"
            )
        q, v = np.zeros(self.nq), np.zeros(self.nv)
        theta = qpos[self.qpos_index]
        plain = ~self.continuous
        q[self.q_index[plain]] = theta[plain]
        q[self.q_index[self.continuous]] = np.cos(theta[self.continuous])
        q[self.q_index[self.continuous] + 1] = np.sin(theta[self.continuous])
        v[self.v_index] = qvel[self.qvel_index]
        return q, v


def state_map(robot: Robot, model: mujoco.MjModel) -> StateMap:
    """The mapping between the robot's (q, v) and a compiled model's (qpos, qvel).

    Raises:
        MujocoModelError: a joint of the robot is missing in the model, or of another kind
            (a revolute joint that is not a hinge, a joint with more than one degree of freedom).
    """
    pin_model = robot.model  # read only: where each joint sits in q and v
    rows = []
    for name in robot.joint_names:
        joint = pin_model.joints[pin_model.getJointId(name)]
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise MujocoModelError(f"joint '{name}' is not in the MuJoCo model")
        kind = int(model.jnt_type[j])
        if joint.nv != 1 or joint.nq not in (1, 2):
            raise MujocoModelError(
                f"joint '{name}' has nq = {joint.nq}, nv = {joint.nv}; only one-degree-of-"
                "freedom joints map to MuJoCo hinges and slides"
            )
        continuous = joint.nq == 2
        if continuous and kind != mujoco.mjtJoint.mjJNT_HINGE:
            raise MujocoModelError(f"continuous joint '{name}' is not a hinge in MuJoCo")
        rows.append(
            (
                int(joint.idx_q),
                int(joint.idx_v),
                int(model.jnt_qposadr[j]),
                int(model.jnt_dofadr[j]),
                continuous,
            )
        )
    columns = list(zip(*rows, strict=True))
    return StateMap(
        joint_names=robot.joint_names,
        q_index=np.array(columns[0], dtype=int),
        v_index=np.array(columns[1], dtype=int),
        qpos_index=np.array(columns[2], dtype=int),
        qvel_index=np.array(columns[3], dtype=int),
        continuous=np.array(columns[4], dtype=bool),
        nq=robot.nq,
        nv=robot.nv,
        nqpos=int(model.nq),
        nqvel=int(model.nv),
    )


def mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """MuJoCo's joint-space inertia matrix (nv, nv), dense, in qvel's order.

    Call after ``mj_forward`` (or ``mj_crb``). MuJoCo 3 stores the sparse matrix in
    ``data.qM`` and takes it as ``mj_fullM``'s last argument; MuJoCo 4 takes ``data``.
    """
    dense = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):
        mujoco.mj_fullM(model, dense, data.qM)
    else:
        mujoco.mj_fullM(model, data, dense)
    return dense


# --------------------------------------------------------------------------- contact forces
class ContactGeoms(NamedTuple):
    """Geom ids of the tool and the surfaces in a compiled model."""

    tool: int
    """Id of the tool sphere."""
    surfaces: tuple[int, ...]
    """Id of the geom of each surface, in the surfaces' order."""


def contact_geoms(model: mujoco.MjModel) -> ContactGeoms:
    """The tool's and the surfaces' geom ids of a model built by :func:`build_mjcf`."""
    tool = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TOOL_GEOM)
    if tool < 0:
        raise MujocoModelError(f"the model has no geom '{TOOL_GEOM}': not built by build_mjcf")
    surfaces: list[int] = []
    while (
        g := mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, surface_geom_name(len(surfaces)))
    ) >= 0:
        surfaces.append(g)
    return ContactGeoms(tool, tuple(surfaces))


class ToolContactForce(NamedTuple):
    """The force the surfaces exert on the tool sphere, from MuJoCo's contacts."""

    normal: float
    """Sum of the normal components [N]: ≥ 0, pushing the tool out of the surfaces."""
    per_surface: np.ndarray
    """Normal component summed per surface (m,) [N], in the surfaces' order."""
    force: np.ndarray
    """Total force on the tool in the world frame (3,) [N], normal and friction."""
    contacts: int
    """Number of active contacts of the tool."""
    surface_normals: np.ndarray
    """Normal part of each surface's force on the tool in the world frame (m, 3) [N]: the sum
    over its contacts of the normal component times the contact normal (from the surface to
    the tool), friction left out."""


def tool_contact_force(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: ContactGeoms | None = None
) -> ToolContactForce:
    r"""The contact force of the surfaces on the tool at the state of ``data``.

    Reads ``mj_contactForce`` (in the contact frame: normal first, then the two tangents) for
    every contact that involves the tool; the contact frame's first axis points from geom1 to
    geom2 and the force is the one on geom2, so it is negated where the tool is geom1. The
    normal component is the repulsion along the outward normal of the surface: for a surface
    with ‖∇φ‖ = 1 solid on φ < 0, eq. (1)'s multiplier is λ = −``per_surface`` (the surface
    acts on the tool with −λ∇φ). Call after ``mj_forward`` or ``mj_step`` (which leaves the
    forces of the state before the step).

    Args:
        geoms: ids from :func:`contact_geoms` (looked up if None).
    """
    geoms = contact_geoms(model) if geoms is None else geoms
    per_surface = np.zeros(len(geoms.surfaces))
    surface_normals = np.zeros((len(geoms.surfaces), 3))
    force = np.zeros(3)
    wrench = np.zeros(6)
    count = 0
    for i in range(data.ncon):
        contact = data.contact[i]
        g1, g2 = int(contact.geom[0]), int(contact.geom[1])
        if geoms.tool not in (g1, g2):
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        sign = 1.0 if g2 == geoms.tool else -1.0
        frame = contact.frame.reshape(3, 3)
        force += sign * (frame.T @ wrench[:3])
        other = g1 if g2 == geoms.tool else g2
        if other in geoms.surfaces:
            index = geoms.surfaces.index(other)
            per_surface[index] += wrench[0]
            surface_normals[index] += sign * wrench[0] * frame[0]
        count += 1
    return ToolContactForce(float(per_surface.sum()), per_surface, force, count, surface_normals)
