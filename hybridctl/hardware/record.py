"""What stands between the control law and the plant: the force sensor, the joint encoders, the
actuators and the control timing (sampled-data control), one record a run takes."""

from __future__ import annotations

from dataclasses import dataclass, field

from hybridctl.exceptions import InvalidParameterError
from hybridctl.hardware.actuators import ActuatorModel
from hybridctl.hardware.encoders import Encoders
from hybridctl.hardware.sensors import ForceSensor, IdealForceSensor
from hybridctl.hardware.timing import ControlTiming

__all__ = ["Hardware"]


@dataclass(frozen=True)
class Hardware:
    """The sensors, actuators and timing the controller acts through; the defaults are the
    idealised loop (the force of the same instant, exact encoders, no actuator, control at
    every step).

    Attributes:
        sensor: the force sensor; :class:`~hybridctl.hardware.sensors.IdealForceSensor` by
            default (its state is reset at the start of every run).
        encoders: the joint encoders the controller reads q and v through (quantised, noisy,
            the velocity differentiated, :mod:`hybridctl.hardware.encoders`); None: exact.
        actuators: torque limits and lag (:class:`~hybridctl.hardware.actuators.Actuators`, or
            any :class:`~hybridctl.hardware.actuators.ActuatorModel`); None: the commanded
            torque acts as it is.
        control: the control rate and delay (sampled-data control with a zero-order hold);
            control at every step by default.

    Raises:
        InvalidParameterError: actuators or a computation delay with the ideal sensor: it
            solves the force loop algebraically with the torque, which a limit, a lag or a
            delay would break.
    """

    sensor: ForceSensor = field(default_factory=IdealForceSensor)
    encoders: Encoders | None = None
    actuators: ActuatorModel | None = None
    control: ControlTiming = field(default_factory=ControlTiming)

    def __post_init__(self) -> None:
        if self.sensor.kind == "ideal" and (self.actuators is not None or self.control.delay):
            raise InvalidParameterError(
                "the ideal sensor solves the force loop with the torque it produces; torque "
                "limits, an actuator lag or a computation delay need a sampled sensor "
                "(Hardware(sensor=SampledForceSensor(...), ...))"
            )
