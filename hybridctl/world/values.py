"""The kinds of values a world table holds: distributions, ranges, per-item values, and the
conversion of pydantic's errors into one-line :class:`~hybridctl.world.errors.WorldError`.

A per-link, per-joint or per-surface value is a number (for every item), a list (one per item),
or a distribution drawn per item (:class:`Uniform`, :class:`Normal`, :class:`LogUniform`); see
:mod:`hybridctl.world.spec`. Each key declares its range and its plausible band once, as a
:class:`_Key` in its field's annotation: a value out of the range is refused, one out of the
band is logged as a warning (this module's logger), and docs/worlds.md § Ranges tabulates both.
Types are strict: a string or a bool is not a number, and a count refuses 2.5 and 2.0.
"""

from __future__ import annotations

import contextvars
import dataclasses
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Literal, NamedTuple, TypeAlias

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    GetCoreSchemaHandler,
    ValidationError,
    model_validator,
)
from pydantic.fields import FieldInfo
from pydantic_core import core_schema

from hybridctl.world.errors import WorldError

__all__ = ["Distribution", "LogUniform", "Normal", "PerItem", "Uniform"]

logger = logging.getLogger(__name__)


# ------------------------------------------------------------------------------ base model
_DEPTH: contextvars.ContextVar[int] = contextvars.ContextVar("world_spec_depth", default=0)
"""How deep the construction of world sections is nested (see :meth:`_Spec.__init__`)."""

_PREFIX: contextvars.ContextVar[str] = contextvars.ContextVar("world_key_prefix", default="world")
"""The name of the world's table in warnings (``plant.world``: see
:meth:`~hybridctl.world.World.from_table`)."""


class _Spec(BaseModel):
    """A frozen, strictly keyed and strictly typed part of the world; errors become
    :class:`WorldError`, implausible values warnings."""

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        strict=True,
        validate_default=True,
        use_attribute_docstrings=True,
    )
    _path: ClassVar[str] = "world"
    """The key path of the section, for error messages."""

    def __init__(self, **data: Any) -> None:
        # pydantic validates nested sections through their __init__ too: only the outermost
        # call turns its ValidationError (which then locates the key) into a WorldError
        token = _DEPTH.set(_DEPTH.get() + 1)
        try:
            super().__init__(**data)
        except ValidationError as error:
            if _DEPTH.get() > 1:
                raise
            raise _world_error(error, type(self), self._path) from None
        finally:
            _DEPTH.reset(token)
        # here, not in a model validator, which pydantic runs a second time for a nested section
        path = _PREFIX.get() + self._path.removeprefix("world")
        for key, problem in self._implausible():
            logger.warning("%s.%s: %s", path, key, problem)

    def _implausible(self) -> list[tuple[str, str]]:
        """The section's own keys outside their plausible bands, and what is implausible."""
        found = []
        for name, field in type(self).model_fields.items():
            key = _key_of(field)
            problem = "" if key is None else key.warning(getattr(self, name))
            if problem:
                found.append((name, problem))
        return found


def _finite(value: Any, what: str) -> float:
    if not _is_number(value):
        raise ValueError(f"{what} must be a number; got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{what} must be finite; got {value!r}")
    return number


# ---------------------------------------------------------------------------- distributions
class Uniform(_Spec):
    """x ~ U(low, high)."""

    dist: Literal["uniform"] = "uniform"
    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self) -> Uniform:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ValueError(f"a uniform distribution needs finite low ≤ high; got {self.low}, "
                             f"{self.high}")  # fmt: skip
        return self

    def sample(self, rng: np.random.Generator) -> float:
        """One draw."""
        return float(rng.uniform(self.low, self.high))

    def support(self) -> tuple[float, float]:
        """The interval the draws lie in."""
        return self.low, self.high


class Normal(_Spec):
    """x ~ N(mean, std²)."""

    dist: Literal["normal"] = "normal"
    mean: float
    std: float

    @model_validator(mode="after")
    def _spread(self) -> Normal:
        if not (math.isfinite(self.mean) and math.isfinite(self.std) and self.std >= 0.0):
            raise ValueError(f"a normal distribution needs a finite mean and std ≥ 0; got "
                             f"{self.mean}, {self.std}")  # fmt: skip
        return self

    def sample(self, rng: np.random.Generator) -> float:
        """One draw."""
        return float(rng.normal(self.mean, self.std))

    def support(self) -> tuple[float, float]:
        """The interval the draws lie in (the whole line unless std = 0)."""
        if self.std == 0.0:
            return self.mean, self.mean
        return -math.inf, math.inf


