"""Hybrid force/position control of constrained arms: controllers, plant, scenarios, reports.

Sub-packages: :mod:`hybridctl.controllers`, :mod:`hybridctl.plant`; modules
:mod:`hybridctl.references`, :mod:`hybridctl.simulation`, :mod:`hybridctl.results.result`. The
Meshcat viewer lives in :mod:`hybridctl.viewer` and is not imported here, so that the core never
needs a browser.
"""

# isort: off
import hybridctl.cli.startup  # noqa: F401 - first: Ctrl-C while the command imports is one line
import robots.compile_cache  # noqa: F401 - before any kernel: the kernels' cache folder

# isort: on
from hybridctl.exceptions import (
    InitialStateError,
    InvalidParameterError,
    ScenarioError,
    SimulationDiverged,
    UnsupportedMovingSurface,
)
from hybridctl.hardware import Hardware
from hybridctl.results.result import DynamicsResidual, SimulationResult
from hybridctl.simulation import RunLimits, SimulationOptions, simulate

__all__ = [
    "DynamicsResidual",
    "Hardware",
    "InitialStateError",
    "InvalidParameterError",
    "RunLimits",
    "ScenarioError",
    "SimulationDiverged",
    "SimulationOptions",
    "SimulationResult",
    "UnsupportedMovingSurface",
    "simulate",
]
