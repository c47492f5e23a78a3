"""A world made real: the plant's own arm, surfaces and constraint, beside the controller's.

:func:`realise` draws the world's values for the nominal arm and surfaces, writes the perturbed
URDF (``plant.urdf``, :mod:`hybridctl.world.arm`), loads it into a new :class:`~robots.Robot`
(same end-effector frame, gravity and locked joints), moves the surfaces
(:mod:`hybridctl.world.surface`) and builds the plant's :class:`~constraints.SurfaceConstraint`
on them with the nominal constraint's frame, offset, independent joints, branch hint and rank
tolerance. The controller keeps the nominal objects; nothing nominal is modified.

A :class:`~constraints.CombinedConstraint` (a pad held flat: the point on a table and the pad's
axis along its normal) and an orientation alone are rebuilt part by part on the true arm
(:func:`true_part`). Their surfaces are the distinct surfaces of all the parts, in the order
they first appear (a pad's table once, though its point and its axis both read it): the
world's per-surface offsets and tilts are drawn for them, and every part that reads a surface
reads its one moved copy, so that a tilt of the table turns the axis's target, the table's
normal, with it. Each surface's curved-surface offset is taken at the contact point of the
first part that reads it. A fixed axis or rotation is not a surface's and is not moved.
"""

from __future__ import annotations

import atexit
import functools
import logging
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

import robots
from constraints import (
    AxisAlignment,
    CombinedConstraint,
    Constraint,
    Cylinder,
    FixedAxis,
    FixedOrientation,
    Plane,
    Sphere,
    Surface,
    SurfaceConstraint,
    SurfaceOrientation,
)
from hybridctl.plant.friction import JointFriction
from hybridctl.world.arm import perturbed_urdf
from hybridctl.world.exceptions import WorldError
from hybridctl.world.spec import DrawnWorld, World
from hybridctl.world.surface import moved_surface

__all__ = ["PLANT_URDF", "TrueWorld", "constraint_frame", "realise", "surfaces_of", "true_part"]

logger = logging.getLogger(__name__)

PLANT_URDF = "plant.urdf"
"""File name of the true arm's URDF in the folder given to :func:`realise`."""

_TEMPORARY: list[str] = []
"""Folders :func:`realise` made for ``plant.urdf`` when given none; removed at exit."""


def _remove_temporary() -> None:
    for folder in _TEMPORARY:
        shutil.rmtree(folder, ignore_errors=True)


atexit.register(_remove_temporary)


class TrueWorld(NamedTuple):
    """What the plant simulates."""

    robot: robots.Robot
    """The true arm, loaded from ``plant.urdf``."""
    constraint: Constraint
    """The true surfaces on the true arm's constrained point (and, for a combined constraint,
    its orientations on the true arm, turned with the true surfaces)."""
    friction: JointFriction | None
    """The joint friction to simulate: the world's, else the nominal one given to
    :func:`realise` (None when neither gives one)."""
    urdf_text: str
    """The text of ``plant.urdf``."""
    drawn: DrawnWorld
    """The values applied (the world's draws; length offsets of joints without a length 0)."""
    urdf_path: Path
    """Where ``plant.urdf`` is."""
    torque_limit: np.ndarray | None
    """|τ| ≤ torque_limit (nv,) [N·m] from the world's actuators ("urdf": the efforts of
    ``plant.urdf``), None for no limit."""
    world: World
    """The world realised."""

    def describe(self) -> dict[str, Any]:
        """The world, the values applied and where the URDF is (JSON-serialisable)."""
        return {
            **self.world.describe(),
            "drawn": self.drawn.describe(),
            "urdf": str(self.urdf_path),
            "friction": None if self.friction is None else self.friction.describe(),
            "torque_limit": None if self.torque_limit is None else self.torque_limit.tolist(),
        }


