"""Read a URDF before Pinocchio does: its structure, its links' geometry, its mimic joints.

urdfdom, the parser inside ``pinocchio.buildModelFromUrdf``, reports what is wrong with a file
(a missing link, a bad joint type) on the process's standard error and raises only "does not
contain a valid URDF model". This module checks the file with lxml first, so that the common
mistakes raise :class:`~robots.exceptions.MalformedURDF` naming the element at fault, and
captures urdfdom's message for the rest (:func:`build_model`). It also checks the numbers
physically (:func:`read_urdf`): urdfdom and Pinocchio accept a negative mass, a zero joint axis
or a lower limit above the upper one, and the arm then fails far from the cause.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from robots.exceptions import MalformedURDF, UnphysicalURDF

__all__ = [
    "AXIS_MIN_NORM",
    "INERTIA_TOLERANCE",
    "Geometry",
    "LinkInfo",
    "MimicInfo",
    "URDFInfo",
    "build_model",
    "read_urdf",
    "resolve_mesh",
]

logger = logging.getLogger(__name__)

_JOINT_TYPES = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}
_AXIS_JOINTS = {"revolute", "continuous", "prismatic", "planar"}
"""Joint types whose ``<axis>`` urdfdom reads (a fixed joint's is ignored)."""
_RANGED_JOINTS = {"revolute", "prismatic"}
"""Joint types whose ``<limit lower upper>`` is a range of positions."""
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")

INERTIA_TOLERANCE = 1e-6
"""Relative tolerance of the inertia checks: a principal moment may be negative, and the triangle
inequality fail, by this fraction of the largest principal moment of any link of the file (the
rounding of the numbers written; example-robot-data's iCub has moments of ±1e-20 kg·m²)."""

AXIS_MIN_NORM = 1e-9
"""Length below which a joint axis is refused: it has no direction to normalise."""

MARKER_MASS = 1e-3
"""Mass [kg] at or below which a link without geometry counts as a marker frame (``tool0``)."""


class Geometry(NamedTuple):
    """One ``<visual>`` or ``<collision>`` shape of a link, in the link's frame."""

    kind: str
    """``"box"``, ``"cylinder"``, ``"sphere"`` or ``"mesh"``."""
    placement: np.ndarray
    """Pose of the shape in the link frame (4, 4)."""
    size: tuple[float, ...]
    """Box (x, y, z) [m]; cylinder (radius, length) [m]; sphere (radius,) [m]; mesh scale (3,)."""
    filename: str = ""
    """Mesh file name or ``package://`` URI (meshes only)."""


class LinkInfo(NamedTuple):
    """What the loader needs to know of a ``<link>``."""

    mass: float
    """Mass [kg] (0 without ``<inertial>``)."""
    com: np.ndarray
    """Centre of mass in the link frame (3,) [m]."""
    geometry: tuple[Geometry, ...]
    """Collision shapes, or the visual ones when the link has no collision shape."""
    inertia: np.ndarray
    """Rotational inertia about the centre of mass, in the axes of ``<inertial>``'s origin
    (3, 3) [kg·m²]; zero without ``<inertia>``."""
    meshes: tuple[tuple[str, str], ...]
    """(``"visual"`` or ``"collision"``, file name or URI) of every mesh the link names."""

    @property
    def is_marker(self) -> bool:
        """True for a frame without geometry or mass: a tool or sensor frame of the URDF."""
        return not self.geometry and self.mass <= MARKER_MASS


class MimicInfo(NamedTuple):
    """A ``<mimic>`` element: q_joint = multiplier · q_leader + offset."""

    joint: str
    leader: str
    multiplier: float
    offset: float


class URDFInfo(NamedTuple):
    """The parts of a URDF read with lxml."""

    robot_name: str
    links: dict[str, LinkInfo]
    joint_types: dict[str, str]
    """Type of every joint, fixed ones included."""
    mimics: tuple[MimicInfo, ...]
    implausible: tuple[UnphysicalURDF, ...]
    """The moving links whose inertia, positive semi-definite, is still no rigid body's (inertia
    on a mass of 0 kg, principal moments that break the triangle inequality); see
    :func:`read_urdf`."""


def _numbers(text: str, count: int, where: str, path: str) -> list[float]:
    """The ``count`` finite numbers of an attribute's text; MalformedURDF naming it otherwise."""
    try:
        values = [float(token) for token in text.split()]
    except ValueError:
        values = []
    if len(values) != count or not all(map(math.isfinite, values)):
        expected = "a finite number" if count == 1 else f"{count} finite numbers"
        raise MalformedURDF(path, f"{where} must be {expected}; got '{text}'")
    return values


def _floats(text: str | None, count: int, default: float, where: str, path: str) -> np.ndarray:
    if text is None:
        return np.full(count, default)
    return np.array(_numbers(text, count, where, path))


def _float(text: str | None, default: float, where: str, path: str) -> float:
    return default if text is None else _numbers(text, 1, where, path)[0]


def _pose(element, where: str, path: str) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """xyz [m] and rpy [rad] of an element's ``<origin>`` (zeros without one)."""
    origin = element.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), 3, 0.0, f"{where} xyz", path)
    rpy = _floats(None if origin is None else origin.get("rpy"), 3, 0.0, f"{where} rpy", path)
    return xyz, rpy