class LogUniform(_Spec):
    """log x ~ U(log low, log high), 0 < low ≤ high."""

    dist: Literal["log-uniform"] = "log-uniform"
    low: float
    high: float

    @model_validator(mode="after")
    def _positive(self) -> LogUniform:
        if not (math.isfinite(self.high) and 0.0 < self.low <= self.high):
            raise ValueError(f"a log-uniform distribution needs 0 < low ≤ high; got {self.low}, "
                             f"{self.high}")  # fmt: skip
        return self

    def sample(self, rng: np.random.Generator) -> float:
        """One draw."""
        return float(np.exp(rng.uniform(np.log(self.low), np.log(self.high))))

    def support(self) -> tuple[float, float]:
        """The interval the draws lie in."""
        return self.low, self.high


Distribution: TypeAlias = Uniform | Normal | LogUniform
_DISTRIBUTIONS: dict[str, type[_Spec]] = {
    "uniform": Uniform,
    "normal": Normal,
    "log-uniform": LogUniform,
}
_DIST_HELP = (
    '{dist = "uniform", low, high}, {dist = "normal", mean, std} or '
    '{dist = "log-uniform", low, high}'
)


def _distribution(table: Mapping[str, Any]) -> Distribution:
    kind = table.get("dist")
    if kind not in _DISTRIBUTIONS:
        raise ValueError(
            f"a distribution needs dist = one of {', '.join(_DISTRIBUTIONS)}; got {dict(table)!r}"
        )
    cls = _DISTRIBUTIONS[kind]
    allowed = set(cls.model_fields)
    unknown = sorted(set(table) - allowed)
    missing = sorted(k for k, f in cls.model_fields.items() if f.is_required() and k not in table)
    if unknown or missing:
        raise ValueError(
            f"a {kind} distribution takes {', '.join(sorted(allowed - {'dist'}))}; got "
            + (f"unknown {', '.join(unknown)}" if unknown else f"no {', '.join(missing)}")
        )
    for key in allowed - {"dist"}:
        _finite(table[key], f"{kind} {key}")
    try:
        return cls.model_validate(dict(table))  # type: ignore[return-value]
    except ValidationError as error:
        raise ValueError(str(error.errors()[0]["msg"]).removeprefix("Value error, ")) from None


# ------------------------------------------------------------------------------ value kinds
def _text(x: float) -> str:
    """A bound or a value as the messages and docs/worlds.md write it (``1e6``, ``π/2``)."""
    if x != 0.0 and math.isclose(abs(x), math.pi / 2, rel_tol=1e-12):
        return "π/2" if x > 0 else "-π/2"
    if abs(x) >= 1e4 and math.isfinite(x) and x == 10.0 ** round(math.log10(abs(x))):
        return f"1e{round(math.log10(x))}"  # 1e4, not 10000
    mantissa, exponent, power = f"{x:g}".partition("e")
    return f"{mantissa}e{int(power)}" if exponent else mantissa


