"""Controllers: the paper's FNN sliding-mode law and named baselines on one interface."""

from hybridctl.controllers.base import Command, Controller, ControllerInput
from hybridctl.controllers.open_loop import OpenLoopController

__all__ = ["Command", "Controller", "ControllerInput", "OpenLoopController"]
