"""Dotted key paths into a scenario's description, and the base scenario that a study varies.

A key path names one entry of a scenario's TOML description, section by section:
``controller.k_d``, ``reference.force``, ``simulation.dt``, ``plant.friction.viscous``; an index
picks one entry of a list (``controller.k_d[2]``, ``constraint.surfaces[0].radius``). A value
is applied by setting that key in a deep copy of the base scenario's description (tables are
created where missing) and building the scenario from it
(:func:`hybridctl.scenarios.build_scenario`),
so every key is validated by the scenario's own schema. ``controller.name`` is passed as
``build_scenario(controller=...)``, as ``hybridctl run --controller`` does: the described gains
are kept when they belong to the chosen law's family (``fnn-smc``/``smc``), else that law's
defaults are used.

Scenarios built in Python (``paper``, ``custom-surface``) have no description; they take the
key paths that map onto their builder's keyword arguments (:data:`KEYWORD_PATHS`):
``controller.name``, ``plant.kind``, ``simulation.sensor``, ``simulation.t_end``,
``simulation.dt``, and ``plant.stiffness`` for ``paper`` (the compliant wall's stiffness);
``world.*`` paths once the builder takes a ``world`` argument (a nested mapping).

``world.*`` paths (the world model: model–plant mismatch, sensor latency, surface offsets) are
accepted only where the scenario supports a ``[world]`` table.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import inspect
import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from hybridctl.exceptions import ScenarioError
from hybridctl.scenarios.base import Scenario
from hybridctl.studies.exceptions import AxisError, StudyError
from hybridctl.validation import is_number

__all__ = [
    "KEYWORD_PATHS",
    "MISSING",
    "Assignment",
    "BaseScenario",
    "get_value",
    "parse_path",
    "set_value",
]

KEYWORD_PATHS = {
    "controller.name": "controller",
    "plant.kind": "plant",
    "plant.stiffness": "stiffness",
    "simulation.sensor": "sensor",
    "simulation.t_end": "t_end",
    "simulation.dt": "dt",
}
"""Key paths that a scenario built in Python takes, and the builder's keyword for each."""

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)")


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


MISSING: Any = _Missing()
"""What :func:`get_value` returns for a key that the description does not hold."""


class Assignment(NamedTuple):
    """One value given to one key of a scenario."""

    path: str
    """The dotted key path."""
    value: Any
    """The value, or the factor applied to the base value when ``scale``."""
    scale: bool = False
    """True: the key gets ``value ×`` its base value (a number, or each entry of a list)."""


def parse_path(text: Any) -> tuple[str | int, ...]:
    """The keys and list indices of a dotted path (``"controller.k_d[2]"`` → ``("controller",
    "k_d", 2)``).

    Raises:
        AxisError: not a string of keys (letters, digits, ``_``, ``-``) separated by dots, each
            optionally followed by ``[index]``.
    """
    if not isinstance(text, str) or not text:
        raise AxisError(
            repr(text),
            "a key path is a non-empty string such as 'controller.k_d' or 'simulation.dt'",
        )
    parts: list[str | int] = []
    for segment in text.split("."):
        match = _SEGMENT.fullmatch(segment)
        if match is None:
            raise AxisError(
                text,
                f"'{segment}' is not a key (letters, digits, '_' or '-', then optionally [index]); "
                "a key path looks like 'controller.k_d' or 'controller.k_d[0]'",
            )
        parts.append(match.group(1))
        parts.extend(int(index) for index in re.findall(r"\[(\d+)\]", match.group(2)))
    return tuple(parts)


def get_value(mapping: Mapping[str, Any], path: str) -> Any:
    """The value at ``path`` in a nested mapping, or :data:`MISSING`."""
    node: Any = mapping
    for part in parse_path(path):
        if isinstance(part, int):
            if not isinstance(node, list | tuple) or part >= len(node):
                return MISSING
            node = node[part]
        else:
            if not isinstance(node, Mapping) or part not in node:
                return MISSING
            node = node[part]
    return node


def set_value(mapping: dict[str, Any], path: str, value: Any) -> None:
    """Set ``path`` to ``value`` in a nested mapping, in place, creating missing tables.

    Raises:
        AxisError: the path goes through a value that is not a table, or an index is out of
            range of its list.
    """
    parts = parse_path(path)
    node: Any = mapping
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        where = _where(parts[:depth])
        if isinstance(part, int):
            if not isinstance(node, list):
                raise AxisError(path, f"{where} is not a list, so it has no entry [{part}]")
            if part >= len(node):
                raise AxisError(path, f"{where} has {len(node)} entries; [{part}] is out of range")
            if last:
                node[part] = value
            else:
                node = node[part]
            continue
        if not isinstance(node, dict):
            raise AxisError(path, f"{where} is a value ({node!r}), not a table with a key '{part}'")
        if last:
            node[part] = value
        else:
            if part not in node:
                if isinstance(parts[depth + 1], int):
                    raise AxisError(path, f"{_where(parts[: depth + 1])} is not in the scenario")
                node[part] = {}
            node = node[part]


