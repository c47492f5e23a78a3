"""How a run is simulated: the integrator, the stepper, the limits that stop or refuse a run, and
extra metadata for its result."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hybridctl.exceptions import InvalidParameterError
from hybridctl.integrators import INTEGRATORS
from hybridctl.validation import is_number

__all__ = ["RunLimits", "SimulationOptions"]


@dataclass(frozen=True)
class RunLimits:
    """Where a run counts as diverged, and how far from the constraint it may start.

    Attributes:
        velocity: ‖v‖₂ beyond which the run counts as diverged [rad/s].
        force: ‖λ‖₂ beyond which the run counts as diverged [N] (not applied at steps of rank
            loss, where λ is the regularised multiplier).
        start_tolerance: max |Φ(q0)| [m] and |J_Φ v0| [m/s] accepted for a rigid plant.

    Raises:
        InvalidParameterError: a value that is not a number > 0 (``inf``: no limit).
    """

    velocity: float = 1e3
    force: float = 1e10
    start_tolerance: float = 1e-8

    def __post_init__(self) -> None:
        for name, unit in (("velocity", "rad/s"), ("force", "N"), ("start_tolerance", "m")):
            value = getattr(self, name)
            if not (is_number(value) and value > 0):
                raise InvalidParameterError(
                    f"RunLimits.{name} must be a number > 0 [{unit}] (inf: no limit); got {value!r}"
                )


@dataclass(frozen=True)
class SimulationOptions:
    """How :func:`~hybridctl.simulation.simulate` takes its steps and what it records.

    Attributes:
        integrator: ``"semi-implicit-euler"`` or ``"rk4"`` (object by object).
        stepper: ``"auto"`` (compiled where every component has a compiled form), ``"object"``
            (object by object, always possible) or ``"compiled"`` (the run raises naming the
            component that has no compiled form).
        limits: divergence limits and the start's tolerance (:class:`RunLimits`).
        metadata: extra entries for the result's metadata (e.g. the scenario name).

    Raises:
        InvalidParameterError: an unknown integrator or stepper.
    """

    integrator: str = "semi-implicit-euler"
    stepper: str = "auto"
    limits: RunLimits = RunLimits()
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise InvalidParameterError(
                f"unknown integrator {self.integrator!r}; known: {', '.join(INTEGRATORS)}"
            )
        if self.stepper not in ("auto", "object", "compiled"):
            raise InvalidParameterError(
                f"stepper must be 'auto', 'object' or 'compiled'; got {self.stepper!r}"
            )
