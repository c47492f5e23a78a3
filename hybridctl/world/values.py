"""The kinds of values a world table holds: distributions, ranges, per-item values, and the
conversion of pydantic's errors into one-line :class:`~hybridctl.world.errors.WorldError`.

A per-link, per-joint or per-surface value is a number (for every item), a list (one per item),
or a distribution drawn per item (:class:`Uniform`, :class:`Normal`, :class:`LogUniform`); see
:mod:`hybridctl.world.spec`.
"""

from __future__ import annotations

import contextvars
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Literal, NamedTuple, TypeAlias

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError, model_validator

from hybridctl.world.errors import WorldError

__all__ = ["Distribution", "LogUniform", "Normal", "PerItem", "Uniform"]


# ------------------------------------------------------------------------------ base model
_DEPTH: contextvars.ContextVar[int] = contextvars.ContextVar("world_spec_depth", default=0)
"""How deep the construction of world sections is nested (see :meth:`_Spec.__init__`)."""


class _Spec(BaseModel):
    """A frozen, strictly keyed part of the world; errors become :class:`WorldError`."""

    model_config = ConfigDict(
        frozen=True, extra="forbid", validate_default=True, use_attribute_docstrings=True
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


def _finite(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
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
class _Domain(NamedTuple):
    """Where a value may lie: lower < x (or ≤ with ``closed``), x ≤ upper."""

    lower: float
    closed: bool
    upper: float

    def admits(self, x: float) -> bool:
        above = x >= self.lower if self.closed else x > self.lower
        return above and x <= self.upper

    def text(self) -> str:
        if self.lower == -math.inf and self.upper == math.inf:
            return "any number"
        low = f"{'≥' if self.closed else '>'} {self.lower:g}"
        return low if self.upper == math.inf else f"in [{self.lower:g}, {self.upper:g}]"


_POSITIVE = _Domain(0.0, False, math.inf)
_NON_NEGATIVE = _Domain(0.0, True, math.inf)
_ANY = _Domain(-math.inf, True, math.inf)
_UNIT_INTERVAL = _Domain(0.0, True, 1.0)

PerItem: TypeAlias = float | tuple[float, ...] | Distribution
"""A number for every item, one number per item, or a distribution drawn per item."""


def _per_item(domain: _Domain, items: str, unit: str, optional: bool = False) -> Any:
    """The validator of a per-link, per-joint or per-surface value in ``domain`` (or None)."""
    expected = (
        f"a number ({domain.text()}) [{unit}], a list of them (one per {items}) or a "
        f"distribution {_DIST_HELP}"
    )

    def check(value: Any) -> Any:
        if value is None and optional:
            return None
        if isinstance(value, Uniform | Normal | LogUniform):
            value = value.model_dump()
        if isinstance(value, Mapping):
            distribution = _distribution(value)
            low, high = distribution.support()
            if not (domain.admits(low) and domain.admits(high)) and not isinstance(
                distribution, Normal
            ):
                raise ValueError(
                    f"the distribution's draws [{low:g}, {high:g}] must be {domain.text()}"
                )
            return distribution
        if isinstance(value, list | tuple):
            if not value:
                raise ValueError(f"an empty list; expected {expected}")
            numbers = tuple(_number(v, domain, expected) for v in value)
            return numbers
        return _number(value, domain, expected)

    return BeforeValidator(check)


def _number(value: Any, domain: _Domain, expected: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"got {value!r}; expected {expected}")
    number = float(value)
    if not math.isfinite(number) or not domain.admits(number):
        raise ValueError(f"got {value!r}, which is not {domain.text()}; expected {expected}")
    return number


def _com_shift(value: Any) -> Any:
    expected = (
        "a length [m] (≥ 0, each link shifted by it in a direction drawn isotropically), a list "
        "of lengths (one per link), a list of 3-vectors (each link's shift in its joint's frame) "
        f"or a distribution of the length {_DIST_HELP}"
    )
    if isinstance(value, list | tuple) and value and isinstance(value[0], list | tuple):
        vectors = []
        for entry in value:
            if not isinstance(entry, list | tuple) or len(entry) != 3:
                raise ValueError(f"got {value!r}; expected {expected}")
            vectors.append(tuple(_number(x, _ANY, expected) for x in entry))
        return tuple(vectors)
    return _per_item(_NON_NEGATIVE, "link", "m").func(value)


def _checked(domain: _Domain, what: str, optional: bool = False) -> Any:
    """The validator of one number in ``domain`` (or None), described as ``what``."""

    def check(value: Any) -> Any:
        if value is None and optional:
            return None
        return _number(value, domain, f"{what} ({domain.text()})")

    return BeforeValidator(check)


def _rate(other: str) -> Any:
    """The validator of a rate [Hz] > 0, or the word ``other``."""

    def check(value: Any) -> Any:
        if value == other:
            return other
        return _number(value, _POSITIVE, f'a rate [Hz] (> 0) or "{other}"')

    return BeforeValidator(check)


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
        if rest and section is not None and key in section.model_fields:  # a section's own
            return WorldError(f"{path}.{key}", rest)  # check names its key
        return WorldError(path, text)
    field = None
    parent = _model_at(model, keys[:-1])
    if parent is not None and keys:
        field = parent.model_fields.get(keys[-1])
    described = " ".join((field.description or "").split()) if field is not None else ""
    problem = f"got {value!r} ({message[0].lower()}{message[1:]})"
    return WorldError(path, problem, f"expected: {described}" if described else "")