def _where(parts: tuple[str | int, ...]) -> str:
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return f"'{text}'" if text else "the top level"


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, Mapping):
        return "a table"
    return f"a {type(value).__name__}"


def _numbers(value: Any) -> bool:
    return isinstance(value, list | tuple) and bool(value) and all(is_number(v) for v in value)


_TOML_KINDS = {"a boolean", "a number", "a string", "a list", "a table"}


def check_type(path: str, value: Any, base: Any, scale: bool = False) -> None:
    """Raise :class:`AxisError` when ``value`` cannot stand where the scenario has ``base``.

    A number for a number, a string for a string, a list of as many numbers for a list of
    numbers; anything TOML can hold where the scenario has no value yet (the scenario's schema
    decides when it is built). With ``scale``, the value is a number and the base a number or
    a list of numbers.
    """
    if is_number(value) and not math.isfinite(float(value)):
        raise AxisError(path, f"the value must be finite; got {value!r}")
    if scale:
        if not is_number(value):
            raise AxisError(path, f"a scale factor must be a number; got {value!r}")
        if not (is_number(base) or _numbers(base)):
            have = "no value" if base is MISSING else f"{_kind(base)} ({base!r})"
            raise AxisError(
                path,
                f"scale = true multiplies the scenario's value, a number or a list of numbers; "
                f"the scenario has {have} there",
            )
        return
    if base is MISSING:
        if _kind(value) not in _TOML_KINDS:
            raise AxisError(
                path, f"a value must be a number, string, boolean, list or table; got {value!r}"
            )
        return
    if _kind(value) != _kind(base):
        raise AxisError(path, f"expects {_kind(base)} (the scenario has {base!r}); got {value!r}")
    if _numbers(base):
        if not _numbers(value) or len(value) != len(base):
            raise AxisError(
                path,
                f"expects a list of {len(base)} numbers (the scenario has {list(base)!r}); "
                f"got {value!r}",
            )


