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
from pathlib import Path
from typing import Annotated, Any, ClassVar

from pydantic import AfterValidator, Field, model_validator

from hybridctl.studies.exceptions import AxisError, StudyError
from hybridctl.studies.keys import Assignment, BaseScenario, get_value, parse_path, plain
from hybridctl.toml_file import UnreadableToml, read_toml
from hybridctl.validation import (
    FLAG,
    Expect,
    Fault,
    Record,
    Refused,
    integer,
    is_integer,
    is_number,
    number,
)
from hybridctl.world.values import PARAMETERS, Distribution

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

DISTRIBUTIONS = tuple(PARAMETERS)
"""The distributions an axis may be sampled from (:class:`~hybridctl.world.values.
Distribution`, the world's too)."""

SHIPPED_STUDIES = {path.stem: path for path in sorted(Path(__file__).parent.glob("*.toml"))}
"""The study (and tuning) files shipped in ``hybridctl/studies/``, by name."""

CHECK_T_END = 0.05
"""Duration [s] of the builds that check a study's keys (they are not simulated)."""
_PYTHON_T_FROM = {"paper": 0.2}
"""The claims window of scenarios built in Python [s] (the paper's: after 0.2 s)."""


def _integer(value: Any, key: str, minimum: int) -> int:
    """``value`` as an int ≥ ``minimum``, or a :class:`StudyError` naming ``key``."""
    if not is_integer(value) or value < minimum:
        raise StudyError(f"{key} must be an integer ≥ {minimum}; got {value!r}")
    return int(value)


def uniform(low: float, high: float, seed: int | None = None) -> Distribution:
    """Uniform on [low, high]."""
    return Distribution(kind="uniform", low=low, high=high, seed=seed)


def normal(mean: float, std: float, seed: int | None = None) -> Distribution:
    """Normal of mean ``mean`` and standard deviation ``std``."""
    return Distribution(kind="normal", mean=mean, std=std, seed=seed)


def log_uniform(low: float, high: float, seed: int | None = None) -> Distribution:
    """log x uniform on [log low, log high] (0 < low < high)."""
    return Distribution(kind="log-uniform", low=low, high=high, seed=seed)


def study_error(fault: Fault, where: str, path: str | None = None) -> Exception:
    """A fault of a study's or a tuning's table (``where``) as one line: an :class:`AxisError`
    for the entry of a key path, else a :class:`StudyError`."""
    if fault.kind == "error" and fault.error is not None:
        return fault.error
    key = ".".join(str(k) for k in fault.keys)
    if fault.kind == "unknown":
        where = f" in {where}" if where else ""
        text = f"unknown key {fault.value}{where}; allowed: {fault.expected}"
    elif fault.kind == "missing":
        text = f"{where} needs '{key}'"
    elif fault.kind == "message":
        text = fault.message
    else:
        text = (
            f"{' '.join(filter(None, (where, key)))} = {fault.value!r}: expected {fault.expected}"
        )
        text = text.strip()
    return StudyError(text) if path is None else AxisError(path, text)


def key_path(text: str) -> str:
    """A study's key path, checked (:func:`~hybridctl.studies.keys.parse_path`)."""
    parse_path(text)
    return text


KeyPath = Annotated[str, AfterValidator(key_path)]


def _distinct(values: tuple[Any, ...]) -> tuple[Any, ...]:
    values = tuple(plain(v) for v in values)
    if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
        raise Refused(f"the values repeat: {list(values)!r} (use repeats)")
    return values


class Axis(Record):
    """One varied key: a list of values (a grid axis) or a distribution (a sampled axis).

    Attributes:
        path: dotted key path into the scenario (:mod:`hybridctl.studies.keys`).
        values: the grid's values.
        distribution: what a sampled axis draws from.
        scale: True when each value multiplies the scenario's own value (a number or each
            entry of a list) instead of replacing it.
    """

    path: KeyPath
    values: (
        Annotated[
            tuple[Any, ...],
            Field(strict=False, min_length=1),
            AfterValidator(_distinct),
            Expect("a non-empty list of values"),
        ]
        | None
    ) = None
    distribution: Distribution | None = None
    scale: Annotated[bool, FLAG] = False

    @model_validator(mode="after")
    def _values_or_distribution(self) -> Axis:
        if (self.values is None) == (self.distribution is None):
            raise Refused("an axis has either a list of values or a distribution")
        return self

    @classmethod
    def refusal(cls, fault: Fault, data: Mapping[str, Any]) -> Exception:
        """An :class:`AxisError` naming the axis's path."""
        return study_error(fault, "", str(data.get("path")))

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
        if all(is_number(v) for v in values):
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


