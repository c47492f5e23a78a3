"""The values a world table holds: the one distribution type (a study's too), per-item values, the
world's sections, their one-line errors and their plausible-band warnings.

A per-link, per-joint or per-surface value is a number (for every item), a list (one per item),
or a :class:`Distribution` drawn per item; see :mod:`hybridctl.world.spec`. Each key declares its
range and its plausible band once, as the :class:`~hybridctl.validation.Quantity` of its field
(:func:`~hybridctl.validation.number`, :func:`per_item`): a value out of the range is refused, one
out of the band is logged as a warning (this module's logger, once per key, when the world is
built), and docs/worlds.md § Ranges tabulates both.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar, Literal, TypeAlias

import numpy as np
from pydantic import AfterValidator, AliasChoices, Field, model_serializer, model_validator

from hybridctl.studies.exceptions import StudyError
from hybridctl.validation import (
    Expect,
    Fault,
    Quantity,
    Record,
    Refused,
    expect_of,
    number_text,
)
from hybridctl.validation import per_item as _numbers
from hybridctl.world.exceptions import WorldError

__all__ = ["Distribution", "DistributionError", "LogUniform", "Normal", "PerItem", "Uniform"]

logger = logging.getLogger(__name__)


# ---------------------------------------------------------------------------- distributions
class DistributionError(WorldError, StudyError):
    """A distribution that cannot be drawn from: refused alike by a world and by a study."""


PARAMETERS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "log-uniform": ("low", "high"),
    "integer": ("low", "high"),
}
"""The distributions, and the parameters of each."""

_TAGS = ("kind", "dist", "distribution")
_FINITE = Annotated[float, Field(allow_inf_nan=False), Expect("a finite number")]


class Distribution(Record):
    """A value drawn at random: ``uniform`` on [low, high], ``normal`` (mean, std),
    ``log-uniform`` (log x uniform on [log low, log high]) or ``integer`` (each integer of low,
    …, high equally likely: a count such as a latency in samples), through the frozen
    distribution of :mod:`scipy.stats` (:attr:`frozen`).

    A world writes it ``{dist = "uniform", low, high}``, a study's axis ``{distribution =
    "uniform", low, high, seed}``. The rule is scipy's: a distribution spreads, std > 0 and
    low < high (0 < low for log-uniform, whole bounds for integer). scipy.stats refuses a
    degenerate one (its support is NaN); a value that never varies is a number, which every key
    that takes a distribution takes; and a study builds its scenario at both bounds.

    Attributes:
        kind: ``"uniform"``, ``"normal"``, ``"log-uniform"`` or ``"integer"``.
        low, high: bounds (uniform, log-uniform, integer).
        mean, std: moments (normal).
        seed: a study axis's own seed (default: derived from the study's seed and the key path);
            a world draws with its own seed.
    """

    kind: Literal["uniform", "normal", "log-uniform", "integer"] = Field(
        validation_alias=AliasChoices(*_TAGS)
    )
    low: _FINITE | None = None
    high: _FINITE | None = None
    mean: _FINITE | None = None
    std: _FINITE | None = None
    seed: Annotated[int, Field(ge=0), Expect("an integer ≥ 0")] | None = None

    @model_validator(mode="before")
    @classmethod
    def _parameters_of_its_kind(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data
        tag = next((t for t in _TAGS if t in data), "dist")
        kind = data.get(tag)
        if kind not in PARAMETERS:
            raise Refused(
                f"a distribution needs {tag} = one of {', '.join(PARAMETERS)}; got {dict(data)!r}"
            )
        needed = PARAMETERS[kind]
        given = {k for k, v in data.items() if v is not None} - {tag, "seed"}
        unknown, missing = sorted(given - set(needed)), [k for k in needed if k not in given]
        if unknown or missing:
            raise Refused(
                f"a {kind} distribution takes {', '.join(needed)}; got "
                + (f"unknown {', '.join(unknown)}" if unknown else f"no {', '.join(missing)}")
            )
        return data

    @model_validator(mode="after")
    def _spread(self) -> Distribution:
        first, second = self.parameters()
        if self.kind == "normal" and not second > 0.0:
            raise Refused(f"a normal distribution needs std > 0; got {second:g}")
        if self.kind != "normal" and not first < second:
            raise Refused(f"a {self.kind} distribution needs low < high; got {first:g}, {second:g}")
        if self.kind == "log-uniform" and not first > 0.0:
            raise Refused(f"a log-uniform distribution needs 0 < low; got low = {first:g}")
        if self.kind == "integer" and not (first.is_integer() and second.is_integer()):
            raise Refused(
                f"an integer distribution needs integer bounds; got low = {first:g}, "
                f"high = {second:g}"
            )
        return self

    @classmethod
    def refusal(cls, fault: Fault, data: Mapping[str, Any]) -> Exception:
        """A :class:`DistributionError` (both a WorldError and a StudyError)."""
        if fault.kind in ("message", "error"):
            return DistributionError("", fault.message)
        where = ".".join(str(k) for k in fault.keys)
        return DistributionError("", f"{where} = {fault.value!r}", f"expected {fault.expected}")

    @model_serializer
    def _as_a_world_writes_it(self) -> dict[str, Any]:
        seed = {} if self.seed is None else {"seed": self.seed}
        return {
            "dist": self.kind,
            **dict(zip(PARAMETERS[self.kind], self.parameters(), strict=True)),
            **seed,
        }

    def parameters(self) -> tuple[float, float]:
        """(low, high), or (mean, std) for a normal distribution."""
        first, second = (self.mean, self.std) if self.kind == "normal" else (self.low, self.high)
        return float(first), float(second)  # type: ignore[arg-type]

    @functools.cached_property
    def frozen(self) -> Any:
        """The frozen :mod:`scipy.stats` distribution (imported here: it takes a few tenths of a
        second, and only a drawn world or study needs it)."""
        import scipy.stats

        first, second = self.parameters()
        if self.kind == "uniform":
            return scipy.stats.uniform(first, second - first)
        if self.kind == "normal":
            return scipy.stats.norm(first, second)
        if self.kind == "log-uniform":
            return scipy.stats.loguniform(first, second)
        return scipy.stats.randint(int(first), int(second) + 1)

    def sample(self, rng: np.random.Generator) -> float | int:
        """One draw (an int for an integer distribution)."""
        draw = self.frozen.rvs(random_state=rng)
        return int(draw) if self.kind == "integer" else float(draw)

    def support(self) -> tuple[float, float]:
        """The interval the draws lie in."""
        low, high = self.frozen.support()
        return float(low), float(high)

    def extent(self) -> tuple[float, float]:
        """The interval compared with a plausible band: the support, or for a normal
        distribution mean ± 2σ (95 % of its draws)."""
        if self.kind == "normal":
            mean, std = self.parameters()
            return mean - 2.0 * std, mean + 2.0 * std
        return self.support()

    def representatives(self) -> tuple[float | int, ...]:
        """Values that a study's validation builds the scenario with (the bounds, or the
        mean)."""
        first, second = self.parameters()
        if self.kind == "integer":
            return (int(first), int(second))
        return (first,) if self.kind == "normal" else (first, second)

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description, as a study's axis writes it."""
        values = self.parameters()
        if self.kind == "integer":
            values = tuple(int(v) for v in values)  # type: ignore[assignment]
        seed = {} if self.seed is None else {"seed": self.seed}
        return {
            "distribution": self.kind,
            **dict(zip(PARAMETERS[self.kind], values, strict=True)),
            **seed,
        }


