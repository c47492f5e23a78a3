"""Controllers: the paper's FNN sliding-mode law and named baselines on one interface."""

from hybridctl.controllers.base import Command, CompiledLaw, Controller, ControllerInput
from hybridctl.controllers.computed_torque import ComputedTorqueController
from hybridctl.controllers.fnn_smc import FNNSlidingModeController, SlidingModeController
from hybridctl.controllers.gains import ComputedTorqueGains, FNNSMCGains
from hybridctl.controllers.open_loop import OpenLoopController

__all__ = [
    "Command",
    "CompiledLaw",
    "ComputedTorqueController",
    "ComputedTorqueGains",
    "Controller",
    "ControllerInput",
    "FNNSMCGains",
    "FNNSlidingModeController",
    "OpenLoopController",
    "SlidingModeController",
]
