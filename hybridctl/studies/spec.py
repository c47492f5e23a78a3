r"""A study: a base scenario, axes over its keys, samples and repeats — in TOML or in Python.

A study file::

    [study]
    name = "paper-controllers"          # required
    description = "…"
    scenario = "paper"                  # required: a shipped name or a scenario .toml path
                                        # (relative to the study file)
    samples = 1                         # Monte Carlo draws of the distribution axes
    repeats = 1                         # runs of each trial with another seed
    seed = 0                            # seeds the draws (an axis may have its own)
    t_from = 0.2                        # [s] start of the metrics' window (default: the
                                        # scenario's claims window, 0.2 s for paper)
    claims = true                       # compute the scenario's claims table per trial

    [study.set]                         # fixed settings of every trial
    "simulation.t_end" = 2.0

    [study.axes]                        # one entry per axis: a list is a grid …
    "controller.name" = ["fnn-smc", "smc", "computed-torque"]
    "simulation.dt" = [1e-4, 5e-4]
    # … a table with a distribution is sampled (uniform, normal, log-uniform, integer) …
    "reference.force" = { distribution = "uniform", low = 5.0, high = 20.0 }
    # … and scale = true multiplies the scenario's own value (a number or a list)
    "controller.k_d" = { distribution = "log-uniform", low = 0.5, high = 2.0, scale = true }

Dotted keys may be written quoted (``"controller.k_d" = …``) or as nested tables; an index
needs quotes (``"controller.k_d[0]" = …``). The trials are the grid (the product of the list
axes) × ``samples`` draws × ``repeats``; draw k of every distribution axis is the same at every
grid point (each controller meets the same sampled worlds). Which key paths exist:
:mod:`hybridctl.studies.keys`.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybridctl.studies.errors import AxisError, StudyError
from hybridctl.studies.keys import Assignment, BaseScenario, get_value, parse_path, plain
from hybridctl.toml_file import UnreadableToml, read_toml

__all__ = [
    "DISTRIBUTIONS",
    "SHIPPED_STUDIES",
    "Axis",
    "Distribution",
    "Study",
    "load_study",
    "log_uniform",
    "normal",
    "read_study_file",
    "study_from_mapping",
    "uniform",
    "validate",
]

DISTRIBUTIONS = ("uniform", "normal", "log-uniform", "integer")
"""The distributions an axis may be sampled from."""

SHIPPED_STUDIES = {path.stem: path for path in sorted(Path(__file__).parent.glob("*.toml"))}
"""The study (and tuning) files shipped in ``hybridctl/studies/``, by name."""

_STUDY_KEYS = {
    "name",
    "description",
    "scenario",
    "samples",
    "repeats",
    "seed",
    "t_from",
    "claims",
    "set",
    "axes",
}
CHECK_T_END = 0.05
"""Duration [s] of the builds that check a study's keys (they are not simulated)."""
_PYTHON_T_FROM = {"paper": 0.2}
"""The claims window of scenarios built in Python [s] (the paper's: after 0.2 s)."""