def _torque_limit(world: World, robot: robots.Robot) -> np.ndarray | None:
    limit = world.actuators.torque_limit
    if limit is None:
        return None
    if limit == "urdf":
        effort = robot.effort_limits
        missing = [robot.velocity_joint_names[i] for i in range(robot.nv) if np.isinf(effort[i])]
        if missing:
            raise WorldError(
                "world.actuators.torque_limit",
                f'"urdf", but the URDF gives no effort for {", ".join(missing)}',
                "give the limits as numbers [N·m], one or one per joint",
            )
        return effort
    values = np.atleast_1d(np.asarray(limit, dtype=float))
    if values.size not in (1, robot.nv):
        raise WorldError(
            "world.actuators.torque_limit",
            f"a list of {values.size} limits for {robot.nv} joints",
            f"give one per joint ({robot.nv}), or one number for all",
        )
    return np.broadcast_to(values, (robot.nv,)).copy()


def _parts(constraint: Constraint) -> tuple[Constraint, ...]:
    return constraint.parts if isinstance(constraint, CombinedConstraint) else (constraint,)


def _read_surfaces(part: Constraint) -> tuple[Surface, ...]:
    """The surfaces a part reads (none for a fixed axis or rotation, a joint-space part)."""
    if isinstance(part, SurfaceConstraint):
        return part.surfaces
    surface = getattr(part, "surface", None)
    return (surface,) if isinstance(surface, Surface) else ()


def _key(surface: Surface) -> Any:
    """Analytic surfaces that describe themselves alike are one surface (a constraint rebuilt
    from its description reads two copies of its table); any other surface is one by
    identity."""
    if isinstance(surface, Plane | Sphere | Cylinder):
        return repr(surface.describe())
    return id(surface)


def surfaces_of(constraint: Constraint) -> list[tuple[Surface, Constraint]]:
    """The distinct surfaces the parts of ``constraint`` read, in the order they first appear,
    each with the first part that reads it (whose contact point anchors its offset)."""
    seen: dict[Any, tuple[Surface, Constraint]] = {}
    for part in _parts(constraint):
        for surface in _read_surfaces(part):
            seen.setdefault(_key(surface), (surface, part))
    return list(seen.values())


def constraint_frame(constraint: Constraint) -> str:
    """The frame a constraint holds (its point's, or its first part's with a frame; the robot's
    end effector where none has one)."""
    if isinstance(constraint, CombinedConstraint):
        point = constraint.point_surfaces()
        if point is not None:
            return point.frame
        for part in constraint.parts:
            if hasattr(part, "frame"):
                return str(part.frame)
    return str(getattr(constraint, "frame", constraint.robot.ee_frame))


def _contact_point(part: Constraint, q: np.ndarray) -> np.ndarray:
    """The point where a part reads its surface at q (nominal arm) (3,) [m]."""
    return part.robot.frame_position(q, part.frame, part.offset)  # type: ignore[attr-defined]


Mover = Callable[[Surface], Surface]
"""A nominal surface → its true one."""


@functools.singledispatch
def true_part(part: Constraint, robot: robots.Robot, move: Mover) -> Constraint:
    """The same constraint as ``part`` on the true arm ``robot``, its surfaces moved by
    ``move`` (one implementation per kind; register one for a new kind).

    Raises:
        WorldError: a kind that cannot be rebuilt on another arm (this default).
    """
    raise WorldError(
        "world",
        f"a {type(part).__name__} cannot be rebuilt on the true arm",
        "surfaces, orientations (AxisAlignment, FixedAxis, FixedOrientation, "
        "SurfaceOrientation) and their combinations",
    )


@true_part.register
def _(part: SurfaceConstraint, robot: robots.Robot, move: Mover) -> Constraint:
    return type(part)(  # a SurfaceConstraint, or a MovingSurfaceConstraint of moving surfaces
        robot,
        [move(surface) for surface in part.surfaces],
        part.frame,
        part.offset,
        **_partition(part),
    )


@true_part.register
def _(part: AxisAlignment, robot: robots.Robot, move: Mover) -> Constraint:
    return AxisAlignment(
        robot,
        part.frame,
        part.axis,
        move(part.surface),
        part.tilt,
        tilt_axis=part.tilt_axis,
        offset=part.offset,
        **_partition(part),
    )


