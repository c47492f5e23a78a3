"""Read a URDF before Pinocchio does: its structure, its links' geometry, its mimic joints.

urdfdom, the parser inside ``pinocchio.buildModelFromUrdf``, reports what is wrong with a file
(a missing link, a bad joint type) on the process's standard error and raises only "does not
contain a valid URDF model". This module checks the file with lxml first, so that the common
mistakes raise :class:`~robots.exceptions.MalformedURDF` naming the element at fault, and
captures urdfdom's message for the rest (:func:`build_model`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from robots.exceptions import MalformedURDF

__all__ = [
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


def _floats(text: str | None, count: int, default: float, where: str, path: str) -> np.ndarray:
    if text is None:
        return np.full(count, default)
    expected = "a finite number" if count == 1 else f"{count} finite numbers"
    try:
        values = np.array([float(token) for token in text.split()])
    except ValueError:
        raise MalformedURDF(path, f"{where} must be {expected}; got '{text}'") from None
    if values.shape != (count,) or not np.isfinite(values).all():
        raise MalformedURDF(path, f"{where} must be {expected}; got '{text}'")
    return values


def _origin(element, where: str, path: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    origin = element.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), 3, 0.0, f"{where} xyz", path)
    rpy = _floats(None if origin is None else origin.get("rpy"), 3, 0.0, f"{where} rpy", path)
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
            size = (float(shape.get("radius", 0.0)), float(shape.get("length", 0.0)))
        elif shape.tag == "sphere":
            size = (float(shape.get("radius", 0.0)),)
        elif shape.tag == "mesh":
            scale = tuple(_floats(shape.get("scale"), 3, 1.0, f"{where} scale", path))
            shapes.append(Geometry("mesh", placement, scale, shape.get("filename", "")))
            continue
        else:
            continue
        shapes.append(Geometry(shape.tag, placement, size))
    return shapes


def read_urdf(path: str | os.PathLike[str]) -> URDFInfo:
    """Parse a URDF with lxml and check that its joints form one tree of existing links.

    Raises:
        MalformedURDF: not XML (lxml's message, with its line number), no ``<robot>`` root, a
            joint whose parent or child link does not exist, an unknown joint type, two joints
            with one child, or a kinematic loop; the message names the element at fault.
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
        mass, com = 0.0, np.zeros(3)
        if inertial is not None:
            mass_element = inertial.find("mass")
            if mass_element is not None:
                where = f"link '{name}' mass"
                mass = float(_floats(mass_element.get("value"), 1, 0.0, where, text)[0])
            com = _origin(inertial, f"link '{name}' inertial origin", text)[:3, 3]
        geometry = _shapes(link, "collision", text) or _shapes(link, "visual", text)
        links[name] = LinkInfo(mass, com, tuple(geometry))
    joint_types: dict[str, str] = {}
    parent_of: dict[str, str] = {}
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
        joint_types[name] = kind
        mimic = joint.find("mimic")
        if mimic is not None and kind != "fixed":
            mimics.append(
                MimicInfo(
                    name,
                    mimic.get("joint", ""),
                    float(mimic.get("multiplier", 1.0)),
                    float(mimic.get("offset", 0.0)),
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
    return URDFInfo(root.get("name", ""), links, joint_types, tuple(mimics))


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
    if filename.startswith("file://"):
        candidate = Path(filename[len("file://") :])
        return candidate if candidate.is_file() else None
    if filename.startswith("package://"):
        relative = filename[len("package://") :]
        for folder in package_dirs:
            for candidate in (Path(folder) / relative, Path(folder) / relative.split("/", 1)[-1]):
                if candidate.is_file():
                    return candidate
        return None
    candidate = Path(filename) if os.path.isabs(filename) else urdf.parent / filename
    return candidate if candidate.is_file() else None
