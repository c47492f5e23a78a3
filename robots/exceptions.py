"""Errors raised by the robot layer, and the base class of every error of the library.

All three packages (``robots``, ``constraints``, ``hybridctl``) raise subclasses of
:class:`HybridControlError`, so that a caller can catch the library's errors in one clause.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "FrameNotFound",
    "HybridControlError",
    "InvalidStateError",
    "JointNotFound",
    "MalformedURDF",
    "RobotError",
    "RobotModelNotFound",
    "URDFNotFound",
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
    """A URDF file exists but cannot be parsed into a kinematic tree."""

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"the URDF '{path}' could not be parsed: {reason}")


class RobotModelNotFound(RobotError, KeyError):
    """A model name is neither a shipped model, nor an example-robot-data model, nor a file."""

    def __init__(self, name: str, known: Iterable[str]) -> None:
        self.name = name
        self.known = sorted(known)
        super().__init__(
            f"unknown robot model '{name}'; known names: {', '.join(self.known)} "
            "(or give the path of a URDF file)"
        )

    def __str__(self) -> str:
        return str(self.args[0])


class FrameNotFound(RobotError, KeyError):
    """A frame name does not exist in the robot model."""

    def __init__(self, frame: str, frames: Iterable[str]) -> None:
        self.frame = frame
        self.frames = list(frames)
        super().__init__(
            f"frame '{frame}' does not exist in the model; its frames are: {', '.join(self.frames)}"
        )

    def __str__(self) -> str:
        return str(self.args[0])


class InvalidStateError(RobotError, ValueError):
    """A configuration, velocity or acceleration has the wrong shape or non-finite entries."""


class JointNotFound(RobotError, KeyError):
    """A joint name does not exist in the robot model."""

    def __init__(self, joint: str, joints: Iterable[str]) -> None:
        self.joint = joint
        self.joints = list(joints)
        super().__init__(
            f"joint '{joint}' does not exist in the model; its joints are: {', '.join(self.joints)}"
        )

    def __str__(self) -> str:
        return str(self.args[0])
