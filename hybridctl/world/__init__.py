"""The world the plant simulates, beside the model the controller believes (issue 11)."""

from hybridctl.world.errors import ContactSideUnknown, WorldError
from hybridctl.world.sign import (
    SIDE_TOLERANCE,
    multiplier_to_push,
    push_to_multiplier,
    tool_sides,
)

__all__ = [
    "SIDE_TOLERANCE",
    "ContactSideUnknown",
    "WorldError",
    "multiplier_to_push",
    "push_to_multiplier",
    "tool_sides",
]