def plain(value: Any) -> Any:
    """``value`` with numpy scalars and tuples turned into Python numbers and lists."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return value.item()
    return value


def scaled(base: Any, factor: float) -> Any:
    """``factor ×`` a number, or each entry of a list of numbers."""
    if isinstance(base, list | tuple):
        return [float(v) * factor for v in base]
    return float(base) * factor


@dataclass(frozen=True)
class BaseScenario:
    """The scenario a study varies: a description (TOML) or a builder of the shipped ones.

    Attributes:
        name: the shipped name, or the scenario file's path as given.
        spec: the TOML description (None for a scenario built in Python).
        keywords: the builder's keyword arguments (a scenario built in Python).
    """

    name: str
    spec: dict[str, Any] | None = None
    keywords: tuple[str, ...] = ()

    @classmethod
    def resolve(cls, name_or_path: str, relative_to: Path | None = None) -> BaseScenario:
        """A shipped scenario by name, or a scenario TOML file by path (relative paths are
        looked up beside ``relative_to`` first, then from the working folder).

        Raises:
            StudyError: neither a shipped name nor a scenario file.
        """
        from hybridctl.scenarios import SCENARIO_FILES, SCENARIOS, build_scenario, load_spec

        if not isinstance(name_or_path, str) or not name_or_path:
            raise StudyError(
                f"[study] scenario must be a scenario name or path; got {name_or_path!r}"
            )
        if name_or_path in SCENARIO_FILES:
            return cls(name_or_path, load_spec(SCENARIO_FILES[name_or_path]))
        if name_or_path in SCENARIOS:
            builder = SCENARIOS[name_or_path]
            parameters = inspect.signature(builder).parameters
            if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
                parameters = inspect.signature(build_scenario).parameters
            keywords = tuple(
                name
                for name, p in parameters.items()
                if p.kind
                in (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
                and p.default is not inspect.Parameter.empty
            )
            return cls(name_or_path, None, keywords)
        candidates = [Path(name_or_path)]
        if relative_to is not None and not Path(name_or_path).is_absolute():
            candidates.insert(0, relative_to / name_or_path)
        for candidate in candidates:
            if candidate.is_file():
                return cls(name_or_path, load_spec(candidate))
        raise StudyError(
            f"[study] scenario = {name_or_path!r} is neither a shipped scenario "
            f"({', '.join(SCENARIOS)}) nor a scenario .toml file"
        )

    @property
    def described(self) -> bool:
        """True for a scenario described as data (TOML), False for one built in Python."""
        return self.spec is not None

    def identity(self) -> str:
        """The name, and for a description a hash of its content: what a trial's identity
        depends on."""
        if self.spec is None:
            return self.name
        digest = hashlib.sha256(
            json.dumps(plain(self.spec), sort_keys=True, default=str).encode()
        ).hexdigest()
        return f"{self.name}#{digest[:12]}"

    def paths(self) -> tuple[str, ...] | None:
        """The key paths a scenario built in Python takes (None: any path of its schema)."""
        if self.spec is not None:
            return None
        return tuple(p for p, keyword in KEYWORD_PATHS.items() if keyword in self.keywords)

    @functools.cached_property
    def defaults(self) -> dict[str, Any]:
        """The description, or for a scenario built in Python its TOML-equivalent mapping of
        the keys it takes (their default values)."""
        if self.spec is not None:
            return self.spec
        from hybridctl.scenarios import SCENARIOS

        builder = SCENARIOS[self.name]
        parameters = inspect.signature(builder).parameters
        known = {
            name: p.default
            for name, p in parameters.items()
            if p.default is not inspect.Parameter.empty and p.default is not None
        }
        if set(self.keywords) - set(known):  # builder(**overrides), or a default it resolves
            # itself (None: the paper's law by world): read the defaults off a built scenario
            scenario = builder()
            known = {
                "t_end": scenario.t_end,
                "dt": scenario.dt,
                **{k: scenario.settings[k] for k in ("controller", "plant", "sensor")},
                **known,
            }
        mapping: dict[str, Any] = {}
        for path in self.paths() or ():
            keyword = KEYWORD_PATHS[path]
            if keyword in known:
                set_value(mapping, path, plain(known[keyword]))
        return mapping

    def value(self, path: str) -> Any:
        """The base scenario's value at ``path`` (:data:`MISSING` if it has none)."""
        return get_value(self.defaults, path)

    @functools.cached_property
    def supports_world(self) -> bool:
        """Whether the scenario takes a ``[world]`` table (the world model)."""
        if self.spec is None:
            return "world" in self.keywords
        from hybridctl.scenarios import build_scenario

        spec = copy.deepcopy(self.spec)
        spec["world"] = {}
        try:
            build_scenario(spec)
        except ScenarioError as error:
            text = str(error)
            return not ("'world'" in text and "unknown key" in text)
        except Exception:  # the table was taken; something else is wrong
            return True
        return True

    def check(self, path: str, value: Any, scale: bool = False) -> None:
        """Raise :class:`AxisError` unless ``path`` is a key of this scenario that ``value``
        can take (syntax, Python-built scenarios' keys, ``world.*`` support, type)."""
        parse_path(path)
        if path == "world" or path.startswith(("world.", "world[")):
            if not self.supports_world:
                raise AxisError(
                    path,
                    f"the scenario '{self.name}' has no [world] table (the world model: "
                    "model–plant mismatch, sensor latency, surface offsets); world.* keys apply "
                    "to scenarios that support it",
                )
            if self.spec is None:
                return
        else:
            accepted = self.paths()
            if accepted is not None and path not in accepted:
                raise AxisError(
                    path,
                    f"the scenario '{self.name}' is built in Python and takes only "
                    f"{', '.join(sorted(accepted))}"
                    + (" and world.*" if "world" in self.keywords else ""),
                )
        check_type(path, value, self.value(path), scale)

    def resolved(self, assignment: Assignment) -> Any:
        """The value that ``assignment`` gives its key (its factor × the base value when it
        scales)."""
        if assignment.scale:
            return scaled(self.value(assignment.path), float(assignment.value))
        return plain(assignment.value)

    def build(self, assignments: Iterable[Assignment], t_end: float | None = None) -> Scenario:
        """The scenario with each assignment applied, in order (validated by the scenario's
        builder, which raises :class:`~hybridctl.exceptions.ScenarioError`).

        Args:
            assignments: the values.
            t_end: a duration [s] that overrides the scenario's (as ``--t-end`` does); a
                short one makes a build that only checks the keys quick (a task-space
                reference solves its inverse kinematics over the whole duration).
        """
        from hybridctl.scenarios import SCENARIOS, build_scenario

        if self.spec is not None:
            spec = copy.deepcopy(self.spec)
            keywords: dict[str, Any] = {} if t_end is None else {"t_end": t_end}
            for assignment in assignments:
                value = self.resolved(assignment)
                if assignment.path == "controller.name":
                    keywords["controller"] = value
                else:
                    set_value(spec, assignment.path, value)
            return build_scenario(spec, **keywords)
        arguments: dict[str, Any] = {}
        world: dict[str, Any] = {}
        for assignment in assignments:
            value = self.resolved(assignment)
            if assignment.path.startswith("world."):
                set_value(world, assignment.path.removeprefix("world."), value)
            elif assignment.path in KEYWORD_PATHS:
                arguments[KEYWORD_PATHS[assignment.path]] = value
            else:
                raise AxisError(assignment.path, f"the scenario '{self.name}' does not take it")
        if world:
            arguments["world"] = world
        if t_end is not None and "t_end" in self.keywords:
            arguments["t_end"] = t_end
        return SCENARIOS[self.name](**arguments)

    def description(self, assignments: Iterable[Assignment]) -> dict[str, Any]:
        """The TOML description with the assignments applied (a scenario built in Python:
        :attr:`defaults` with them)."""
        spec = copy.deepcopy(self.defaults)
        for assignment in assignments:
            set_value(spec, assignment.path, self.resolved(assignment))
        return spec
