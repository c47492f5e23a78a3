r"""One way to declare and check a value: pydantic fields with bounds and units, one formatter.

Every validated table of the library (a scenario's sections, a world's, a study's and a tuning's,
a law's gains) is a pydantic model in strict mode: a string or a bool is not a number, a count
refuses 2.0. A number is declared once, with its bounds as ``Field`` bounds (ge, gt, le, lt) and
its unit and plausible band as an :class:`Expect` in the field's metadata::

    radius: Annotated[float, number("m", gt=0.0)]
    force: Annotated[float | tuple[float, ...], per_item(Quantity("N"), "surface")]

A :class:`pydantic.ValidationError` becomes one :class:`Fault` (:func:`fault`): the key path,
the value given, what the key accepts with its unit, and the bound it breaks. Each family turns
it into its own one-line typed error (``ScenarioKeyError``, ``WorldError``, ``StudyError``,
``InvalidParameterError``). A check that pydantic cannot declare (a consistency between keys, a
list of distinct numbers) is a validator that raises :class:`Refused`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal, NamedTuple, Union, get_args, get_origin

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    GetCoreSchemaHandler,
    Tag,
    ValidationError,
)
from pydantic.fields import FieldInfo

from robots.exceptions import HybridControlError

__all__ = [
    "FLAG",
    "Expect",
    "Fault",
    "Quantity",
    "Record",
    "Refused",
    "expect_of",
    "fault",
    "integer",
    "is_integer",
    "is_number",
    "names",
    "number",
    "number_text",
    "one_of",
    "per_item",
    "plain_numbers",
    "text",
    "vector3",
]


def is_number(value: Any) -> bool:
    """True for a real number (``int``, ``float``, numpy's integer and floating scalars), False
    for anything else: a bool, a string (``"20"`` is text, not a number), None, a list."""
    if isinstance(value, bool | np.bool_):
        return False
    return isinstance(value, int | float | np.integer | np.floating)


def is_integer(value: Any) -> bool:
    """True for an ``int`` (numpy's too), False for a bool, a float (2.0 too) or a string."""
    return not isinstance(value, bool | np.bool_) and isinstance(value, int | np.integer)


def number_text(x: float) -> str:
    """A bound or a value as the messages write it (``0.5``, ``1e6``, ``π/2``)."""
    if x != 0.0 and math.isclose(abs(x), math.pi / 2, rel_tol=1e-12):
        return "π/2" if x > 0 else "-π/2"
    if abs(x) >= 1e4 and math.isfinite(x) and x == 10.0 ** round(math.log10(abs(x))):
        return f"1e{round(math.log10(x))}"  # 1e4, not 10000
    mantissa, exponent, power = f"{x:g}".partition("e")
    return f"{mantissa}e{int(power)}" if exponent else mantissa


# ------------------------------------------------------------------------------- numbers
@dataclass(frozen=True)
class Quantity:
    """A number's unit, its range (the bounds of its field) and the band it plausibly lies in.

    The range is what is possible at all: a value beyond it is refused. The plausible band is
    what a real arm, surface or sensor has: a world warns of a value beyond it
    (:mod:`hybridctl.world.values`).
    """

    unit: str
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    plausible: tuple[float, float] = (-math.inf, math.inf)

    def field(self) -> Any:
        """The bounds as a pydantic ``Field``; inf and NaN are refused."""
        return Field(ge=self.ge, gt=self.gt, le=self.le, lt=self.lt, allow_inf_nan=False)

    def admits(self, x: float) -> bool:
        """True when x lies in the range."""
        return not self.broken(x)

    def broken(self, x: float) -> str:
        """The bound that x breaks (``> 0``, ``≤ 100``, ``finite``); empty where it admits x."""
        if not math.isfinite(x):
            return "finite"
        for bound, sign, holds in (
            (self.ge, "≥", lambda b: x >= b),
            (self.gt, ">", lambda b: x > b),
            (self.le, "≤", lambda b: x <= b),
            (self.lt, "<", lambda b: x < b),
        ):
            if bound is not None and not holds(bound):
                return f"{sign} {number_text(bound)}"
        return ""

    def text(self) -> str:
        """The range as docs/worlds.md writes it: ``> 0``, ``≤ 1``, ``in (0, 100]``, ``any
        number``."""
        low = self.ge if self.gt is None else self.gt
        high = self.le if self.lt is None else self.lt
        lower = "" if low is None else number_text(low)
        upper = "" if high is None else number_text(high)
        if lower and upper:
            opening, closing = "[" if self.gt is None else "(", "]" if self.lt is None else ")"
            return f"in {opening}{lower}, {upper}{closing}"
        if lower:
            return f"{'≥' if self.gt is None else '>'} {lower}"
        if upper:
            return f"{'≤' if self.lt is None else '<'} {upper}"
        return "any number"

    def plausible_text(self) -> str:
        """The plausible band (``[0.5, 2]``, ``≤ 0.05``), ``—`` where there is none."""
        low, high = self.plausible
        if low == -math.inf and high == math.inf:
            return "—"
        if low == -math.inf:
            return f"≤ {number_text(high)}"
        if high == math.inf:
            return f"≥ {number_text(low)}"
        return f"[{number_text(low)}, {number_text(high)}]"

    def is_plausible(self, low: float, high: float) -> bool:
        """True when [low, high] lies in the plausible band."""
        return self.plausible[0] <= low and high <= self.plausible[1]

    def a_number(self, noun: str = "number") -> str:
        """What a key of this quantity accepts, in words: ``a finite number > 0 [m]``, ``a
        number in (0, 100] [-]``, ``an integer ≥ 0 [-]``."""
        article, range_ = ("an" if noun[0] in "aeiou" else "a"), self.text()
        if range_ == "any number":
            return f"{article} finite {noun} [{self.unit}]"
        finite = "" if range_.startswith("in ") or noun == "integer" else "finite "
        return f"{article} {finite}{noun} {range_} [{self.unit}]"


@dataclass(frozen=True)
class Expect:
    """What a field accepts: the metadata of its annotation (``Annotated[float, number("m",
    gt=0.0)]``), which :func:`fault` and the world's warnings read.

    Attributes:
        words: what the key accepts, in words, with its unit (an error's "expected").
        quantity: its unit, range and plausible band, for a number (or numbers) of one kind.
        extent: the interval a value covers, for the plausible band (None: the value's own).
        schema: the type pydantic validates the key as (None: the annotated type itself).
    """

    words: str
    quantity: Quantity | None = None
    extent: Callable[[Any], tuple[float, float] | None] | None = None
    schema: Any = None

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> Any:
        return handler(source) if self.schema is None else handler.generate_schema(self.schema)


def plain_numbers(value: Any) -> Any:
    """numpy's arrays as (nested) lists and its scalars as Python's (a numpy bool as a bool,
    which is not a number): pydantic then checks each entry."""
    return value.tolist() if isinstance(value, np.ndarray | np.generic) else value


def number(unit: str, words: str = "", **bounds: Any) -> Expect:
    """A finite number in ``bounds`` (ge, gt, le, lt, plausible) [unit]:
    ``Annotated[float, number("m", gt=0.0)]``."""
    quantity = Quantity(unit, **bounds)
    schema = Annotated[float, BeforeValidator(plain_numbers), quantity.field()]
    return Expect(words or quantity.a_number(), quantity, schema=schema)


def integer(unit: str, words: str = "", **bounds: Any) -> Expect:
    """An integer (an ``int``: not 2.0, not True) in ``bounds`` [unit]."""
    quantity = Quantity(unit, **bounds)
    field = Field(ge=quantity.ge, gt=quantity.gt, le=quantity.le, lt=quantity.lt)
    return Expect(words or quantity.a_number("integer"), quantity, schema=Annotated[int, field])


def _shape(value: Any) -> str:
    """The member of a per-item union that ``value`` is: a table, rows (a list of lists), a
    list, or a number."""
    if isinstance(value, Mapping | BaseModel):
        return "table"
    if isinstance(value, list | tuple):
        return "rows" if any(isinstance(v, list | tuple) for v in value) else "list"
    return "number"


def per_item(quantity: Quantity, item: str, words: str = "", **also: Any) -> Expect:
    """A number (for every item) or a non-empty list of them (one per ``item``), each in the
    quantity's range; ``also`` adds members by shape (``table``: a distribution, ``rows``: a
    matrix or a list of vectors)."""
    entry = Annotated[float, quantity.field()]
    members = [
        Annotated[entry, Tag("number")],
        Annotated[tuple[entry, ...], Field(strict=False, min_length=1), Tag("list")],
        *(Annotated[member, Tag(tag)] for tag, member in also.items()),
    ]
    schema: Any = Annotated[
        Union[tuple(members)],  # noqa: UP007 - the union of a list of members
        Discriminator(_shape),
        BeforeValidator(plain_numbers),
    ]
    words = words or f"{quantity.a_number()} or a list of them (one per {item})"
    return Expect(words, quantity, schema=schema)


def vector3(unit: str, example: str = "[0.4, 0, 0.3]", *, direction: bool = False) -> Expect:
    """3 finite numbers [unit]; a direction must not be all zero."""
    words = (
        "a direction: 3 finite numbers, not all zero (e.g. [0, 0, 1])"
        if direction
        else f"3 finite numbers [{unit}] (e.g. {example})"
    )

    def not_zero(vector: tuple[float, float, float]) -> tuple[float, float, float]:
        if direction and not any(vector):
            raise Refused(expected=words)
        return vector

    entry = Annotated[float, Field(allow_inf_nan=False)]
    schema = Annotated[
        tuple[entry, entry, entry],
        Field(strict=False),
        BeforeValidator(plain_numbers),
        AfterValidator(not_zero),
    ]
    return Expect(words, schema=schema)


def text(what: str) -> Expect:
    """A non-empty string."""
    return Expect(f"a string: {what}", schema=Annotated[str, Field(min_length=1)])


def names(what: str) -> Expect:
    """A list of names (non-empty strings)."""
    name = Annotated[str, Field(min_length=1)]
    return Expect(
        f"a list of names: {what}", schema=Annotated[tuple[name, ...], Field(strict=False)]
    )


FLAG = Expect("true or false")
"""What a boolean key accepts: ``Annotated[bool, FLAG]``."""


def one_of(options: Callable[[], Collection[str]]) -> Expect:
    """One of the names ``options()`` returns when the value is checked (a registry's, which
    may grow after the schema is built)."""

    def known(value: str) -> str:
        allowed = sorted(options())
        if value not in allowed:
            raise Refused(expected="one of " + ", ".join(allowed))
        return value

    return Expect("a known name", schema=Annotated[str, AfterValidator(known)])


# -------------------------------------------------------------------------------- faults
_MISSING: Any = object()


class Refused(ValueError):
    """What a validator refuses (a consistency check, a rule pydantic cannot declare).

    Args:
        message: the whole one-line message, when the check words it itself; else the
            formatter writes ``value`` and ``expected`` as for any key.
        at: the key (or index) at fault, below the value validated (a model validator's key).
        value: the value at fault (default: the value validated).
        expected: what the key accepts.
        inner: a fault of a table validated inside this validator (located under it).
    """

    def __init__(
        self,
        message: str = "",
        *,
        at: tuple[str | int, ...] = (),
        value: Any = _MISSING,
        expected: str = "",
        inner: Fault | None = None,
    ) -> None:
        self.message, self.at, self.value = message, at, value
        self.expected, self.inner = expected, inner
        super().__init__(message or expected)


class Fault(NamedTuple):
    """The first thing wrong with a validated table, located.

    ``kind`` is ``"unknown"`` (``keys`` ends with the unknown key, ``expected`` lists the
    table's keys), ``"missing"`` (``keys`` ends with the missing key), ``"value"``, ``"message"``
    (a validator's own words) or ``"error"`` (a typed error a validator raised, ``error``).
    """

    kind: str
    keys: tuple[str | int, ...]
    """The key path: field names and list indices."""
    value: Any = None
    """The value given (the key itself for an unknown key)."""
    expected: str = ""
    """What the key accepts, with its unit."""
    broken: str = ""
    """The bound the value breaks (``> 0``, ``≤ 100``, ``finite``), where it is one."""
    message: str = ""
    """A validator's own one-line message."""
    table: Any = None
    """The model that holds (or would hold) the last key."""
    error: Exception | None = None
    """A typed library error raised inside a validator, to be raised as it is."""

    def under(self, keys: tuple[str | int, ...]) -> Fault:
        """The same fault, located under ``keys``."""
        return self._replace(keys=keys + self.keys)


_BOUNDS = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", "≥"),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "≤"),
}
_TABLE_TYPES = ("model_type", "model_attributes_type", "dict_type", "dataclass_type")
_TABLE_WORDS = "a table of keys (a TOML [section])"


def fault(error: ValidationError, model: type[BaseModel] | None = None) -> Fault:
    """The first fault of validating ``model`` (an unknown key before anything else), or of
    a value validated on its own (a ``TypeAdapter``'s) when ``model`` is None."""
    errors = error.errors(include_url=False)
    first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    kind, ctx, given = first["type"], first.get("ctx") or {}, first.get("input")
    keys, table, expect, inside = _walk(model, first["loc"])
    expected = expect.words if expect is not None else ""
    refused = ctx.get("error")
    if isinstance(refused, Refused):
        if refused.inner is not None:
            return refused.inner.under(keys)
        if refused.at:  # keys below the value validated, not union members
            _, table, expect, inside = _walk(model, (*first["loc"], *refused.at))
            keys += refused.at
        value = given if refused.value is _MISSING else refused.value
        if refused.message:
            return Fault("message", keys, value, refused.expected, "", refused.message, table)
        words = refused.expected or (expect.words if expect is not None else expected)
        return Fault("value", keys, value, words, table=table)
    if isinstance(refused, HybridControlError) and isinstance(refused, Exception):
        return Fault("error", keys, given, expected, message=str(refused), error=refused)
    if kind == "extra_forbidden":
        key = first["loc"][-1]
        allowed = ", ".join(sorted(inside[0].model_fields))
        return Fault("unknown", (*keys, key), key, allowed, table=inside[0])
    if kind == "missing" and keys and isinstance(keys[-1], int):  # a list too short
        return Fault("value", keys[:-1], given, expected, table=table)
    if kind == "missing":
        return Fault("missing", keys, None, expected, table=table)
    if kind.startswith("union_tag") and ctx.get("discriminator", "").startswith("'"):
        tag = ctx["discriminator"].strip("'")
        tags = ", ".join(sorted(v for m in inside for v in _literals(m, tag)))
        if kind == "union_tag_not_found":
            return Fault("missing", (*keys, tag), None, f"one of {tags}", table=table)
        return Fault("value", (*keys, tag), ctx.get("tag"), f"one of {tags}", table=table)
    if not expected:
        if kind in _TABLE_TYPES:
            expected = _TABLE_WORDS
        elif kind == "literal_error":
            expected = "one of " + str(ctx.get("expected", "")).replace(" or ", ", ")
        else:
            expected = str(first["msg"]).lower()
    broken = "finite" if kind == "finite_number" else ""
    if kind in _BOUNDS:
        name, sign = _BOUNDS[kind]
        broken = f"{sign} {number_text(float(ctx[name]))}"
    return Fault("value", keys, given, expected, broken, table=table)


def _walk(
    model: type[BaseModel] | None, loc: Sequence[str | int]
) -> tuple[tuple[str | int, ...], Any, Expect | None, Any]:
    """The key path of a pydantic location (the names of its union members dropped), the model
    that holds its last key, the deepest :class:`Expect` along it, and the tables its next key
    may be in."""
    keys: list[str | int] = []
    models: list[type[BaseModel]] = [] if model is None else [model]
    table: Any = model
    expect = None
    for part in loc:
        if isinstance(part, int):
            keys.append(part)
            continue
        owner = next((m for m in models if part in m.model_fields), None)
        if owner is None:  # a union member's tag: keep the tables it names
            models = [m for m in models if part in _literals(m)] or models
            continue
        info = owner.model_fields[part]
        keys.append(part)
        expect = _expect(info) or expect
        table = owner
        models = _models(info.annotation) or [owner]
    return tuple(keys), table, expect, models


def _literals(model: type[BaseModel], key: str | None = None) -> set[str]:
    """The literal strings of a model's fields (of its field ``key``): a tagged table's
    ``kind``."""
    fields = model.model_fields.values() if key is None else [model.model_fields[key]]
    return {v for f in fields if get_origin(f.annotation) is Literal for v in get_args(f.annotation)
            if isinstance(v, str)}  # fmt: skip


def _models(annotation: Any) -> list[type[BaseModel]]:
    """The models an annotation holds (through unions, tuples, Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for arg in get_args(annotation) for m in _models(arg)]


def _expect(info: FieldInfo) -> Expect | None:
    """The :class:`Expect` of a field: in its metadata, or inside its annotation (an optional
    number)."""
    for item in info.metadata:
        if isinstance(item, Expect):
            return item
    return _expect_in(info.annotation)


def _expect_in(annotation: Any) -> Expect | None:
    if get_origin(annotation) is Annotated:
        found = next((m for m in annotation.__metadata__ if isinstance(m, Expect)), None)
        return found or _expect_in(get_args(annotation)[0])
    for arg in get_args(annotation):
        found = _expect_in(arg)
        if found is not None:
            return found
    return None


def expect_of(model: type[BaseModel], name: str) -> Expect | None:
    """The :class:`Expect` of the field ``name`` of ``model``."""
    return _expect(model.model_fields[name])


# -------------------------------------------------------------------------------- records
class Record(BaseModel):
    """A frozen, strictly keyed and strictly typed table; constructing one in Python raises its
    family's typed error (:meth:`refusal`), positional arguments in the order of its fields."""

    model_config = ConfigDict(
        strict=True,
        extra="forbid",
        frozen=True,
        validate_default=True,
        validate_by_name=True,
        defer_build=True,  # built on first use: a run validates a few of the tables
    )
    label: ClassVar[str] = ""
    """Added after the table's name in messages (the kind of a surface, a law's name)."""

    def __init__(self, /, *args: Any, **data: Any) -> None:
        if len(args) > len(type(self).model_fields):
            raise TypeError(f"{type(self).__name__} takes {len(type(self).model_fields)} values")
        data |= dict(zip(type(self).model_fields, args, strict=False))
        try:
            super().__init__(**data)
        except ValidationError as error:
            raise type(self).refusal(fault(error, type(self)), data) from None

    # validated inside another table, a record is not constructed through __init__
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]

    @classmethod
    def refusal(cls, fault: Fault, data: Mapping[str, Any]) -> Exception:
        """The typed error of a fault in validating ``data`` (each family words its own)."""
        return fault.error or ValueError(fault.message or f"{fault.keys}: {fault.expected}")

    def given(self, key: str) -> bool:
        """True when ``key`` was given (rather than left at its default)."""
        return key in self.model_fields_set