def _origin(element, where: str, path: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    xyz, rpy = _pose(element, where, path)
    placement = np.eye(4)
    placement[:3, :3] = pin.rpy.rpyToMatrix(rpy)
    placement[:3, 3] = xyz
    return placement


def _shapes(link, tag: str, path: str) -> list[Geometry]:  # type: ignore[no-untyped-def]
    shapes = []
    name = link.get("name")
    for element in link.findall(tag):
        geometry = element.find("geometry")
        if geometry is None or len(geometry) == 0:
            continue
        shape = geometry[0]
        where = f"link '{name}' {tag} {shape.tag}"
        placement = _origin(element, f"link '{name}' {tag} origin", path)
        if shape.tag == "box":
            size = tuple(_floats(shape.get("size"), 3, 0.0, f"{where} size", path))
        elif shape.tag == "cylinder":
            size = tuple(
                _float(shape.get(key), 0.0, f"{where} {key}", path) for key in ("radius", "length")
            )
        elif shape.tag == "sphere":
            size = (_float(shape.get("radius"), 0.0, f"{where} radius", path),)
        elif shape.tag == "mesh":
            scale = tuple(_floats(shape.get("scale"), 3, 1.0, f"{where} scale", path))
            shapes.append(Geometry("mesh", placement, scale, shape.get("filename", "")))
            continue
        else:
            continue
        shapes.append(Geometry(shape.tag, placement, size))
    return shapes


def _inertia(inertial, where: str, path: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The symmetric (3, 3) matrix of an ``<inertial>``'s ``<inertia>`` [kg·m²] (zero if none)."""
    element = inertial.find("inertia")
    if element is None:
        return np.zeros((3, 3))
    xx, xy, xz, yy, yz, zz = (
        _float(element.get(key), 0.0, f"{where} {key}", path) for key in _INERTIA_KEYS
    )
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _check_joint(joint, name: str, kind: str, path: str) -> None:  # type: ignore[no-untyped-def]
    """Refuse a moving joint's axis of zero length, and limits no joint has."""
    if kind not in _AXIS_JOINTS:
        return
    where = f"joint '{name}'"
    axis = joint.find("axis")
    text = None if axis is None else axis.get("xyz")
    try:  # no axis: URDF's default, (1, 0, 0)
        norm = 1.0 if text is None else math.hypot(*_numbers(text, 3, where, path))
    except MalformedURDF:  # not 3 finite numbers: urdfdom's report names the joint and the text
        norm = 1.0
    if norm < AXIS_MIN_NORM:
        raise UnphysicalURDF(
            path,
            where,
            f"has axis '{text}' of length {norm:.3g}",
            f"an axis is a direction, of length ≥ {AXIS_MIN_NORM:g} (e.g. '0 0 1')",
        )
    limit = joint.find("limit")
    if limit is None:
        return
    lower, upper, velocity, effort = (
        _float(limit.get(key), 0.0, f"{where} limit {key}", path)
        for key in ("lower", "upper", "velocity", "effort")
    )
    position, force = ("m", "N") if kind == "prismatic" else ("rad", "N·m")
    if kind in _RANGED_JOINTS and lower > upper:
        raise UnphysicalURDF(
            path,
            where,
            f"has lower limit {lower:g} {position} above its upper limit {upper:g} {position}",
            "lower ≤ upper (swap them; lower = upper means no limit)",
        )
    for key, value, unit in (("velocity", velocity, f"{position}/s"), ("effort", effort, force)):
        if value < 0.0:
            raise UnphysicalURDF(
                path, where, f"has {key} limit {value:g} {unit}", f"{key} limits are ≥ 0 {unit}"
            )


def _moments(values: np.ndarray) -> str:
    return f"({', '.join(f'{value:.3g}' for value in values)}) kg·m²"


def _negative_inertia(
    name: str, link: LinkInfo, moments: np.ndarray, tolerance: float, path: str
) -> UnphysicalURDF | None:
    """A negative mass or principal moment: the link's spatial inertia is not positive
    semi-definite, and the mass matrix M(q) need not be either."""
    if link.mass < 0.0:
        return UnphysicalURDF(
            path,
            f"link '{name}'",
            f"has mass {link.mass:g} kg",
            "a mass is > 0 kg, or 0 kg in a link without inertia (a marker frame)",
        )
    if moments[0] < -tolerance:
        return UnphysicalURDF(
            path,
            f"link '{name}'",
            f"has an inertia of principal moments {_moments(moments)}, one negative",
            "a body's principal moments are ≥ 0 (the inertia is positive semi-definite; "
            "all 0 for a point mass)",
        )
    return None


def _no_rigid_body(
    name: str, link: LinkInfo, moments: np.ndarray, tolerance: float, path: str
) -> UnphysicalURDF | None:
    """Inertia on no mass, or principal moments that break the triangle inequality: the
    spatial inertia is positive semi-definite, but no rigid body has it."""
    smallest, middle, largest = moments
    if link.mass == 0.0 and largest > tolerance:
        return UnphysicalURDF(
            path,
            f"link '{name}'",
            f"has mass 0 kg and an inertia of principal moments {_moments(moments)}",
            "give its mass (> 0 kg), or remove its <inertia> to make it a marker frame",
        )
    if smallest + middle < largest - tolerance:
        return UnphysicalURDF(
            path,
            f"link '{name}'",
            f"has principal moments {_moments(moments)}: {smallest:.3g} + {middle:.3g} < "
            f"{largest:.3g}",
            "no principal moment of a rigid body exceeds the sum of the other two (Ixx + Iyy "
            f"≥ Izz, in every order; within {INERTIA_TOLERANCE:g} of the file's largest)",
        )
    return None


def _moving_links(parent_of: dict[str, str], kind_of: dict[str, str]) -> set[str]:
    """The links some joint moves: all but the root and the links fixed to it (a link welded to
    the world enters neither M(q) nor the gravity torques)."""
    moving = set()
    for link in parent_of:
        current = link
        while current in parent_of:
            if kind_of[current] != "fixed":
                moving.add(link)
                break
            current = parent_of[current]
    return moving


def read_urdf(path: str | os.PathLike[str]) -> URDFInfo:
    """Parse a URDF with lxml, check that its joints form one tree of existing links, and check
    its numbers physically.

    The inertia checks are on the principal moments λ₁ ≤ λ₂ ≤ λ₃ of each ``<inertia>``, to a
    tolerance τ = :data:`INERTIA_TOLERANCE` · (the largest λ₃ of the file). Links without
    ``<inertial>``, or with mass 0 and no inertia, are marker frames and pass; a point mass
    (inertia 0, mass > 0) passes.

    Raises:
        MalformedURDF: not XML (lxml's message, with its line number), no ``<robot>`` root, a
            joint whose parent or child link does not exist, an unknown joint type, two joints
            with one child, or a kinematic loop; a number that is not one, or is NaN or
            infinite (a mass, an inertia, an origin, a limit, a shape's size; a joint axis is
            left to urdfdom, whose report names the joint); the message names the element.
        UnphysicalURDF: a negative mass; a principal moment λ₁ < −τ; a moving joint whose axis
            is shorter than :data:`AXIS_MIN_NORM`; a revolute or prismatic joint whose lower
            limit is above its upper one (equal limits mean none, as example-robot-data's double
            pendulum gives); a negative velocity or effort limit. The message names the link
            or joint, the value, and what would be valid.

    What only no *rigid body* has (mass 0 kg with an inertia λ₃ > τ; λ₁ + λ₂ < λ₃ − τ) is not
    raised but returned in :attr:`URDFInfo.implausible`, for the moving links only (a link
    welded to the world enters no dynamics): the dynamics stay well defined, several
    example-robot-data models ship such links, and :func:`robots.load` logs them.
    """
    from lxml import etree  # a dependency of yourdfpy; imported here to keep the start fast

    text = os.fspath(path)
    try:
        root = etree.parse(text).getroot()
    except etree.XMLSyntaxError as error:
        raise MalformedURDF(text, f"not well-formed XML: {error}") from None
    except OSError as error:
        raise MalformedURDF(text, str(error)) from None
    if root.tag != "robot":
        raise MalformedURDF(text, f"the root element is <{root.tag}>, not <robot>")
    links: dict[str, LinkInfo] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise MalformedURDF(text, "a <link> has no name attribute")
        if name in links:
            raise MalformedURDF(text, f"two links are named '{name}'")
        inertial = link.find("inertial")
        mass, com, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
        if inertial is not None:
            mass_element = inertial.find("mass")
            if mass_element is not None:
                where = f"link '{name}' mass"
                mass = _float(mass_element.get("value"), 0.0, where, text)
            com = _origin(inertial, f"link '{name}' inertial origin", text)[:3, 3]
            inertia = _inertia(inertial, f"link '{name}' inertia", text)
        links[name] = LinkInfo(
            mass=mass,
            com=com,
            geometry=tuple(_shapes(link, "collision", text) or _shapes(link, "visual", text)),
            inertia=inertia,
            meshes=tuple(
                (tag, mesh.get("filename", ""))
                for tag in ("visual", "collision")
                for mesh in link.iterfind(f"{tag}/geometry/mesh")
            ),
        )
    joint_types: dict[str, str] = {}
    parent_of: dict[str, str] = {}
    kind_of: dict[str, str] = {}  # child link -> type of the joint that moves it
    mimics = []
    for joint in root.findall("joint"):
        name = joint.get("name")
        kind = joint.get("type")
        if not name:
            raise MalformedURDF(text, "a <joint> has no name attribute")
        if kind not in _JOINT_TYPES:
            raise MalformedURDF(
                text,
                f"joint '{name}' has type '{kind}'; URDF joint types are "
                f"{', '.join(sorted(_JOINT_TYPES))}",
            )
        ends = {}
        for end in ("parent", "child"):
            element = joint.find(end)
            link_name = None if element is None else element.get("link")
            if link_name is None:
                raise MalformedURDF(text, f"joint '{name}' has no <{end} link=...>")
            if link_name not in links:
                raise MalformedURDF(
                    text,
                    f"the {end} link '{link_name}' of joint '{name}' is not defined; the links "
                    f"are: {', '.join(links)}",
                )
            ends[end] = link_name
        if ends["child"] in parent_of:
            raise MalformedURDF(
                text, f"link '{ends['child']}' is the child of two joints (a URDF is a tree)"
            )
        parent_of[ends["child"]] = ends["parent"]
        kind_of[ends["child"]] = kind
        joint_types[name] = kind
        _pose(joint, f"joint '{name}' origin", text)
        _check_joint(joint, name, kind, text)
        mimic = joint.find("mimic")
        if mimic is not None and kind != "fixed":
            where = f"joint '{name}' mimic"
            mimics.append(
                MimicInfo(
                    name,
                    mimic.get("joint", ""),
                    _float(mimic.get("multiplier"), 1.0, f"{where} multiplier", text),
                    _float(mimic.get("offset"), 0.0, f"{where} offset", text),
                )
            )
    for link in links:  # every chain of parents must end at a root
        seen = {link}
        current = link
        while current in parent_of:
            current = parent_of[current]
            if current in seen:
                raise MalformedURDF(text, f"the joints form a loop through link '{current}'")
            seen.add(current)
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        raise MalformedURDF(
            text,
            f"a URDF has one root link; this one has {len(roots)}: {', '.join(roots)} "
            "(connect them with joints)",
        )
    principal = np.linalg.eigvalsh(np.array([body.inertia for body in links.values()]))
    tolerance = INERTIA_TOLERANCE * max(float(principal.max(initial=0.0)), 0.0)
    for (name, body), moments in zip(links.items(), principal, strict=True):
        negative = _negative_inertia(name, body, moments, tolerance, text)
        if negative is not None:
            raise negative
    moving = _moving_links(parent_of, kind_of)
    doubts = (
        _no_rigid_body(name, body, moments, tolerance, text) if name in moving else None
        for (name, body), moments in zip(links.items(), principal, strict=True)
    )
    implausible = tuple(doubt for doubt in doubts if doubt is not None)
    return URDFInfo(root.get("name", ""), links, joint_types, tuple(mimics), implausible)


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Redirect the process's file descriptor 2 (C libraries write there) into a list."""
    captured: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read().decode(errors="replace"))


def build_model(path: str | os.PathLike[str]) -> pin.Model:
    """``pinocchio.buildModelFromUrdf`` with urdfdom's message put into the raised error.

    urdfdom writes to the process's file descriptor 2; it is redirected for the duration of the
    call. What it wrote on a successful parse (warnings) is logged at WARNING level rather than
    lost.

    Raises:
        MalformedURDF: the reason is urdfdom's own report (e.g. "Failed to build tree: child link
            [b] of joint [j] not found") when it gave one, Pinocchio's otherwise.
    """
    text = os.fspath(path)
    model: pin.Model | None = None
    failure: Exception | None = None
    with _captured_stderr() as output:
        try:
            model = pin.buildModelFromUrdf(text)
        except (RuntimeError, ValueError) as error:
            failure = error
    report = " ".join(" ".join(output).split())
    if model is not None:
        if report:
            logger.warning("urdfdom, reading %s: %s", text, report)
        return model
    reason = str(failure).strip()
    if report:
        reason = f"{report} ({reason})" if reason else report
    raise MalformedURDF(text, reason)


def resolve_mesh(filename: str, urdf: Path, package_dirs: list[str]) -> Path | None:
    """The file of a mesh URI (``package://pkg/…``, ``file://…`` or relative), or None."""
    # os.path rather than pathlib: robots.load resolves every mesh of a model, ~10 paths each
    if filename.startswith("file://"):
        candidates = [filename[len("file://") :]]
    elif filename.startswith("package://"):
        relative = filename[len("package://") :]
        inside = relative.split("/", 1)[-1]  # the path inside the package named first
        candidates = [os.path.join(d, part) for d in package_dirs for part in (relative, inside)]
    else:
        candidates = [os.path.join(os.fspath(urdf.parent), filename)]  # absolute stays absolute
    found = next((candidate for candidate in candidates if os.path.isfile(candidate)), None)
    return None if found is None else Path(found)
