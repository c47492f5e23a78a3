"""Hybrid force/position control of constrained arms: controllers, plant, scenarios, reports.

The Meshcat viewer lives in :mod:`hybridctl.viewer` and is not imported here, so that the core
never needs a browser.
"""

from hybridctl.exceptions import InvalidParameterError, ScenarioError, SimulationDiverged

__all__ = ["InvalidParameterError", "ScenarioError", "SimulationDiverged"]