@true_part.register
def _(part: SurfaceOrientation, robot: robots.Robot, move: Mover) -> Constraint:
    return SurfaceOrientation(
        robot,
        part.frame,
        move(part.surface),
        part.reference,
        part.relative,
        offset=part.offset,
        **_partition(part),
    )


@true_part.register
def _(part: FixedAxis, robot: robots.Robot, move: Mover) -> Constraint:
    return FixedAxis(robot, part.frame, part.axis, part.direction, **_partition(part))


@true_part.register
def _(part: FixedOrientation, robot: robots.Robot, move: Mover) -> Constraint:
    return FixedOrientation(robot, part.frame, part.target, **_partition(part))


@true_part.register
def _(part: CombinedConstraint, robot: robots.Robot, move: Mover) -> Constraint:
    return CombinedConstraint([true_part(p, robot, move) for p in part.parts], **_partition(part))


def _partition(part: Constraint) -> dict[str, Any]:
    """The nominal constraint's independent joints, branch hint and rank tolerance."""
    return {
        "independent_joints": part.chosen_independent_joints,
        "branch_hint": part.tangent.branch_hint,
        "rank_tolerance": part.tangent.rank_tolerance,
    }


def realise(
    world: World,
    nominal_constraint: Constraint,
    folder: str | Path | None = None,
    *,
    q: np.ndarray | None = None,
    friction: JointFriction | None = None,
) -> TrueWorld:
    """The plant's own arm and constraint for ``world`` (module docstring).

    Args:
        world: the world.
        nominal_constraint: the controller's constraint (its arm must come from a URDF file:
            :func:`robots.load`): surfaces on a point, orientations, or a
            :class:`~constraints.CombinedConstraint` of them (the module docstring).
        folder: where ``plant.urdf`` is written (an existing or new folder, e.g. a run's output
            folder); a temporary folder, removed when the interpreter exits, when None.
        q: a configuration of the nominal arm (nq,) whose constrained point is the tool's
            contact point, where a curved surface's normal is taken for its offset (a
            scenario's start q0); needed only to move a sphere, a cylinder or an implicit
            surface.
        friction: the nominal joint friction (the scenario's [plant] friction), kept where the
            world gives none.

    Raises:
        WorldError: a value the arm or the surfaces cannot take (a list of the wrong length, a
            tilted sphere, a curved surface moved without q, "urdf" limits the URDF lacks).
        RobotError: the perturbed URDF does not load (the message names the file).
    """
    robot = nominal_constraint.robot
    read = surfaces_of(nominal_constraint)
    drawn = world.draw(robot.nv, len(read), robot.name)
    arm = perturbed_urdf(
        robot,
        drawn,
        nominal_friction=friction,
        explicit_lengths=isinstance(world.arm.length_offset, tuple),
        tool=world.tool,
        frame=constraint_frame(nominal_constraint),
    )
    if folder is None:
        target = Path(tempfile.mkdtemp(prefix="hybridctl-world-"))
        _TEMPORARY.append(str(target))
    else:
        target = Path(folder)
        target.mkdir(parents=True, exist_ok=True)
    path = target / PLANT_URDF
    path.write_text(arm.urdf_text)
    true_robot = robots.load(
        path,
        ee_frame=robot.ee_frame,
        gravity=robot.gravity.tolist(),
        locked_joints=robot.locked_joints,
    )
    start = None if q is None else robot.check_configuration(q)
    surfaces = {
        _key(surface): moved_surface(
            surface,
            float(arm.drawn.surface_offset[i]),
            float(arm.drawn.tilt[i]),
            tilt_axis=world.surface.tilt_axis,
            anchor=None if start is None else _contact_point(part, start),
            index=i,
        )
        for i, (surface, part) in enumerate(read)
    }
    constraint = true_part(nominal_constraint, true_robot, lambda s: surfaces[_key(s)])
    logger.info("true world: %s written, %d surface(s)", path, len(surfaces))
    return TrueWorld(
        true_robot,
        constraint,
        arm.friction,
        arm.urdf_text,
        arm.drawn,
        path,
        _torque_limit(world, true_robot),
        world,
    )
