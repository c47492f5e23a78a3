"""What stands between the control law and the plant: the force sensors (:mod:`.sensors`), the
joint encoders (:mod:`.encoders`), the actuators (:mod:`.actuators`), the control timing
(:mod:`.timing`) and the one record a run takes of them (:class:`Hardware`, :mod:`.record`)."""

from hybridctl.hardware.actuators import Actuators
from hybridctl.hardware.encoders import Encoders
from hybridctl.hardware.record import Hardware
from hybridctl.hardware.sensors import (
    ForceSensor,
    IdealForceSensor,
    SampledForceSensor,
    WristForceSensor,
)
from hybridctl.hardware.timing import ControlTiming

__all__ = [
    "Actuators",
    "ControlTiming",
    "Encoders",
    "ForceSensor",
    "Hardware",
    "IdealForceSensor",
    "SampledForceSensor",
    "WristForceSensor",
]
