"""Simulation: one loop (:func:`simulate`) and what it takes besides the plant and the law
(:class:`~hybridctl.hardware.Hardware`, :class:`SimulationOptions`, :class:`RunLimits`), the step
protocol (:mod:`.steppers`), the compiled step (:mod:`.compiled_step`), the log (:mod:`.log`) and
divergence (:mod:`.divergence`)."""

from hybridctl.simulation.log import SimulationLog, StepRecord
from hybridctl.simulation.loop import Observer, RunSetup, simulate
from hybridctl.simulation.options import RunLimits, SimulationOptions

__all__ = [
    "Observer",
    "RunLimits",
    "RunSetup",
    "SimulationLog",
    "SimulationOptions",
    "StepRecord",
    "simulate",
]