def _integer(value: Any, key: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise StudyError(f"{key} must be an integer ≥ {minimum}; got {value!r}")
    return int(value)


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        raise StudyError(f"{key} must be a number; got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise StudyError(f"{key} must be finite; got {value!r}")
    return number


@dataclass(frozen=True)
class Distribution:
    """What a sampled axis draws from.

    Attributes:
        kind: ``"uniform"`` on [low, high], ``"normal"`` (mean, std), ``"log-uniform"``
            (log x uniform on [log low, log high], 0 < low) or ``"integer"`` (each integer of
            low, …, high equally likely: a count such as a latency in samples).
        low, high: bounds (uniform, log-uniform, integer).
        mean, std: moments (normal).
        seed: the axis's own seed (default: derived from the study's seed and the key path).
    """

    kind: str
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in DISTRIBUTIONS:
            raise StudyError(
                f"distribution = {self.kind!r} is not known; known: {', '.join(DISTRIBUTIONS)}"
            )
        needed = ("mean", "std") if self.kind == "normal" else ("low", "high")
        unused = ("low", "high") if self.kind == "normal" else ("mean", "std")
        for name in needed:
            if getattr(self, name) is None:
                raise StudyError(f"a {self.kind} distribution needs {' and '.join(needed)}")
            object.__setattr__(self, name, _number(getattr(self, name), f"{self.kind} {name}"))
        for name in unused:
            if getattr(self, name) is not None:
                raise StudyError(
                    f"a {self.kind} distribution takes {' and '.join(needed)}, not {name}"
                )
        if self.seed is not None:
            object.__setattr__(self, "seed", _integer(self.seed, "an axis seed", 0))
        if self.kind == "integer":
            for name in needed:
                value = getattr(self, name)
                if not float(value).is_integer():
                    raise StudyError(
                        f"an integer distribution needs integer bounds; {name} = {value}"
                    )
                object.__setattr__(self, name, int(value))
        if self.kind == "normal":
            if not self.std > 0:  # type: ignore[operator]
                raise StudyError(f"a normal distribution needs std > 0; got {self.std}")
        else:
            if not self.low < self.high:  # type: ignore[operator]
                raise StudyError(
                    f"a {self.kind} distribution needs low < high; got {self.low}, {self.high}"
                )
            if self.kind == "log-uniform" and not self.low > 0:  # type: ignore[operator]
                raise StudyError(f"a log-uniform distribution needs 0 < low; got low = {self.low}")

    def _pair(self) -> tuple[float, float]:
        first, second = (self.mean, self.std) if self.kind == "normal" else (self.low, self.high)
        return float(first), float(second)  # type: ignore[arg-type]

    def sample(self, rng: np.random.Generator) -> float | int:
        """One draw."""
        first, second = self._pair()
        if self.kind == "integer":
            return int(rng.integers(int(first), int(second), endpoint=True))
        if self.kind == "uniform":
            return float(rng.uniform(first, second))
        if self.kind == "normal":
            return float(rng.normal(first, second))
        return float(np.exp(rng.uniform(np.log(first), np.log(second))))

    def representatives(self) -> tuple[float | int, ...]:
        """Values that validation builds the scenario with (the bounds, or the mean)."""
        first, second = self._pair()
        if self.kind == "integer":
            return (int(first), int(second))
        return (first,) if self.kind == "normal" else (first, second)

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {
            k: v
            for k, v in (
                ("distribution", self.kind),
                ("low", self.low),
                ("high", self.high),
                ("mean", self.mean),
                ("std", self.std),
                ("seed", self.seed),
            )
            if v is not None
        }


def uniform(low: float, high: float, seed: int | None = None) -> Distribution:
    """Uniform on [low, high]."""
    return Distribution("uniform", low=low, high=high, seed=seed)


def normal(mean: float, std: float, seed: int | None = None) -> Distribution:
    """Normal of mean ``mean`` and standard deviation ``std``."""
    return Distribution("normal", mean=mean, std=std, seed=seed)


def log_uniform(low: float, high: float, seed: int | None = None) -> Distribution:
    """log x uniform on [log low, log high] (0 < low < high)."""
    return Distribution("log-uniform", low=low, high=high, seed=seed)


@dataclass(frozen=True)
class Axis:
    """One varied key: a list of values (a grid axis) or a distribution (a sampled axis).

    Attributes:
        path: dotted key path into the scenario (:mod:`hybridctl.studies.keys`).
        values: the grid's values.
        distribution: what a sampled axis draws from.
        scale: True when each value multiplies the scenario's own value (a number or each
            entry of a list) instead of replacing it.
    """

    path: str
    values: tuple[Any, ...] | None = None
    distribution: Distribution | None = None
    scale: bool = False

    def __post_init__(self) -> None:
        parse_path(self.path)
        if (self.values is None) == (self.distribution is None):
            raise AxisError(self.path, "an axis has either a list of values or a distribution")
        if self.values is not None:
            if isinstance(self.values, str | bytes) or not isinstance(self.values, Sequence):
                raise AxisError(self.path, f"values must be a list; got {self.values!r}")
            values = tuple(plain(v) for v in self.values)
            if not values:
                raise AxisError(self.path, "the list of values is empty")
            if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
                raise AxisError(self.path, f"the values repeat: {list(values)!r} (use repeats)")
            object.__setattr__(self, "values", values)
        elif not isinstance(self.distribution, Distribution):
            raise AxisError(
                self.path, f"distribution must be a Distribution; got {self.distribution!r}"
            )
        if not isinstance(self.scale, bool):
            raise AxisError(self.path, f"scale must be true or false; got {self.scale!r}")

    @property
    def column(self) -> str:
        """The results table's column: the path, with ``:scale`` for a scale factor."""
        return f"{self.path}:scale" if self.scale else self.path

    @property
    def is_grid(self) -> bool:
        """True for a list of values."""
        return self.values is not None

    def representatives(self) -> tuple[Any, ...]:
        """Values that validation builds the scenario with: every value of a grid of strings
        or lists, the extremes of a grid of numbers, the bounds (or mean) of a distribution."""
        if self.distribution is not None:
            return self.distribution.representatives()
        values = self.values or ()
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            return tuple(dict.fromkeys((min(values), max(values))))
        return values

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        described: dict[str, Any] = (
            {"values": list(self.values)}
            if self.values is not None
            else self.distribution.describe()  # type: ignore[union-attr]
        )
        if self.scale:
            described["scale"] = True
        return described


@dataclass(frozen=True)
class Study:
    """A study: a base scenario, fixed settings, axes, samples and repeats.

    Attributes:
        name: the study's name (its output folder by default).
        scenario: the base scenario, a shipped name or a scenario TOML path.
        axes: the varied keys.
        samples: draws of the distribution axes (1 when there is none).
        repeats: runs of each grid point and draw with another seed (the sensor noise's).
        seed: seeds the draws (an axis's own seed wins) and the repeats' seeds.
        fixed: key path → value set in every trial (``[study.set]``).
        t_from: start of the metrics' window [s] (None: the scenario's claims window).
        claims: compute the scenario's claims table per trial (its dynamics residual costs
            about 15 µs per logged step).
        description: one sentence.
        source: the file the study was read from (relative scenario paths start there).
    """

    name: str
    scenario: str
    axes: tuple[Axis, ...] = ()
    samples: int = 1
    repeats: int = 1
    seed: int = 0
    fixed: dict[str, Any] = field(default_factory=dict)
    t_from: float | None = None
    claims: bool = True
    description: str = ""
    source: Path | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise StudyError(f"[study] name must be a non-empty string; got {self.name!r}")
        if not isinstance(self.scenario, str) or not self.scenario:
            raise StudyError(
                f"[study] scenario must be a scenario name or path; got {self.scenario!r}"
            )
        axes = tuple(self.axes)
        for axis in axes:
            if not isinstance(axis, Axis):
                raise StudyError(f"[study] axes must be Axis objects; got {axis!r}")
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "samples", _integer(self.samples, "[study] samples", 1))
        object.__setattr__(self, "repeats", _integer(self.repeats, "[study] repeats", 1))
        object.__setattr__(self, "seed", _integer(self.seed, "[study] seed", 0))
        if not isinstance(self.claims, bool):
            raise StudyError(f"[study] claims must be true or false; got {self.claims!r}")
        if self.t_from is not None:
            t_from = _number(self.t_from, "[study] t_from")
            if t_from < 0:
                raise StudyError(f"[study] t_from must be ≥ 0 [s]; got {t_from}")
            object.__setattr__(self, "t_from", t_from)
        if not isinstance(self.fixed, Mapping):
            raise StudyError(f"[study.set] must be a table of key paths; got {self.fixed!r}")
        fixed = {str(path): plain(value) for path, value in self.fixed.items()}
        for path in fixed:
            parse_path(path)
        object.__setattr__(self, "fixed", fixed)
        paths = [axis.path for axis in axes]
        for path in paths:
            if paths.count(path) > 1:
                raise AxisError(path, "is varied by two axes")
            if path in fixed:
                raise AxisError(path, "is both varied (an axis) and fixed ([study.set])")
        if self.samples > 1 and not any(axis.distribution is not None for axis in axes):
            raise StudyError(
                f"[study] samples = {self.samples} needs an axis with a distribution "
                "(to run the same trials again, use repeats)"
            )

    @property
    def grid_axes(self) -> tuple[Axis, ...]:
        """The list axes, in order."""
        return tuple(axis for axis in self.axes if axis.is_grid)

    @property
    def sampled_axes(self) -> tuple[Axis, ...]:
        """The distribution axes, in order."""
        return tuple(axis for axis in self.axes if not axis.is_grid)

    def trial_count(self) -> int:
        """Grid points × samples × repeats."""
        return math.prod(len(a.values or ()) for a in self.grid_axes) * self.samples * self.repeats

    def fixed_assignments(self) -> tuple[Assignment, ...]:
        """The fixed settings as assignments."""
        return tuple(Assignment(path, value) for path, value in self.fixed.items())

    def base_scenario(self) -> BaseScenario:
        """The base scenario (its description read from its file, or its builder's keys)."""
        return BaseScenario.resolve(
            self.scenario, None if self.source is None else Path(self.source).parent
        )

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description (what the study file says)."""
        return {
            "name": self.name,
            "description": self.description,
            "scenario": self.scenario,
            "samples": self.samples,
            "repeats": self.repeats,
            "seed": self.seed,
            "t_from": self.t_from,
            "claims": self.claims,
            "set": self.fixed,
            "axes": {axis.path: axis.describe() for axis in self.axes},
        }

    def fingerprint(self, base: BaseScenario) -> str:
        """A hash of what decides the trials' values (not the name or the description)."""
        described = self.describe()
        for key in ("name", "description"):
            described.pop(key)
        described["scenario"] = base.identity()
        text = json.dumps(described, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _flatten_settings(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            flat.update(_flatten_settings(value, path))
        else:
            flat[path] = value
    return flat


def _flatten_axes(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping) and not ({"values", "distribution"} & set(value)):
            flat.update(_flatten_axes(value, path))
        else:
            flat[path] = value
    return flat


def axis_from_entry(path: str, entry: Any) -> Axis:
    """An axis from its TOML entry: a list of values, or a table with ``values`` or
    ``distribution`` (and its parameters), and optionally ``scale``."""
    if isinstance(entry, list):
        return Axis(path, values=tuple(entry))
    if not isinstance(entry, Mapping):
        raise AxisError(
            path,
            f"an axis is a list of values or a table with a distribution; got {entry!r}",
        )
    entry = dict(entry)
    scale = entry.pop("scale", False)
    if "values" in entry:
        values = entry.pop("values")
        if entry:
            raise AxisError(path, f"a list axis takes values and scale; not {', '.join(entry)}")
        if not isinstance(values, list):
            raise AxisError(path, f"values must be a list; got {values!r}")
        return Axis(path, values=tuple(values), scale=scale)
    kind = entry.pop("distribution")
    allowed = {"low", "high", "mean", "std", "seed"}
    unknown = set(entry) - allowed
    if unknown:
        raise AxisError(
            path,
            f"unknown key {', '.join(sorted(unknown))} in the axis; allowed: distribution, "
            f"{', '.join(sorted(allowed))}, scale",
        )
    try:
        distribution = Distribution(kind, **entry)
    except StudyError as error:
        raise AxisError(path, str(error)) from None
    return Axis(path, distribution=distribution, scale=scale)


def study_from_mapping(mapping: Mapping[str, Any], source: Path | None = None) -> Study:
    """A study from the ``[study]`` table of a parsed study file."""
    table = mapping.get("study")
    if not isinstance(table, Mapping):
        raise StudyError("a study file needs a [study] table (name, scenario, axes …)")
    unknown = set(table) - _STUDY_KEYS
    if unknown:
        raise StudyError(
            f"unknown key {', '.join(sorted(unknown))} in [study]; allowed: "
            f"{', '.join(sorted(_STUDY_KEYS))}"
        )
    for key in ("name", "scenario"):
        if key not in table:
            raise StudyError(f"[study] needs a '{key}'")
    fixed = table.get("set", {})
    axes = table.get("axes", {})
    for key, value in (("set", fixed), ("axes", axes)):
        if not isinstance(value, Mapping):
            raise StudyError(f"[study.{key}] must be a table; got {value!r}")
    return Study(
        name=table["name"],
        scenario=table["scenario"],
        axes=tuple(axis_from_entry(p, e) for p, e in _flatten_axes(axes).items()),
        samples=table.get("samples", 1),
        repeats=table.get("repeats", 1),
        seed=table.get("seed", 0),
        fixed=_flatten_settings(fixed),
        t_from=table.get("t_from"),
        claims=table.get("claims", True),
        description=str(table.get("description", "")),
        source=source,
    )


def read_study_file(name_or_path: str | Path) -> tuple[dict[str, Any], Path]:
    """The parsed TOML of a shipped study (by name) or of a study file, and its path."""
    text = str(name_or_path)
    path = SHIPPED_STUDIES.get(text, Path(text))
    if not path.is_file():
        shipped = ", ".join(SHIPPED_STUDIES) or "none"
        raise StudyError(f"no study file at '{text}' (shipped studies: {shipped})")
    try:
        return read_toml(path), path
    except UnreadableToml as error:
        raise StudyError(str(error)) from None


def load_study(name_or_path: str | Path, allowed_tables: Sequence[str] = ("study",)) -> Study:
    """Read a study file (or a shipped study by name); structural checks only (the keys
    against the scenario: :func:`validate`)."""
    mapping, path = read_study_file(name_or_path)
    unknown = set(mapping) - set(allowed_tables)
    if unknown:
        raise StudyError(
            f"unknown table {', '.join(sorted(unknown))} in '{path}'; allowed: "
            f"{', '.join(allowed_tables)}"
        )
    return study_from_mapping(mapping, path)


def default_t_from(base: BaseScenario, fixed: Sequence[Assignment]) -> float:
    """The scenario's claims window [s]: ``claims.t_from`` of a description (1 s when it has
    none), 0.2 s for ``paper``, 1 s for other scenarios built in Python."""
    if base.described:
        claims = base.description(fixed).get("claims") or {}
        return float(claims.get("t_from", 1.0))
    return _PYTHON_T_FROM.get(base.name, 1.0)


def validate(study: Study, base: BaseScenario | None = None) -> tuple[BaseScenario, float]:
    """Check every key path and value of the study against its scenario, before anything runs.

    Each fixed setting and each axis value is checked for its key and type, and the scenario
    is built (not simulated, and for :data:`CHECK_T_END` unless the axis is the duration)
    with the fixed settings, and with each axis at each of its :meth:`Axis.representatives`
    in turn, so that the scenario's own schema judges them.

    Returns:
        The base scenario and the metrics' window start t_from [s].

    Raises:
        AxisError: a key path that the scenario does not have, or a value it cannot take (the
            message names the path).
        StudyError: the fixed settings do not build, or t_from leaves no sample.
    """
    base = study.base_scenario() if base is None else base
    fixed = study.fixed_assignments()
    for assignment in fixed:
        base.check(assignment.path, assignment.value)
    for axis in study.axes:
        for value in axis.representatives():
            base.check(axis.path, value, axis.scale)
    durations = [_duration(base, fixed)]
    try:
        base.build(fixed, t_end=CHECK_T_END)
    except AxisError:
        raise
    except Exception as error:  # any failure to build names the settings
        raise StudyError(f"[study.set] does not build the scenario: {_one_line(error)}") from None
    for axis in study.axes:
        for value in axis.representatives():
            assignments = (*fixed, Assignment(axis.path, value, axis.scale))
            try:
                base.build(
                    assignments, t_end=None if axis.path == "simulation.t_end" else CHECK_T_END
                )
            except AxisError:
                raise
            except Exception as error:
                raise AxisError.not_built(axis.path, value, error) from None
            if axis.path == "simulation.t_end":
                durations.append(_duration(base, assignments))
    t_ends = durations
    t_from = default_t_from(base, fixed) if study.t_from is None else float(study.t_from)
    if t_from >= min(t_ends):
        raise StudyError(
            f"the metrics' window starts at t_from = {t_from:g} s, which leaves nothing of a "
            f"run of t_end = {min(t_ends):g} s: set [study] t_from (and claims.t_from in "
            "[study.set] for a scenario file's claims)"
        )
    return base, t_from


def _duration(base: BaseScenario, assignments: Sequence[Assignment]) -> float:
    """t_end [s] of the scenario with the assignments (built when its description has none)."""
    value = get_value(base.description(assignments), "simulation.t_end")
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return float(base.build(assignments).t_end)


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return text if isinstance(error, StudyError | ValueError) else f"{type(error).__name__}: {text}"
