"""Errors raised by the robot layer, and the base class of every error of the library.

All three packages (``robots``, ``constraints``, ``hybridctl``) raise subclasses of
:class:`HybridControlError`, so that a caller can catch the library's errors in one clause.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "ContinuousJointIndex",
    "FrameNotFound",
    "HybridControlError",
    "InvalidRobotParameter",
    "InvalidStateError",
    "JointNotFound",
    "MalformedURDF",
    "NotOnUnitCircle",
    "RobotError",
    "RobotModelNotFound",
    "URDFNotFound",
    "UnphysicalURDF",
    "UnsupportedJoint",
]


class HybridControlError(Exception):
    """Base class of every error raised by the library."""


class RobotError(HybridControlError):
    """Base class of the errors raised while loading or evaluating a robot model."""


class URDFNotFound(RobotError, FileNotFoundError):
    """A URDF path does not point to an existing file."""

    def __init__(self, path: str) -> None:
        self.path = path
        super().__init__(
            f"no URDF file at '{path}': give the path of an existing .urdf file, "
            "a shipped model name or an example-robot-data name (see `hybridctl robots`)"
        )


class MalformedURDF(RobotError, ValueError):
    """A URDF file exists but cannot be parsed into a kinematic tree.

    ``reason`` is the parser's own message (lxml's, or urdfdom's, which urdfdom writes to the
    process's standard error and which is captured here).
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"the URDF '{path}' could not be parsed: {reason}")


class UnphysicalURDF(MalformedURDF):
    """A URDF parses, but a number in it belongs to no physical arm.

    Raised by :func:`robots.urdf.read_urdf` for a negative mass, an inertia with a negative
    principal moment, a lower joint limit above the upper one, a negative velocity or effort
    limit, a joint axis of zero length. ``element`` is the link or joint at fault
    (``"link 'l2'"``), ``problem`` what is wrong with its value (``"has mass -1 kg"``), ``valid``
    what would be valid; the message is the three in one line. An inertia no rigid body has but
    the dynamics can use (principal moments that break the triangle inequality, inertia on a
    mass of 0 kg) is described by one too, in :attr:`robots.urdf.URDFInfo.implausible`, which
    :func:`robots.load` logs.
    """

    def __init__(self, path: str, element: str, problem: str, valid: str) -> None:
        self.element = element
        self.problem = problem
        self.valid = valid
        self.path = path
        self.reason = f"{element} {problem}; {valid}"
        # not MalformedURDF.__init__: the file did parse, and the message says so
        ValueError.__init__(self, f"the URDF '{path}' describes no physical arm: {self.reason}")


class _LookupFailure(RobotError, KeyError):
    """A name not found in the robot layer: a :class:`KeyError` whose text is its message as
    given (``KeyError`` would quote it)."""

    def __str__(self) -> str:
        return str(self.args[0])


class RobotModelNotFound(_LookupFailure):
    """A model name is neither a shipped model, nor an example-robot-data model, nor a file."""

    def __init__(self, name: str, known: Iterable[str]) -> None:
        self.name = name
        self.known = sorted(known)
        super().__init__(
            f"unknown robot model '{name}'; known names: {', '.join(self.known)} "
            "(or give the path of a URDF file)"
        )


class FrameNotFound(_LookupFailure):
    """A frame name does not exist in the robot model."""

    def __init__(self, frame: str, frames: Iterable[str]) -> None:
        self.frame = frame
        self.frames = list(frames)
        super().__init__(
            f"frame '{frame}' does not exist in the model; its frames are: {', '.join(self.frames)}"
        )


class InvalidStateError(RobotError, ValueError):
    """A configuration, velocity or acceleration has the wrong shape or non-finite entries."""


class NotOnUnitCircle(InvalidStateError):
    """The (cos θ, sin θ) pair of a continuous joint in a configuration is not a unit vector."""

    def __init__(self, joint: str, pair: tuple[float, float], tolerance: float) -> None:
        self.joint = joint
        self.pair = pair
        self.tolerance = tolerance
        norm = float((pair[0] ** 2 + pair[1] ** 2) ** 0.5)
        super().__init__(
            f"the continuous joint '{joint}' is stored in q as (cos θ, sin θ), a unit vector; "
            f"got ({pair[0]!r}, {pair[1]!r}) of norm {norm:.9g} (tolerance |norm − 1| ≤ "
            f"{tolerance:g}). Build configurations with robot.integrate(robot.neutral(), dq) or "
            "robot.configuration_from_coordinates(angles) instead of writing q by hand"
        )


class ContinuousJointIndex(InvalidStateError):
    """A continuous joint's coordinate was asked for as one entry of q, which it is not."""

    def __init__(self, joint: str, velocity_index: int) -> None:
        self.joint = joint
        self.velocity_index = velocity_index
        super().__init__(
            f"velocity index {velocity_index} belongs to the continuous joint '{joint}', stored "
            "in q as the pair (cos θ, sin θ): its coordinate θ = atan2(sin θ, cos θ) is no single "
            "entry of q. Use robot.coordinates(q) (or constraint.independent_coordinates(q)) "
            "for the angles and robot.coordinate_differences(q_from, q_to) for their differences"
        )


class UnsupportedJoint(RobotError, ValueError):
    """A joint of a kind the library does not control (floating base, planar, mimic…)."""

    def __init__(self, joint: str, kind: str, advice: str) -> None:
        self.joint = joint
        self.kind = kind
        self.advice = advice
        super().__init__(f"joint '{joint}' is {kind}, which hybridctl does not support: {advice}")


class InvalidRobotParameter(RobotError, ValueError):
    """An argument of :func:`robots.load` (gravity, a base folder…) is malformed."""


class JointNotFound(_LookupFailure):
    """A joint name does not exist in the robot model."""

    def __init__(self, joint: str, joints: Iterable[str]) -> None:
        self.joint = joint
        self.joints = list(joints)
        super().__init__(
            f"joint '{joint}' does not exist in the model; its joints are: {', '.join(self.joints)}"
        )
