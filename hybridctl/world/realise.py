"""A world made real: the plant's own arm, surfaces and constraint, beside the controller's.

:func:`realise` draws the world's values for the nominal arm and surfaces, writes the perturbed
URDF (``plant.urdf``, :mod:`hybridctl.world.arm`), loads it into a new :class:`~robots.Robot`
(same end-effector frame, gravity and locked joints), moves the surfaces
(:mod:`hybridctl.world.surface`) and builds the plant's :class:`~constraints.SurfaceConstraint`
on them with the nominal constraint's frame, offset, independent joints, branch hint and rank
tolerance. The controller keeps the nominal objects; nothing nominal is modified.
"""

from __future__ import annotations

import atexit
import logging
import shutil
import tempfile
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

import robots
from constraints import SurfaceConstraint
from hybridctl.plant.friction import JointFriction
from hybridctl.world.arm import perturbed_urdf
from hybridctl.world.errors import WorldError
from hybridctl.world.spec import DrawnWorld, World
from hybridctl.world.surface import moved_surface

__all__ = ["PLANT_URDF", "TrueWorld", "realise"]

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
    constraint: SurfaceConstraint
    """The true surfaces on the true arm's constrained point."""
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


def realise(
    world: World,
    nominal_constraint: SurfaceConstraint,
    folder: str | Path | None = None,
    *,
    q: np.ndarray | None = None,
    friction: JointFriction | None = None,
) -> TrueWorld:
    """The plant's own arm and constraint for ``world`` (module docstring).

    Args:
        world: the world.
        nominal_constraint: the controller's constraint (its arm must come from a URDF file:
            :func:`robots.load`).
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
    drawn = world.draw(robot.nv, nominal_constraint.m, robot.name)
    arm = perturbed_urdf(
        robot,
        drawn,
        nominal_friction=friction,
        explicit_lengths=isinstance(world.arm.length_offset, tuple),
        tool=world.tool,
        frame=nominal_constraint.frame,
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
    anchor = None if q is None else nominal_constraint.point(robot.check_configuration(q))
    surfaces = [
        moved_surface(
            surface,
            float(arm.drawn.surface_offset[i]),
            float(arm.drawn.tilt[i]),
            tilt_axis=world.surface.tilt_axis,
            anchor=anchor,
            index=i,
        )
        for i, surface in enumerate(nominal_constraint.surfaces)
    ]
    tangent = nominal_constraint.tangent
    constraint = SurfaceConstraint(
        true_robot,
        surfaces,
        nominal_constraint.frame,
        nominal_constraint.offset,
        independent_joints=(
            list(nominal_constraint.independent_joints) if tangent.is_partitioned else None
        ),
        # the hint the nominal constraint was given (TangentBasis keeps it without an accessor)
        branch_hint=getattr(tangent, "_hint", None),
        rank_tolerance=tangent.rank_tolerance,
    )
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
