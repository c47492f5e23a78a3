"""Errors of the world model: a world table that is not valid, a world that cannot be realised."""

from __future__ import annotations

from hybridctl.exceptions import ScenarioError

__all__ = ["WorldError"]


class WorldError(ScenarioError):
    """A world description is invalid, or cannot be applied to the scenario's arm and surfaces.

    The message is one line, ``<key path>: <what is wrong>; <what would be right>``.

    Attributes:
        path: the dotted key path at fault, e.g. ``world.arm.mass_scale``.
        problem: what is wrong.
        expected: what the key accepts, in words.
    """

    def __init__(self, path: str, problem: str, expected: str = "") -> None:
        self.path = path
        self.problem = problem
        self.expected = expected
        message = f"{path}: {problem}" if path else problem
        super().__init__(f"{message}; {expected}" if expected else message)
