"""The one registry of names: controllers, plants and sensors, as the command line, the scenario
files, the paper's case and the Python API name them.

Each entry builds its object from the model it belongs to and a table of settings (the keys of a
scenario file's section), so that ``[controller] name = "fnn-smc-bl"`` in a TOML file,
``hybridctl run NAME --controller fnn-smc-bl`` and ``registry.controller("fnn-smc-bl", …)``
build the same thing. Scenarios have their own table, :data:`hybridctl.scenarios.SCENARIOS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from constraints import Constraint
from hybridctl.controllers import (
    ComputedTorqueController,
    ComputedTorqueGains,
    Controller,
    FNNSlidingModeController,
    FNNSMCGains,
    SampledSMCController,
    SampledSMCGains,
)
from hybridctl.controllers.fnn_smc_pi import FNNSlidingModePIController, FNNSMCPIGains
from hybridctl.controllers.hybrid_position_force import HybridPositionForceController
from hybridctl.controllers.impedance import ImpedanceController
from hybridctl.controllers.parallel_force import ParallelForceController
from hybridctl.controllers.task_space import TaskSpaceGains
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hardware import ForceSensor, IdealForceSensor, SampledForceSensor
from hybridctl.plant import CompliantPlant, JointFriction, Plant, RigidPlant
from hybridctl.references import Reference, check_fits

__all__ = [
    "CONTROLLERS",
    "DEFAULT_CONTROLLER",
    "PLANTS",
    "SENSORS",
    "ControllerEntry",
    "controller",
    "plant",
    "sensor",
]


@dataclass(frozen=True)
class ControllerEntry:
    """A named controller: its gains' type, the defaults that differ from that type's, and how
    it is built."""

    gains: type
    """The frozen dataclass of its gains (its fields are the keys a scenario file may set)."""
    build: Callable[[Constraint, Reference, Any], Controller]
    """``build(constraint, reference, gains)``."""
    description: str
    """One line for listings."""
    defaults: Mapping[str, Any] = None  # type: ignore[assignment]
    """Gains that differ from the type's defaults (None: none)."""

    @property
    def keys(self) -> set[str]:
        """The gain names a scenario file may give."""
        return {f.name for f in fields(self.gains)}

    def make_gains(self, table: Mapping[str, Any]) -> Any:
        """The gains from a table of settings (lists become tuples), over this entry's defaults."""
        values = {**(self.defaults or {}), **{k: _tuple(v) for k, v in table.items()}}
        return self.gains(**values)


def _tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _fnn_smc(name: str, use_fnn: bool) -> Callable[[Constraint, Reference, Any], Controller]:
    def build(constraint: Constraint, reference: Reference, gains: Any) -> Controller:
        return FNNSlidingModeController(constraint, reference, gains, use_fnn=use_fnn, name=name)

    return build


DEFAULT_CONTROLLER = "fnn-smc-sampled"
"""The law of a scenario that names none: the library's sampled-data FNN sliding-mode law, its
gains sized for the arm, the reference and the run (``fnn-smc`` is the paper's law as printed)."""

CONTROLLERS: dict[str, ControllerEntry] = {
    "fnn-smc": ControllerEntry(
        FNNSMCGains,
        _fnn_smc("fnn-smc", True),
        "the paper's FNN sliding-mode law as printed (sign switching)",
    ),
    "fnn-smc-bl": ControllerEntry(
        FNNSMCGains,
        _fnn_smc("fnn-smc-bl", True),
        "the paper's law with a boundary layer of 0.05 rad/s instead of sign(σ)",
        {"switching": "boundary-layer", "boundary_layer": 0.05},
    ),
    "smc": ControllerEntry(
        FNNSMCGains, _fnn_smc("smc", False), "the same sliding-mode law without the FNN"
    ),
    "computed-torque": ControllerEntry(
        ComputedTorqueGains,
        ComputedTorqueController,
        "reduced-order computed torque with force feedforward and feedback",
    ),
    "fnn-smc-pi": ControllerEntry(
        FNNSMCPIGains,
        FNNSlidingModePIController,
        "the paper's law with a filtered PI force loop on the measured force (boundary layer)",
        {"switching": "boundary-layer", "boundary_layer": 0.05},
    ),
    "fnn-smc-sampled": ControllerEntry(
        SampledSMCGains,
        lambda constraint, reference, gains: SampledSMCController(constraint, reference, gains),
        "reduced-order FNN sliding mode for sampled data: nominal model, FNN on (q_a, q̇_a), "
        "force channel that keeps contact",
    ),
    "smc-sampled": ControllerEntry(
        SampledSMCGains,
        lambda constraint, reference, gains: SampledSMCController(
            constraint, reference, gains, use_fnn=False
        ),
        "fnn-smc-sampled without its FNN (the ablation)",
    ),
    "hybrid-rc": ControllerEntry(
        TaskSpaceGains,
        HybridPositionForceController,
        "Raibert-Craig hybrid position/force (selection matrices, inverse dynamics, force PI)",
    ),
    "parallel-cs": ControllerEntry(
        TaskSpaceGains,
        ParallelForceController,
        "Chiaverini-Sciavicco parallel force/position with integral force action",
    ),
    "impedance": ControllerEntry(
        TaskSpaceGains,
        ImpedanceController,
        "Hogan task-space impedance with Seraji-Colbaugh force tracking",
    ),
}
"""Every named controller."""


