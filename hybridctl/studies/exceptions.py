"""Errors of studies and tuning: one base class, subclasses that carry what was wrong."""

from __future__ import annotations

from hybridctl.exceptions import ScenarioError

__all__ = ["AxisError", "StudyError"]


class StudyError(ScenarioError):
    """A study or tuning description is invalid, or its output folder or cluster is unusable.

    A :class:`~hybridctl.exceptions.ScenarioError` (and so a ``HybridControlError``): the
    command line prints it on one line.
    """


class AxisError(StudyError):
    """A key path of a study (an axis, a fixed setting or a tuned parameter) is unknown for the
    base scenario, or one of its values has the wrong type.

    Attributes:
        path: the dotted key path, e.g. ``controller.k_d`` or ``world.arm.mass_scale``.
    """

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        super().__init__(message if message.startswith(f"{path} = ") else f"{path}: {message}")

    @classmethod
    def not_built(cls, path: str, value: object, error: BaseException) -> AxisError:
        """The error of a value the scenario does not build with: the scenario's own one-line
        message where it names the path already, else ``path: = value: message``."""
        text = " ".join(str(error).split())
        return cls(path, text if text.startswith(f"{path} = ") else f"= {value!r}: {text}")