def Uniform(low: float, high: float) -> Distribution:
    """x ~ U(low, high)."""
    return Distribution(kind="uniform", low=low, high=high)


def Normal(mean: float, std: float) -> Distribution:
    """x ~ N(mean, std²)."""
    return Distribution(kind="normal", mean=mean, std=std)


def LogUniform(low: float, high: float) -> Distribution:
    """log x ~ U(log low, log high), 0 < low < high."""
    return Distribution(kind="log-uniform", low=low, high=high)


DISTRIBUTION_WORDS = (
    '{dist = "uniform", low, high}, {dist = "normal", mean, std} or '
    '{dist = "log-uniform", low, high}'
)
"""How a world writes a distribution, in messages."""


# ------------------------------------------------------------------------------ value kinds
def _drawn_within(quantity: Quantity) -> Any:
    """A world's distribution of a key of ``quantity``: a uniform or log-uniform one's support
    lies in the range, a normal one's mean does (each of its draws is checked when drawn)."""

    def check(distribution: Distribution) -> Distribution:
        if distribution.seed is not None:
            raise Refused("a world draws with its own seed ([world] seed): leave seed out")
        if distribution.kind == "normal":
            mean = distribution.parameters()[0]
            if not quantity.admits(mean):
                raise Refused(
                    f"the normal distribution's mean {mean:g} must be {quantity.broken(mean)}"
                )
            return distribution
        low, high = distribution.support()
        broken = quantity.broken(low) or quantity.broken(high)
        if broken:
            raise Refused(f"the distribution's draws [{low:g}, {high:g}] must be {broken}")
        return distribution

    return Annotated[Distribution, AfterValidator(check)]