class _Domain(NamedTuple):
    """Where a key's value may lie, and where it is plausible.

    The range, lower < x (≤ with ``closed``) ≤ upper, is what is physically possible at all: a
    value beyond it is refused. The plausible band, ``plausible[0] ≤ x ≤ plausible[1]``, is what
    a real arm, surface or sensor has: a value beyond it is taken, with a warning. The ranges
    and the reasons for them are in docs/worlds.md § Ranges.
    """

    lower: float
    closed: bool
    upper: float
    plausible: tuple[float, float] = (-math.inf, math.inf)

    def admits(self, x: float) -> bool:
        above = x >= self.lower if self.closed else x > self.lower
        return above and x <= self.upper

    def broken(self, x: float) -> str:
        """The bound that x breaks (``> 0``, ``≤ 100``, ``finite``); empty where it admits x."""
        if not math.isfinite(x):
            return "finite"
        if not (x >= self.lower if self.closed else x > self.lower):
            return f"{'≥' if self.closed else '>'} {_text(self.lower)}"
        return "" if x <= self.upper else f"≤ {_text(self.upper)}"

    def text(self) -> str:
        if self.lower == -math.inf and self.upper == math.inf:
            return "any number"
        if self.upper == math.inf:
            return f"{'≥' if self.closed else '>'} {_text(self.lower)}"
        if self.lower == -math.inf:
            return f"≤ {_text(self.upper)}"
        opening = "[" if self.closed else "("
        return f"in {opening}{_text(self.lower)}, {_text(self.upper)}]"

    def plausible_text(self) -> str:
        low, high = self.plausible
        if low == -math.inf and high == math.inf:
            return "—"
        if low == -math.inf:
            return f"≤ {_text(high)}"
        return f"≥ {_text(low)}" if high == math.inf else f"[{_text(low)}, {_text(high)}]"

    def is_plausible(self, low: float, high: float) -> bool:
        return self.plausible[0] <= low and high <= self.plausible[1]


_ANY = _Domain(-math.inf, True, math.inf)

PerItem: TypeAlias = float | tuple[float, ...] | Distribution
"""A number for every item, one number per item, or a distribution drawn per item."""


def _extent(value: Any) -> tuple[float, float] | None:
    """The interval a value covers, for the plausibility check: a number's own, a list's
    smallest to largest entry (the lengths of a list of vectors), a uniform or log-uniform
    distribution's support, a normal one's mean ± 2σ (95 % of its draws); None for a word or
    None."""
    if value is None or isinstance(value, str):
        return None
    if isinstance(value, Normal):
        return value.mean - 2.0 * value.std, value.mean + 2.0 * value.std
    if isinstance(value, Uniform | LogUniform):
        return value.support()
    if isinstance(value, tuple):
        if value and isinstance(value[0], tuple):
            value = tuple(math.hypot(*vector) for vector in value)
        numbers = [float(v) for v in value]
        return min(numbers), max(numbers)
    return float(value), float(value)


def _length(value: Any) -> tuple[float, float] | None:
    """The extent of a 3-vector: its length."""
    length = math.hypot(*value)
    return length, length


@dataclasses.dataclass(frozen=True)
class _Key:
    """A world key's check and its range, as the metadata of its field (``Annotated[T, key]``).

    Pydantic runs ``check`` before the type's own validation: it refuses a value of the wrong
    kind (a string, a bool) or out of ``domain``'s range, and returns the value in its type.
    Each section then warns of a value whose ``extent`` leaves the plausible band
    (:meth:`_Spec._implausible`, logged by :meth:`_Spec.__init__`); each draw of a distribution
    is checked against the range when it is drawn (:meth:`~hybridctl.world.World.draw`).
    """

    domain: _Domain
    unit: str
    check: Callable[[Any], Any]
    extent: Callable[[Any], tuple[float, float] | None] = _extent

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        return core_schema.no_info_before_validator_function(self.check, handler(source))

    def warning(self, value: Any) -> str:
        """What is implausible about ``value`` (empty if nothing)."""
        extent = self.extent(value)
        if extent is None or self.domain.is_plausible(*extent):
            return ""
        low, high = extent
        if isinstance(value, Normal):
            shown = f"mean ± 2σ = [{_text(low)}, {_text(high)}]"
        elif isinstance(value, Uniform | LogUniform):
            shown = f"draws in [{_text(low)}, {_text(high)}]"
        elif low != high:
            shown = f"values in [{_text(low)}, {_text(high)}]"
        else:
            shown = _text(low)
        return (
            f"{shown} [{self.unit}], outside the plausible {self.domain.plausible_text()} "
            f"(possible: {self.domain.text()}; docs/worlds.md § Ranges)"
        )


def _key_of(field: FieldInfo | None) -> _Key | None:
    """The :class:`_Key` among a field's metadata, if it has one."""
    if field is None:
        return None
    return next((item for item in field.metadata if isinstance(item, _Key)), None)


