"""Simulation: one loop (:func:`simulate`), the step protocol (:mod:`.steppers`), the compiled
step (:mod:`.compiled_step`), the log (:mod:`.log`) and divergence (:mod:`.divergence`)."""

from hybridctl.simulation.log import SimulationLog, StepRecord
from hybridctl.simulation.loop import Observer, RunSetup, simulate

__all__ = ["Observer", "RunSetup", "SimulationLog", "StepRecord", "simulate"]