def per_item(quantity: Quantity, item: str, words: str = "", **also: Any) -> Expect:
    """A world key per link, joint or surface: a number, a list (one per item) or a
    distribution drawn per item, in ``quantity``'s range."""
    listed = f"{quantity.a_number()}, a list of them (one per {item})"
    words = words or f"{listed} or a distribution {DISTRIBUTION_WORDS}"
    return _numbers(quantity, item, words, table=_drawn_within(quantity), **also)


PerItem: TypeAlias = float | tuple[float, ...] | Distribution
"""A number for every item, one number per item, or a distribution drawn per item."""


def _length(value: Any) -> tuple[float, float]:
    length = math.hypot(*value)
    return length, length


def length_within(quantity: Quantity, what: str, words: str = "") -> Expect:
    """A 3-vector whose length lies in ``quantity``'s range [its unit]."""
    words = words or (
        f"{what}: 3 numbers [{quantity.unit}] of length {quantity.text()} (e.g. [0, 0, 0.1])"
    )

    def check(vector: tuple[float, float, float]) -> tuple[float, float, float]:
        length = math.hypot(*vector)
        if not quantity.admits(length):
            raise Refused(
                f"got {list(vector)!r}, of length {length:g} {quantity.unit}, which is not "
                f"{quantity.broken(length)}",
                expected=words,
            )
        return vector

    entry = Annotated[float, Field(allow_inf_nan=False)]
    schema = Annotated[tuple[entry, entry, entry], Field(strict=False), AfterValidator(check)]
    return Expect(words, quantity, _length, schema)


def word_or(quantity: Quantity, word: str) -> Expect:
    """A number in ``quantity``'s range [its unit], or the word ``word``."""
    schema = Annotated[
        Annotated[float, quantity.field()] | Literal[word],  # type: ignore[valid-type]
        Field(union_mode="left_to_right"),
    ]
    return Expect(f'{quantity.a_number()} or "{word}"', quantity, schema=schema)


# --------------------------------------------------------------------------------- sections
class Section(Record):
    """A part of the world: constructed in Python it raises :class:`WorldError` naming the key
    path (``world.arm.mass_scale``)."""

    _path: ClassVar[str] = "world"
    """The key path of the section, for error messages."""
    _extra_keys: ClassVar[tuple[str, ...]] = ()
    """Keys a table of the section takes besides its fields (the world's ``preset``)."""

    @classmethod
    def refusal(cls, fault: Fault, data: Mapping[str, Any]) -> Exception:
        """The :class:`WorldError` of a fault."""
        return world_error(fault, cls, cls._path)


def section_of(model: type[Record], key: str) -> type[Section] | None:
    """The section that the key ``key`` of ``model`` holds, if it is one."""
    field = model.model_fields.get(key)
    annotation = None if field is None else field.annotation
    if isinstance(annotation, type) and issubclass(annotation, Section):
        return annotation
    return None


