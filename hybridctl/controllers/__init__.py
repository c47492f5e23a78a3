"""Controllers: the paper's FNN sliding-mode law and named baselines on one interface."""

from hybridctl.controllers.base import Command, CompiledLaw, Controller, ControllerInput
from hybridctl.controllers.computed_torque import ComputedTorqueController
from hybridctl.controllers.fnn_smc import FNNSlidingModeController, SlidingModeController
from hybridctl.controllers.fnn_smc_pi import FNNSlidingModePIController, FNNSMCPIGains
from hybridctl.controllers.fnn_smc_sampled import SampledSMCController, SampledSMCGains
from hybridctl.controllers.force_loop import ForceLoopGains
from hybridctl.controllers.gains import ComputedTorqueGains, FNNSMCGains
from hybridctl.controllers.hybrid_position_force import HybridPositionForceController
from hybridctl.controllers.impedance import ImpedanceController
from hybridctl.controllers.open_loop import OpenLoopController
from hybridctl.controllers.parallel_force import ParallelForceController
from hybridctl.controllers.task_space import TaskSpaceGains

__all__ = [
    "Command",
    "CompiledLaw",
    "ComputedTorqueController",
    "ComputedTorqueGains",
    "Controller",
    "ControllerInput",
    "FNNSMCGains",
    "FNNSMCPIGains",
    "FNNSlidingModeController",
    "FNNSlidingModePIController",
    "ForceLoopGains",
    "HybridPositionForceController",
    "ImpedanceController",
    "OpenLoopController",
    "ParallelForceController",
    "SampledSMCController",
    "SampledSMCGains",
    "SlidingModeController",
    "TaskSpaceGains",
]