def controller(
    name: str, constraint: Constraint, reference: Reference, gains: Mapping[str, Any] | None = None
) -> Controller:
    """The controller ``name`` on the controller's own constraint model, with these gains."""
    entry = _entry(CONTROLLERS, name, "controller")
    unknown = set(gains or {}) - entry.keys
    if unknown:
        raise InvalidParameterError(
            f"controller {name!r} has no gain {', '.join(sorted(unknown))}; its gains: "
            f"{', '.join(sorted(entry.keys))}"
        )
    check_fits(reference, constraint)
    return entry.build(constraint, reference, entry.make_gains(gains or {}))


PLANTS: dict[str, str] = {
    "rigid": "rigid bilateral constraint, λ the exact multiplier (formulation, baumgarte)",
    "compliant": "spring-damper contact (stiffness [N/m], damping [N·s/m])",
    "mujoco": "MuJoCo's soft unilateral contact (tool_radius [m], contact, solid_sides; "
    "pip install 'hybridctl[mujoco]')",
}
"""Every named plant, with its settings."""

_PLANT_KEYS = {
    "rigid": {"formulation", "baumgarte"},
    "compliant": {"stiffness", "damping"},
    "mujoco": {"tool_radius", "contact", "solid_sides", "dt"},
}


def plant(
    name: str,
    constraint: Constraint,
    friction: JointFriction | None = None,
    disturbance: Any = None,
    settings: Mapping[str, Any] | None = None,
) -> Plant:
    """The plant ``name`` holding the arm on ``constraint``, with these settings."""
    _entry(PLANTS, name, "plant")
    settings = dict(settings or {})
    unknown = set(settings) - _PLANT_KEYS[name]
    if unknown:
        raise InvalidParameterError(
            f"plant {name!r} has no setting {', '.join(sorted(unknown))}; its settings: "
            f"{', '.join(sorted(_PLANT_KEYS[name]))}"
        )
    if name == "mujoco":
        return _mujoco_plant(constraint, friction, disturbance, settings)
    if name == "rigid":
        return RigidPlant(
            constraint,
            friction,
            disturbance,
            formulation=settings.get("formulation", "kkt"),
            baumgarte=tuple(settings.get("baumgarte", (20.0, 20.0))),
        )
    return CompliantPlant(
        constraint,
        float(settings.get("stiffness", 1e5)),
        settings.get("damping"),
        friction,
        disturbance,
    )


def _mujoco_plant(
    constraint: Constraint, friction: Any, disturbance: Any, settings: Mapping[str, Any]
) -> Plant:
    """MuJoCo as the plant (an optional extra)."""
    try:
        from hybridctl.plant.mujoco import MujocoPlant
        from hybridctl.plant.mujoco_model import ContactParameters
    except ImportError:
        raise InvalidParameterError(
            "plant 'mujoco' needs MuJoCo: pip install 'hybridctl[mujoco]'"
        ) from None
    return MujocoPlant(
        constraint,  # type: ignore[arg-type]
        friction,
        disturbance,
        dt=float(settings.get("dt", 1e-3)),
        tool_radius=float(settings.get("tool_radius", 0.005)),
        contact=ContactParameters(**dict(settings.get("contact", {}))),
        solid_sides=settings.get("solid_sides"),
    )


SENSORS: dict[str, str] = {
    "ideal": "the force loop solved jointly with λ (the paper's algebraic loop)",
    "sampled": "the previous step's λ, with noise [N] and a first-order filter [s]",
}
"""Every named force sensor."""


def sensor(name: str, noise: float = 0.0, filter_time_constant: float = 0.0) -> ForceSensor:
    """The force sensor ``name``."""
    _entry(SENSORS, name, "sensor")
    if name == "ideal":
        return IdealForceSensor()
    return SampledForceSensor(noise, filter_time_constant)


def _entry(table: Mapping[str, Any], name: str, what: str) -> Any:
    if name not in table:
        raise InvalidParameterError(f"unknown {what} {name!r}; known: {', '.join(table)}")
    return table[name]
