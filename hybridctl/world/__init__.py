"""The world the plant simulates, beside the model the controller believes.

>>> from hybridctl.world import World
>>> World.preset("realistic").control.rate
1000.0

:class:`World` (:mod:`hybridctl.world.spec`) declares the differences — the true arm's links and
joints, the true surfaces, the contact, the actuators, the sensors, the control rate — with
their units, as data; :mod:`hybridctl.world.presets` names two worlds; :func:`realise` turns a
world and the controller's constraint into the plant's own arm (``plant.urdf``) and surfaces;
:mod:`hybridctl.world.sign` states the contact sign once.
"""

from hybridctl.world.exceptions import WorldError
from hybridctl.world.presets import PRESETS
from hybridctl.world.realise import PLANT_URDF, TrueWorld, realise
from hybridctl.world.sign import (
    SIDE_TOLERANCE,
    multiplier_to_push,
    push_to_multiplier,
    tool_sides,
)
from hybridctl.world.spec import (
    ActuatorSpec,
    ArmSpec,
    ContactSpec,
    ControlSpec,
    DrawnWorld,
    EncoderSpec,
    ForceSensorSpec,
    SensorSpec,
    SurfaceSpec,
    ToolSpec,
    World,
)
from hybridctl.world.values import Distribution, LogUniform, Normal, Uniform

__all__ = [
    "PLANT_URDF",
    "PRESETS",
    "SIDE_TOLERANCE",
    "ActuatorSpec",
    "ArmSpec",
    "ContactSpec",
    "ControlSpec",
    "Distribution",
    "DrawnWorld",
    "EncoderSpec",
    "ForceSensorSpec",
    "LogUniform",
    "Normal",
    "SensorSpec",
    "SurfaceSpec",
    "ToolSpec",
    "TrueWorld",
    "Uniform",
    "World",
    "WorldError",
    "multiplier_to_push",
    "push_to_multiplier",
    "realise",
    "tool_sides",
]
