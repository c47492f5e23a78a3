r"""The default end effector of a model: the tip of the chain moved by the most joints.

The rule, on the frame tree of the (possibly joint-locked) model:

1. The *tips* are the frames that no other frame hangs from (leaves), except those fixed to the
   world. Each tip is moved by the joints that support it; the deepest tips are moved by the
   most joints.
2. When the deepest tips hang from several joints, the chains branch. If the branches are short
   beside the chain they branch from (each at most half the summed length of the joint offsets
   from the root to the branching joint), they are the fingers of a hand and the hand is the
   end effector: the tips fixed to the branching joint are taken instead. Otherwise the
   branches are separate arms (a dual-arm robot), each is resolved on its own, and there is no
   single answer: the first arm in the model's order is taken and every arm's tip is listed as a
   candidate.
3. Among the tips fixed to one joint, a *marker* (a link without geometry or mass, such as
   ``tool0``, ``end_effector``, ``hand_grasping_frame``) is the author's tool point and is
   preferred over a physical link. Several markers are a tie (listed).
4. A physical link chosen as the tip has its frame at the joint that moves it (the elbow, on a
   double pendulum). Its far end is taken instead, as an operational frame ``<link>_tip`` added
   to the model: the point of the link's geometry farthest along the line from the joint to the
   link's centre of mass (twice the centre-of-mass distance for a link without geometry).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from robots.urdf import Geometry, LinkInfo

__all__ = ["TIP_SUFFIX", "EndEffectorChoice", "add_tip_frame", "choose_end_effector", "tip_point"]

TIP_SUFFIX = "_tip"
"""Suffix of the operational frame added at the far end of a physical link."""

HAND_RATIO = 0.5
"""Branches at most this fraction of the length to the branching joint are fingers of a hand."""


class EndEffectorChoice(NamedTuple):
    """The frame chosen as end effector, and how."""

    frame: str
    """Name of the chosen frame (``<link>_tip`` when a physical link's far end is taken)."""
    candidates: tuple[str, ...]
    """The tips that tie with it (the chosen one first); one entry when the answer is unique."""
    joints: int
    """Number of joints that move it."""
    tip_link: str | None
    """The physical link whose far end ``frame`` is (the frame is still to be added), or None."""


def _joint_count(model: pin.Model, joint: int) -> int:
    return len(model.supports[joint]) - 1


def _offset(model: pin.Model, joint: int) -> float:
    return float(np.linalg.norm(model.jointPlacements[joint].translation))


def _common_ancestor(model: pin.Model, joints: Sequence[int]) -> int:
    chains = [list(model.supports[j]) for j in joints]
    ancestor = 0
    for level in zip(*chains, strict=False):
        if len(set(level)) != 1:
            break
        ancestor = level[0]
    return ancestor


def _branch_of(model: pin.Model, ancestor: int, joint: int) -> int:
    """The child of ``ancestor`` on the way to ``joint``."""
    chain = list(model.supports[joint])
    return chain[chain.index(ancestor) + 1]


def choose_end_effector(model: pin.Model, links: Mapping[str, LinkInfo]) -> EndEffectorChoice:
    """Apply the module's rule to a model whose URDF links are ``links``."""
    frames = model.frames
    has_child = [False] * len(frames)
    for index in range(1, len(frames)):
        has_child[frames[index].parentFrame] = True
    tips = [
        index
        for index in range(1, len(frames))
        if not has_child[index]
        and frames[index].type != pin.FrameType.JOINT
        and frames[index].parentJoint != 0
    ]

    def is_marker(index: int) -> bool:
        info = links.get(frames[index].name)
        return True if info is None else info.is_marker

    def on_joint(joint: int) -> list[int]:
        fixed = [index for index in tips if frames[index].parentJoint == joint]
        if not fixed:  # everything on this link has children (fingers): the link itself
            fixed = [
                index
                for index in range(1, len(frames))
                if frames[index].parentJoint == joint and frames[index].type == pin.FrameType.BODY
            ][:1]
        markers = [index for index in fixed if is_marker(index)]
        return markers or fixed

    def trunk_length(joint: int) -> float:
        return sum(_offset(model, j) for j in model.supports[joint][1:])

    def reach(index: int, ancestor: int) -> float:
        chain = list(model.supports[frames[index].parentJoint])
        below = chain[chain.index(ancestor) + 1 :]
        return sum(_offset(model, j) for j in below) + float(
            np.linalg.norm(frames[index].placement.translation)
        )

    def resolve(deep: list[int]) -> list[int]:
        joints = sorted({frames[index].parentJoint for index in deep})
        if len(joints) == 1:
            return on_joint(joints[0])
        ancestor = _common_ancestor(model, joints)
        if ancestor != 0 and max(reach(i, ancestor) for i in deep) <= HAND_RATIO * trunk_length(
            ancestor
        ):
            return on_joint(ancestor)
        branches: dict[int, list[int]] = {}
        for index in deep:
            branch = _branch_of(model, ancestor, frames[index].parentJoint)
            branches.setdefault(branch, []).append(index)
        return [candidate for branch in sorted(branches) for candidate in resolve(branches[branch])]

    if not tips:  # pragma: no cover - a model with a joint has a frame on it
        raise ValueError("the model has no frame moved by a joint")
    depth = max(_joint_count(model, frames[index].parentJoint) for index in tips)
    chosen = resolve(
        [index for index in tips if _joint_count(model, frames[index].parentJoint) == depth]
    )
    names = tuple(frames[index].name for index in chosen)
    first = chosen[0]
    joints = _joint_count(model, frames[first].parentJoint)
    info = links.get(frames[first].name)
    if info is not None and not info.is_marker and np.linalg.norm(info.com) > 1e-6:
        return EndEffectorChoice(names[0] + TIP_SUFFIX, names, joints, names[0])
    return EndEffectorChoice(names[0], names, joints, None)


def _support(shape: Geometry, direction: np.ndarray, mesh_file: Path | None) -> float | None:
    """max over the shape's points of pᵀ d, in the link frame (None if it cannot be measured)."""
    rotation, origin = shape.placement[:3, :3], shape.placement[:3, 3]
    local = rotation.T @ direction  # the direction in the shape's frame
    if shape.kind == "sphere":
        return float(origin @ direction + shape.size[0])
    if shape.kind == "box":
        half = 0.5 * np.asarray(shape.size)
        return float(origin @ direction + np.abs(local) @ half)
    if shape.kind == "cylinder":
        radius, length = shape.size
        radial = float(np.hypot(local[0], local[1]))
        return float(origin @ direction + 0.5 * length * abs(local[2]) + radius * radial)
    if shape.kind == "mesh" and mesh_file is not None:
        try:
            import trimesh  # a dependency of yourdfpy

            mesh = trimesh.load(str(mesh_file), force="mesh")
        except Exception:  # any unreadable mesh: fall back to the centre of mass
            return None
        vertices = np.asarray(getattr(mesh, "vertices", ())) * np.asarray(shape.size)
        if vertices.size == 0:
            return None
        return float(origin @ direction + (vertices @ local).max())
    return None


def tip_point(link: LinkInfo, mesh_file: Callable[[str], Path | None]) -> np.ndarray:
    """The far end of a physical link in its own frame (3,) [m] (see the module docstring)."""
    distance = float(np.linalg.norm(link.com))
    direction = link.com / distance
    extents = [
        _support(shape, direction, mesh_file(shape.filename) if shape.kind == "mesh" else None)
        for shape in link.geometry
    ]
    measured = [extent for extent in extents if extent is not None]
    along = max(measured) if measured else 2.0 * distance
    return max(along, distance) * direction


def add_tip_frame(model: pin.Model, link: str, point: np.ndarray) -> str:
    """Add the operational frame ``<link>_tip`` at ``point`` of the link's frame; its name."""
    body = model.frames[model.getFrameId(link)]
    placement = body.placement * pin.SE3(np.eye(3), np.asarray(point, dtype=float))
    name = link + TIP_SUFFIX
    model.addFrame(
        pin.Frame(name, body.parentJoint, model.getFrameId(link), placement, pin.FrameType.OP_FRAME)
    )
    return name