def quantity_of(model: type[Record], key: str) -> Quantity | None:
    """The :class:`Quantity` (unit, range, plausible band) the key ``key`` of ``model``
    declares."""
    expect = expect_of(model, key)
    return None if expect is None else expect.quantity


def world_error(fault: Fault, model: type[Record], prefix: str) -> Exception:
    """A fault of validating ``model`` (the section at ``prefix``) as a one-line
    :class:`WorldError`: ``<key path>: got <value>, which is not <bound>; expected <what>``."""
    if fault.kind == "error" and fault.error is not None:
        return fault.error
    keys: list[str] = []
    current: type[Record] | None = model
    for part in fault.keys:
        if isinstance(part, int):
            continue
        if current is None or part not in current.model_fields:
            if fault.kind == "unknown":
                keys.append(part)
            break
        keys.append(part)
        current = section_of(current, part)
    path = ".".join([prefix, *keys])
    expected = f"expected {fault.expected}" if fault.expected else ""
    if fault.kind == "unknown":
        table = fault.table
        allowed = sorted([*table.model_fields, *getattr(table, "_extra_keys", ())])
        return WorldError(path, "unknown key", f"allowed: {', '.join(allowed)}")
    if fault.kind == "missing":
        return WorldError(path, "missing", expected)
    if fault.kind == "message":
        return WorldError(path, fault.message, expected)
    problem = f"got {fault.value!r}" + (f", which is not {fault.broken}" if fault.broken else "")
    return WorldError(path, problem, expected)


def _extent(value: Any) -> tuple[float, float] | None:
    """The interval a value covers: a number's own, a list's smallest to largest entry (the
    lengths of a list of vectors), a distribution's :meth:`~Distribution.extent`; None for a
    word or None."""
    if value is None or isinstance(value, str):
        return None
    if isinstance(value, Distribution):
        return value.extent()
    if isinstance(value, tuple):
        if value and isinstance(value[0], tuple):
            value = tuple(math.hypot(*vector) for vector in value)
        numbers = [float(v) for v in value]
        return min(numbers), max(numbers)
    return float(value), float(value)


def implausible(section: Section, path: str) -> list[tuple[str, str]]:
    """The keys of ``section`` (at ``path``) and of the sections it holds that lie outside
    their plausible bands, and what is implausible about each."""
    found = []
    for name in type(section).model_fields:
        value = getattr(section, name)
        if isinstance(value, Section):
            found += implausible(value, f"{path}.{name}")
            continue
        expect = expect_of(type(section), name)
        quantity = None if expect is None else expect.quantity
        extent = None if quantity is None else (expect.extent or _extent)(value)  # type: ignore[union-attr]
        if quantity is None or extent is None or quantity.is_plausible(*extent):
            continue
        low, high = extent
        if isinstance(value, Distribution) and value.kind == "normal":
            shown = f"mean ± 2σ = [{number_text(low)}, {number_text(high)}]"
        elif isinstance(value, Distribution):
            shown = f"draws in [{number_text(low)}, {number_text(high)}]"
        elif low != high:
            shown = f"values in [{number_text(low)}, {number_text(high)}]"
        else:
            shown = number_text(low)
        found.append((f"{path}.{name}", f"{shown} [{quantity.unit}], " + band(quantity)))
    return found


def band(quantity: Quantity, unit: str = "") -> str:
    """``outside the plausible ≤ 1.5 (possible: in [0, 10]; docs/worlds.md § Ranges)``."""
    unit = f" {unit}" if unit else ""
    return (
        f"outside the plausible {quantity.plausible_text()}{unit} (possible: {quantity.text()}"
        f"{unit}; docs/worlds.md § Ranges)"
    )


def merge(model: type[Record], base: dict[str, Any], override: Mapping[str, Any]) -> dict:
    """``base`` with ``override``'s keys: sections merged key by key, values replaced."""
    merged = dict(base)
    for key, value in override.items():
        section = section_of(model, key)
        if section is not None and isinstance(value, Mapping) and isinstance(base.get(key), dict):
            merged[key] = merge(section, base[key], value)
        else:
            merged[key] = value
    return merged
