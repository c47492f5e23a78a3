"""Shipped scenarios: the paper's case and arms on surfaces, by name or from a TOML file."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from hybridctl.exceptions import ScenarioError
from hybridctl.scenarios.base import Claim, Scenario
from hybridctl.scenarios.paper import paper_claims, paper_scenario

__all__ = [
    "SCENARIOS",
    "SCENARIO_FILES",
    "Claim",
    "Scenario",
    "build_scenario",
    "get_scenario",
    "load_spec",
    "paper_claims",
    "paper_scenario",
    "scenario_name",
]

_HERE = Path(__file__).resolve().parent

SCENARIO_FILES = {path.stem: path for path in sorted(_HERE.glob("*.toml"))}
"""Shipped scenarios described as TOML files, by name."""


def _from_file(name: str) -> Callable[..., Scenario]:
    return lambda **overrides: _from_spec(SCENARIO_FILES[name], overrides)


def _from_spec(path: str | Path, overrides: dict[str, Any]) -> Scenario:
    from hybridctl.scenarios.spec import build_scenario, load_spec

    return build_scenario(load_spec(path), **overrides)


def __getattr__(name: str) -> Any:
    """``build_scenario`` and ``load_spec``, from :mod:`hybridctl.scenarios.spec`, imported on
    first use (PEP 562): the scenario files' schema and :mod:`hybridctl.world` are slow to
    import (``python -X importtime -c "import hybridctl.scenarios.spec"``), and the paper's
    case does not need them."""
    if name in ("build_scenario", "load_spec"):
        from hybridctl.scenarios import spec

        return getattr(spec, name)
    raise AttributeError(f"module 'hybridctl.scenarios' has no attribute {name!r}")


def _custom_surface(**overrides: Any) -> Scenario:
    from hybridctl.scenarios.custom_surface import custom_surface_scenario

    return custom_surface_scenario(**overrides)


def _paper_push(**overrides: Any) -> Scenario:
    return paper_scenario(push=True, **overrides)


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "paper": paper_scenario,
    "paper-push": _paper_push,
    **{name: _from_file(name) for name in SCENARIO_FILES},
    "custom-surface": _custom_surface,
}
"""Every shipped scenario: name → builder accepting t_end, dt, controller, plant, sensor, world."""


def scenario_name(name_or_path: str) -> str:
    """The name of the scenario :func:`get_scenario` would build, without building it (a
    file's ``name``, read from the file)."""
    if name_or_path in SCENARIOS:
        return name_or_path
    if name_or_path.endswith(".toml") or Path(name_or_path).is_file():
        from hybridctl.scenarios.spec import load_spec

        return str(load_spec(name_or_path)["name"])
    raise _unknown(name_or_path)


def get_scenario(name_or_path: str, **overrides: Any) -> Scenario:
    """A shipped scenario by name, or a scenario TOML file by path (options override it)."""
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if name_or_path in SCENARIOS:
        return SCENARIOS[name_or_path](**overrides)
    if name_or_path.endswith(".toml") or Path(name_or_path).is_file():
        return _from_spec(name_or_path, overrides)
    raise _unknown(name_or_path)


def _unknown(name: str) -> ScenarioError:
    return ScenarioError(
        f"unknown scenario '{name}'; shipped: {', '.join(SCENARIOS)} "
        "(or give the path of a scenario .toml file)"
    )