def _paths(fixed: dict[str, Any]) -> dict[str, Any]:
    fixed = {str(path): plain(value) for path, value in fixed.items()}
    for path in fixed:
        parse_path(path)
    return fixed


class Study(Record):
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

    name: Annotated[str, Field(pattern=r"\S"), Expect("a non-empty string")]
    scenario: Annotated[str, Field(min_length=1), Expect("a scenario name or path")]
    axes: Annotated[tuple[Axis, ...], Field(strict=False)] = ()
    samples: Annotated[int, integer("-", ge=1)] = 1
    repeats: Annotated[int, integer("-", ge=1)] = 1
    seed: Annotated[int, integer("-", ge=0)] = 0
    fixed: Annotated[
        dict[str, Any], Field(strict=False), AfterValidator(_paths), Expect("a table of key paths")
    ] = Field(default_factory=dict)
    t_from: Annotated[float, number("s", ge=0.0)] | None = None
    claims: Annotated[bool, FLAG] = True
    description: str = ""
    source: Annotated[Path, Field(strict=False)] | None = None

    KEYS: ClassVar[tuple[str, ...]] = (
        "axes", "claims", "description", "name", "repeats", "samples", "scenario", "seed",
        "set", "t_from",
    )  # fmt: skip
    """The keys of a study file's ``[study]`` table (``set`` is :attr:`fixed`)."""

    @model_validator(mode="after")
    def _each_key_once(self) -> Study:
        paths = [axis.path for axis in self.axes]
        for path in paths:
            if paths.count(path) > 1:
                raise AxisError(path, "is varied by two axes")
            if path in self.fixed:
                raise AxisError(path, "is both varied (an axis) and fixed ([study.set])")
        if self.samples > 1 and not any(axis.distribution is not None for axis in self.axes):
            raise Refused(
                f"[study] samples = {self.samples} needs an axis with a distribution "
                "(to run the same trials again, use repeats)"
            )
        return self

    @classmethod
    def refusal(cls, fault: Fault, data: Mapping[str, Any]) -> Exception:
        """A :class:`StudyError` (an :class:`AxisError` for an axis) naming the key."""
        if fault.kind == "unknown":
            fault = fault._replace(expected=", ".join(cls.KEYS))
        return study_error(fault, "[study]")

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
        return Axis(path=path, values=tuple(entry))
    if not isinstance(entry, Mapping) or not {"values", "distribution"} & set(entry):
        raise AxisError(
            path,
            f"an axis is a list of values or a table with values or a distribution; got {entry!r}",
        )
    entry = dict(entry)
    scale = entry.pop("scale", False)
    if "values" in entry:
        return Axis(path=path, scale=scale, **entry)
    return Axis(path=path, distribution=entry, scale=scale)


def study_from_mapping(mapping: Mapping[str, Any], source: Path | None = None) -> Study:
    """A study from the ``[study]`` table of a parsed study file."""
    table = mapping.get("study")
    if not isinstance(table, Mapping):
        raise StudyError("a study file needs a [study] table (name, scenario, axes …)")
    data = dict(table)
    fixed, axes = data.pop("set", {}), data.pop("axes", {})
    for key, value in (("set", fixed), ("axes", axes)):
        if not isinstance(value, Mapping):
            raise StudyError(f"[study.{key}] must be a table; got {value!r}")
    for key in sorted({"fixed", "source"} & set(data)):  # fields that a file does not set
        raise StudyError(f"unknown key {key} in [study]; allowed: {', '.join(Study.KEYS)}")
    return Study(
        **data,
        axes=tuple(axis_from_entry(p, e) for p, e in _flatten_axes(axes).items()),
        fixed=_flatten_settings(fixed),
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
