"""Errors of the world model: a world table that is not valid, a world that cannot be realised."""

from __future__ import annotations

from hybridctl.exceptions import ScenarioError

__all__ = ["ContactSideUnknown", "WorldError"]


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


class ContactSideUnknown(ScenarioError):
    """A push is commanded on a surface that the posture's tool point lies on: the side the tool
    is on, and so the direction of the push, is unknown.

    Attributes:
        surface: index of the surface (0-based).
        phi: φ at the posture's tool point [m].
    """

    def __init__(self, where: str, surface: int, phi: float, tolerance: float) -> None:
        self.surface = surface
        self.phi = phi
        super().__init__(
            f"{where}: the posture's tool point lies on surface #{surface + 1} (φ = {phi:.3g} m, "
            f"within {tolerance:g} m), so the side the tool is on, and with it the direction of "
            "the push, is unknown; give a posture whose tool point is off that surface, on the "
            "side the tool works from"
        )