def _domain(model: type[BaseModel], name: str) -> _Domain:
    """The range of the key ``name`` of ``model``."""
    key = _key_of(model.model_fields[name])
    if key is None:
        raise TypeError(f"{model.__name__}.{name} declares no range")
    return key.domain


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool | np.bool_) and isinstance(
        value, int | float | np.integer | np.floating
    )


def _number(value: Any, domain: _Domain, expected: str) -> float:
    if not _is_number(value):
        raise ValueError(f"got {value!r}; expected {expected}")
    number = float(value)
    if not domain.admits(number):
        raise ValueError(
            f"got {value!r}, which is not {domain.broken(number)}; expected {expected}"
        )
    return number


def _whole(value: Any, expected: str) -> int:
    """``value`` as an int, refusing bools, floats (2.0 too) and strings."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(f"got {value!r}; expected {expected}")
    return int(value)


def _checked(domain: _Domain, unit: str, what: str, optional: bool = False) -> _Key:
    """The key of one number in ``domain`` [unit] (or None), described as ``what``."""
    expected = f"{what} {domain.text()} [{unit}]"

    def check(value: Any) -> Any:
        if value is None and optional:
            return None
        return _number(value, domain, expected)

    return _Key(domain, unit, check)


def _integer(domain: _Domain, unit: str, what: str, optional: bool = False) -> _Key:
    """The key of one integer in ``domain`` [unit] (or None), described as ``what``."""
    expected = f"{what}: an integer {domain.text()} [{unit}]"

    def check(value: Any) -> Any:
        if value is None and optional:
            return None
        number = _whole(value, expected)
        if not domain.admits(number):
            raise ValueError(
                f"got {value!r}, which is not {domain.broken(number)}; expected {expected}"
            )
        return number

    return _Key(domain, unit, check)


def _per_item(domain: _Domain, items: str, unit: str, optional: bool = False) -> _Key:
    """The key of a per-link, per-joint or per-surface value in ``domain`` [unit] (or None).

    A uniform or log-uniform distribution's support must lie in the range; a normal one's mean
    must, and each of its draws is checked when drawn.
    """
    expected = (
        f"a number {domain.text()} [{unit}], a list of them (one per {items}) or a "
        f"distribution {_DIST_HELP}"
    )

    def check(value: Any) -> Any:
        if value is None and optional:
            return None
        if isinstance(value, Uniform | Normal | LogUniform):
            value = value.model_dump()
        if isinstance(value, Mapping):
            distribution = _distribution(value)
            if isinstance(distribution, Normal):
                if not domain.admits(distribution.mean):
                    raise ValueError(
                        f"the normal distribution's mean {distribution.mean:g} must be "
                        f"{domain.broken(distribution.mean)}; expected {expected}"
                    )
                return distribution
            low, high = distribution.support()
            broken = domain.broken(low) or domain.broken(high)
            if broken:
                raise ValueError(
                    f"the distribution's draws [{low:g}, {high:g}] must be {broken}; expected "
                    f"{expected}"
                )
            return distribution
        if isinstance(value, list | tuple):
            if not value:
                raise ValueError(f"an empty list; expected {expected}")
            return tuple(_number(v, domain, expected) for v in value)
        return _number(value, domain, expected)

    return _Key(domain, unit, check)


def _com_shift(domain: _Domain) -> _Key:
    """The key of the centres of mass' shifts: lengths in ``domain`` [m] (per link), or
    3-vectors whose lengths are in it."""
    expected = (
        f"a length [m] {domain.text()} (each link shifted by it in a direction drawn "
        "isotropically), a list of lengths (one per link), a list of 3-vectors of such lengths "
        f"(each link's shift in its joint's frame) or a distribution of the length {_DIST_HELP}"
    )
    lengths = _per_item(domain, "link", "m").check
    vector = _vector(domain, "m", "each link's shift", expected).check

    def check(value: Any) -> Any:
        if not (isinstance(value, list | tuple) and value and isinstance(value[0], list | tuple)):
            return lengths(value)
        return tuple(vector(entry) for entry in value)

    return _Key(domain, "m", check)


def _vector(domain: _Domain, unit: str, what: str, expected: str = "") -> _Key:
    """The key of a 3-vector whose length is in ``domain`` [unit] (``expected``: what the
    message says the key accepts, the vector's own description by default)."""
    expected = (
        expected or f"{what}: 3 numbers [{unit}] of length {domain.text()} (e.g. [0, 0, 0.1])"
    )

    def check(value: Any) -> Any:
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise ValueError(f"got {value!r}; expected {expected}")
        vector = tuple(_number(v, _ANY, expected) for v in value)
        length = math.hypot(*vector)
        if not domain.admits(length):
            raise ValueError(
                f"got {list(value)!r}, of length {length:g} {unit}, which is not "
                f"{domain.broken(length)}; expected {expected}"
            )
        return vector

    return _Key(domain, unit, check, _length)


def _rate(domain: _Domain, other: str) -> _Key:
    """The key of a rate in ``domain`` [Hz], or the word ``other``."""
    expected = f'a rate {domain.text()} [Hz] or "{other}"'

    def check(value: Any) -> Any:
        if value == other:
            return other
        return _number(value, domain, expected)

    return _Key(domain, "Hz", check)


def _section_model(model: type[BaseModel], key: str) -> type[BaseModel] | None:
    field = model.model_fields.get(key)
    annotation = None if field is None else field.annotation
    if isinstance(annotation, type) and issubclass(annotation, _Spec):
        return annotation
    return None


def _merge(model: type[BaseModel], base: dict[str, Any], override: Mapping[str, Any]) -> dict:
    """``base`` with ``override``'s keys: sections merged key by key, values replaced."""
    merged = dict(base)
    for key, value in override.items():
        section = _section_model(model, key)
        if section is not None and isinstance(value, Mapping) and isinstance(base.get(key), dict):
            merged[key] = _merge(section, base[key], value)
        else:
            merged[key] = value
    return merged


def _model_at(model: type[BaseModel], loc: Sequence[Any]) -> type[BaseModel] | None:
    current: type[BaseModel] | None = model
    for key in loc:
        if current is None or not isinstance(key, str):
            return None
        current = _section_model(current, key)
    return current


def _world_error(error: ValidationError, model: type[BaseModel], prefix: str) -> WorldError:
    """The first of pydantic's errors as one line naming the key path."""
    first = error.errors()[0]
    loc = [part for part in first["loc"] if isinstance(part, str)]
    # pydantic names union members in loc ('function-before[...]', 'literal[...]'): drop them
    keys = []
    current: type[BaseModel] | None = model
    for part in loc:
        if current is not None and part in current.model_fields:
            keys.append(part)
            current = _section_model(current, part)
        elif current is not None and first["type"] == "extra_forbidden":
            keys.append(part)
            break
    path = ".".join([prefix, *keys]) if keys else prefix
    kind, message, value = first["type"], str(first["msg"]), first.get("input")
    if kind == "extra_forbidden":
        owner = _model_at(model, keys[:-1]) or model
        allowed = sorted([*owner.model_fields, *getattr(owner, "_extra_keys", ())])
        return WorldError(path, "unknown key", f"allowed: {', '.join(allowed)}")
    if kind == "literal_error":
        choices = message.removeprefix("Input should be ").replace("'", "").replace(" or ", ", ")
        return WorldError(path, f"got {value!r}", f"allowed: {choices}")
    if kind == "model_type":
        return WorldError(path, f"must be a table; got {value!r}")
    if message.startswith("Value error, "):
        text = message.removeprefix("Value error, ")
        key, _, rest = text.partition(": ")
        section = _model_at(model, keys)
        if rest and section is not None and key.split(".")[0] in section.model_fields:
            return WorldError(f"{path}.{key}", rest)  # a section's own check names its key
        return WorldError(path, text)
    field = None
    parent = _model_at(model, keys[:-1])
    if parent is not None and keys:
        field = parent.model_fields.get(keys[-1])
    declared = _key_of(field)
    described = " ".join((field.description or "").split()) if field is not None else ""
    if declared is not None:  # the range and the unit, as the key declares them
        described = f"a value {declared.domain.text()} [{declared.unit}]: {described}"
    problem = f"got {value!r} ({message[0].lower()}{message[1:]})"
    return WorldError(path, problem, f"expected: {described}" if described else "")
