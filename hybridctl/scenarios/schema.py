r"""The scenario schema: every key of a scenario description, with its type, range and unit.

A scenario (a TOML file read by :func:`~hybridctl.scenarios.load_spec`, or the same mapping built
in Python) is validated as a whole by :func:`validate_spec` before anything is loaded or run:
each section is a pydantic model below (``extra="forbid"``: a misspelt key is refused), each key
has one declared kind of value, and the consistency of the keys with each other (the claims
window inside [0, t_end), t_end ≥ dt, one force or one per surface) is checked after them. What
depends on the robot (the posture's and the branch hint's sizes, the gains' sizes, the joints'
names) is checked once it is loaded (:func:`check_against_robot`, and the builders).

The ``[controller]`` keys are not listed here: they are the fields of the gains dataclass of the
chosen law, ``hybridctl.registry.CONTROLLERS[name].gains``, each with the unit, size and range of
its :class:`~hybridctl.controllers.gains.GainSpec`, so that the schema follows the registry.

Numbers are numbers: a string (``k1 = "20"``, ``t_end = "ten"``) or a boolean is refused where a
number is expected; lists hold numbers; directions are 3 numbers, not all zero.

Errors are :class:`ScenarioKeyError` (a :class:`~hybridctl.exceptions.ScenarioError`), one line
naming the key path, the value given and what the key accepts::

    controller.k_d[2] = 'x': expected a number (every joint) or one per joint, each finite and ≥ 0 [N·m·s/rad]
    [[constraint.surfaces]] #1 radius = -0.3: expected a finite number > 0 [m]
    unknown key 'stifness' in [plant]; allowed: baumgarte, damping, … (did you mean 'stiffness'?)
"""  # noqa: E501

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import os
import re
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Annotated, Any, ClassVar, Literal, NamedTuple, get_args

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    create_model,
    model_validator,
)

from constraints import Cylinder, ImplicitSurface, Plane, Sphere, Surface
from hybridctl.controllers.gains import GainSpec, gain_specs, is_number
from hybridctl.exceptions import ScenarioError
from robots import RobotError

__all__ = [
    "CircleReference",
    "ClaimsTable",
    "ConstraintTable",
    "CylinderTable",
    "FrictionTable",
    "LineReference",
    "PlaneTable",
    "PlantTable",
    "RobotTable",
    "ScenarioKeyError",
    "ScenarioSpec",
    "SimulationTable",
    "SphereTable",
    "check_against_robot",
    "controller_table",
    "key_path",
    "run_timing",
    "table_name",
    "validate_spec",
]


class ScenarioKeyError(ScenarioError):
    """A key of a scenario description holds a value it does not accept, is unknown or missing.

    Attributes:
        path: the key path (``controller.k_d[2]``, ``[[constraint.surfaces]] #1 radius``,
            ``[plant]`` for a table with an unknown key).
        value: the value given (None for a missing key).
        expected: what the key accepts, in words.
    """

    def __init__(self, message: str, path: str, value: Any = None, expected: str = "") -> None:
        self.path = path
        self.value = value
        self.expected = expected
        super().__init__(message)


# ----------------------------------------------------------------------------- problems
class _Problem(ValueError):
    """What a validator found wrong, relative to the value it validated (``loc``); turned into
    a :class:`ScenarioKeyError` with the full key path by :func:`validate_spec`."""

    def __init__(
        self,
        kind: str,
        loc: tuple[str | int, ...] = (),
        *,
        given: Any = None,
        expected: str = "",
        key: str = "",
        allowed: Sequence[str] = (),
        label: str = "",
        text: str = "",
    ) -> None:
        self.kind, self.loc, self.given, self.expected = kind, loc, given, expected
        self.key, self.allowed, self.label, self.text = key, tuple(allowed), label, text
        super().__init__(text or expected or kind)

    def under(self, prefix: tuple[str | int, ...]) -> _Problem:
        """The same problem, located under ``prefix``."""
        self.loc = prefix + self.loc
        return self

    def error(self) -> ScenarioKeyError:
        """The one-line error."""
        if self.kind == "unknown":
            where = table_name(self.loc) + self.label
            hint = difflib.get_close_matches(self.key, self.allowed, n=1)
            return ScenarioKeyError(
                f"unknown key '{self.key}' in {where}; allowed: {', '.join(self.allowed)}"
                + (f" (did you mean '{hint[0]}'?)" if hint else ""),
                table_name(self.loc),
                self.key,
                ", ".join(self.allowed),
            )
        if self.kind == "missing":
            where = table_name(self.loc) + self.label
            return ScenarioKeyError(
                f"{where} needs '{self.key}': {self.expected}",
                key_path((*self.loc, self.key)),
                None,
                self.expected,
            )
        path = key_path(self.loc)
        if self.kind == "custom":
            return ScenarioKeyError(self.text, path, self.given, self.expected)
        return ScenarioKeyError(
            f"{path} = {self.given!r}: expected {self.expected}", path, self.given, self.expected
        )


def key_path(loc: Sequence[str | int]) -> str:
    """A key's path as messages write it: ``controller.k_d[2]``, ``plant.friction.viscous``,
    ``[[constraint.surfaces]] #1 radius`` (surfaces are counted from 1, as in the file)."""
    parts = list(loc)
    if parts[:2] == ["constraint", "surfaces"] and len(parts) > 2 and isinstance(parts[2], int):
        rest = _dotted(parts[3:])
        head = f"[[constraint.surfaces]] #{parts[2] + 1}"
        return f"{head} {rest}" if rest else head
    return _dotted(parts) or "the top level"


def _dotted(parts: Sequence[str | int]) -> str:
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def table_name(loc: Sequence[str | int]) -> str:
    """A table's name as messages write it: ``[plant.friction]``, ``[[constraint.surfaces]] #2``,
    ``the top level``."""
    parts = list(loc)
    if not parts:
        return "the top level"
    if parts[:2] == ["constraint", "surfaces"] and len(parts) > 2:
        return key_path(parts)
    return f"[{_dotted(parts)}]"


def _first_problem(error: ValidationError, model: type[BaseModel]) -> _Problem:
    """The first error (in the order of the keys) of validating ``model`` as a located
    :class:`_Problem`."""
    first = error.errors(include_url=False)[0]
    loc = tuple(first["loc"])
    inner = first.get("ctx", {}).get("error")
    if isinstance(inner, _Problem):
        return inner.under(loc)
    if first["type"] == "missing":
        table, info = _field(model, loc)
        return _Problem(
            "missing",
            loc[:-1],
            key=str(loc[-1]),
            expected=_expected(info),
            label=table.label if table is not None else "",
        )
    return _Problem("value", loc, given=first.get("input"), expected=str(first["msg"]).lower())


def _field(model: type[BaseModel], loc: Sequence[str | int]) -> tuple[Any, Any]:
    """The table holding the key at ``loc`` (from ``model`` down through its table fields) and
    that key's field info (None, None where it cannot be followed)."""
    table: Any = model
    for part in loc[:-1]:
        info = table.model_fields.get(part) if isinstance(part, str) else None
        candidates = [info.annotation, *get_args(info.annotation)] if info is not None else []
        table = next((c for c in candidates if isinstance(c, type) and issubclass(c, _Table)), None)
        if table is None:
            return None, None
    return table, table.model_fields.get(loc[-1])


def _expected(info: Any) -> str:
    """What a field accepts: its validator's words, else its description."""
    if info is None:
        return ""
    for item in info.metadata:
        if isinstance(item, _Check) and item.expected:
            return item.expected
    return str(info.description or "")


def _validated(model: type[BaseModel], value: Any, loc: tuple[str | int, ...] = ()) -> Any:
    """``model`` validated from ``value``; a problem is re-raised located under ``loc``."""
    try:
        return model.model_validate(value)
    except ValidationError as error:
        raise _first_problem(error, model).under(loc) from None


# --------------------------------------------------------------------------- value kinds
class _Range(NamedTuple):
    """Where a number may lie: above ``low`` (strictly when ``strict``)."""

    low: float = -math.inf
    strict: bool = False

    def admits(self, x: float) -> bool:
        return math.isfinite(x) and (x > self.low if self.strict else x >= self.low)

    def text(self) -> str:
        if self.low == -math.inf:
            return "finite"
        return f"finite and {'>' if self.strict else '≥'} {self.low:g}"


ANY = _Range()
NON_NEGATIVE = _Range(0.0)
POSITIVE = _Range(0.0, strict=True)


@dataclasses.dataclass(frozen=True)
class _Check(BeforeValidator):
    """A key's validator (raising :class:`_Problem`) and what the key accepts, in words."""

    expected: str = ""


def _kind(check: Callable[[Any], Any], expected: str, optional: bool) -> _Check:
    """The validator of a kind of value (``check`` raises :class:`_Problem`); None passes when
    ``optional``. Used as ``Annotated[type, number("m", POSITIVE)]``."""

    def validate(value: Any) -> Any:
        if value is None and optional:
            return None
        return check(value)

    return _Check(validate, expected=expected)


def _real(value: Any, where: tuple[str | int, ...], rng: _Range, expected: str) -> float:
    if is_number(value) and rng.admits(float(value)):
        return float(value)
    raise _Problem("value", where, given=value, expected=expected)


def _sequence(value: Any, expected: str) -> Sequence[Any]:
    if isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim == 1):
        return list(value)
    raise _Problem("value", given=value, expected=expected)


def number(unit: str, rng: _Range = ANY, *, optional: bool = False) -> Any:
    """A finite number in ``rng`` [unit]."""
    expected = f"a number, {rng.text()} [{unit}]"
    return _kind(lambda v: _real(v, (), rng, expected), expected, optional)


def numbers(unit: str, rng: _Range, per: str, *, optional: bool = False) -> Any:
    """A number (for every item) or a non-empty list of them (one per ``per``)."""
    expected = f"a number or a list of numbers (one per {per}), each {rng.text()} [{unit}]"

    def check(value: Any) -> float | tuple[float, ...]:
        if is_number(value) or isinstance(value, str | bytes | bool):
            return _real(value, (), rng, expected)
        entries = _sequence(value, expected)
        if not entries:
            raise _Problem("value", given=value, expected=expected)
        return tuple(_real(x, (i,), rng, expected) for i, x in enumerate(entries))

    return _kind(check, expected, optional)


def finite_list(unit: str, what: str, *, optional: bool = False) -> Any:
    """A non-empty list of finite numbers (its size is checked against the robot)."""
    expected = f"a list of numbers, {what} [{unit}]"

    def check(value: Any) -> tuple[float, ...]:
        entries = _sequence(value, expected)
        if not entries:
            raise _Problem("value", given=value, expected=expected)
        return tuple(_real(x, (i,), ANY, expected) for i, x in enumerate(entries))

    return _kind(check, expected, optional)


def vector3(
    unit: str, *, direction: bool = False, optional: bool = False, example: str = "[0.4, 0, 0.3]"
) -> Any:
    """3 finite numbers [unit]; a direction must not be all zero."""
    expected = (
        "a direction: 3 finite numbers, not all zero (e.g. [0, 0, 1])"
        if direction
        else f"3 finite numbers [{unit}] (e.g. {example})"
    )

    def check(value: Any) -> tuple[float, float, float]:
        entries = _sequence(value, expected)
        if len(entries) != 3:
            raise _Problem("value", given=value, expected=expected)
        x, y, z = (_real(e, (i,), ANY, expected) for i, e in enumerate(entries))
        if direction and not (x or y or z):
            raise _Problem("value", given=value, expected=expected)
        return x, y, z

    return _kind(check, expected, optional)


def text(what: str, *, optional: bool = False) -> Any:
    """A non-empty string."""
    expected = f"a string: {what}"

    def check(value: Any) -> str:
        if isinstance(value, str) and value:
            return value
        raise _Problem("value", given=value, expected=expected)

    return _kind(check, expected, optional)


SCENARIO_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
"""A scenario's name: letters, digits, '.', '_' and '-', starting with a letter or a digit (it
names the run's folder, runs/NAME: a name is a name, not a path)."""


def scenario_name() -> Any:
    """A scenario's name (:data:`SCENARIO_NAME`)."""
    expected = "a name of letters, digits, '.', '_' and '-' (it names the folder runs/NAME)"

    def check(value: Any) -> str:
        if isinstance(value, str) and SCENARIO_NAME.fullmatch(value) and ".." not in value:
            return value
        raise _Problem("value", given=value, expected=expected)

    return _kind(check, expected, False)


def names(what: str, *, optional: bool = False) -> Any:
    """A list of names (strings)."""
    expected = f"a list of names: {what}"

    def check(value: Any) -> tuple[str, ...]:
        entries = _sequence(value, expected)
        for i, entry in enumerate(entries):
            if not (isinstance(entry, str) and entry):
                raise _Problem("value", (i,), given=entry, expected=expected)
        return tuple(entries)

    return _kind(check, expected, optional)


def choice(
    options: Collection[str] | Callable[[], Collection[str]], *, optional: bool = False
) -> Any:
    """One of ``options`` (a collection, or a function returning it: read when validating, so
    that it follows a registry)."""

    def allowed() -> list[str]:
        return sorted(options() if callable(options) else options)

    def check(value: Any) -> str:
        if isinstance(value, str) and value in allowed():
            return value
        raise _Problem("value", given=value, expected="one of " + ", ".join(allowed()))

    described = "one of " + ", ".join(allowed()) if not callable(options) else "a known name"
    return _kind(check, described, optional)


# -------------------------------------------------------------------------------- tables
class _Table(BaseModel):
    """A strictly keyed, frozen table of a scenario; unknown and missing keys are refused first,
    with the keys it takes."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, use_attribute_docstrings=True, arbitrary_types_allowed=True
    )
    label: ClassVar[str] = ""
    """Added after the table's name in messages (the kind of a surface, the controller's name)."""

    @model_validator(mode="before")
    @classmethod
    def _keys(cls, data: Any) -> Any:
        if isinstance(data, cls):
            return data
        if not isinstance(data, Mapping):
            raise _Problem("value", given=data, expected="a table of keys (a TOML [section])")
        allowed = cls.model_fields
        for key in data:
            if key not in allowed:
                raise _Problem("unknown", key=str(key), allowed=sorted(allowed), label=cls.label)
        return dict(data)  # a missing key is reported in its place among the others

    def given(self, key: str) -> bool:
        """True when the description gave ``key`` (rather than leaving its default)."""
        return key in self.model_fields_set


class RobotTable(_Table):
    """``[robot]``."""

    model: Annotated[
        Any,
        BeforeValidator(lambda v: _model(v)),
        Field(description="a model name (hybridctl robots lists them) or a URDF path"),
    ]
    """A model name (``hybridctl robots`` lists them) or a URDF path."""
    ee_frame: Annotated[
        str | None, text("the end-effector frame (default: the model's)", optional=True)
    ] = None
    """The end-effector frame (default: the model's)."""
    locked_joints: Annotated[tuple[str, ...], names("joints held at their neutral value")] = ()
    """Joints held at their neutral value (a gripper's mimic fingers are by default)."""
    chain: Annotated[
        str | None, text("a frame: the limb of the robot to keep, to that frame", optional=True)
    ] = None
    """A frame of one limb of a larger robot: the joints between the root and it stay, the
    others are locked, and it is the end effector unless ``ee_frame`` names another."""
    gravity: Annotated[
        tuple[float, float, float] | None, vector3("m/s²", optional=True, example="[0, 0, -9.81]")
    ] = None
    """The gravity vector in the world frame [m/s²] (default: the model's)."""


def _model(value: Any) -> Any:
    if (isinstance(value, str) and value) or isinstance(value, os.PathLike):
        return value
    raise _Problem("value", given=value, expected="a model name (hybridctl robots) or a URDF path")


class SurfaceTable(_Table):
    """A ``[[constraint.surfaces]]`` entry, which builds its surface."""

    def surface(self) -> Surface:
        """The surface the table describes."""
        raise NotImplementedError


class PlaneTable(SurfaceTable):
    """``[[constraint.surfaces]]`` of kind ``plane``: (x − point) · normal = 0."""

    label: ClassVar[str] = " (plane)"
    kind: Annotated[str, choice(("plane",))]
    """``"plane"``."""
    point: Annotated[tuple[float, float, float], vector3("m")]
    """A point of the plane [m]."""
    normal: Annotated[tuple[float, float, float], vector3("-", direction=True)]
    """Its normal (any length, not zero)."""

    def surface(self) -> Surface:
        """The surface the table describes."""
        return Plane(self.point, self.normal)


class SphereTable(SurfaceTable):
    """``[[constraint.surfaces]]`` of kind ``sphere``: ‖x − center‖ = radius."""

    label: ClassVar[str] = " (sphere)"
    kind: Annotated[str, choice(("sphere",))]
    """``"sphere"``."""
    center: Annotated[tuple[float, float, float], vector3("m")]
    """Its centre [m]."""
    radius: Annotated[float, number("m", POSITIVE)]
    """Its radius [m]."""

    def surface(self) -> Surface:
        """The surface the table describes."""
        return Sphere(self.center, self.radius)


class CylinderTable(SurfaceTable):
    """``[[constraint.surfaces]]`` of kind ``cylinder``: distance from the axis = radius."""

    label: ClassVar[str] = " (cylinder)"
    kind: Annotated[str, choice(("cylinder",))]
    """``"cylinder"``."""
    point: Annotated[tuple[float, float, float], vector3("m")]
    """A point of its axis [m]."""
    axis: Annotated[tuple[float, float, float], vector3("-", direction=True)]
    """The axis' direction (any length, not zero)."""
    radius: Annotated[float, number("m", POSITIVE)]
    """Its radius [m]."""

    def surface(self) -> Surface:
        """The surface the table describes."""
        return Cylinder(self.point, self.axis, self.radius)


class ExpressionTable(SurfaceTable):
    """``[[constraint.surfaces]]`` of kind ``expression``: φ(x, y, z) = 0 written as text, its
    gradient and Hessian derived symbolically (:meth:`ImplicitSurface.from_expression`)."""

    label: ClassVar[str] = " (expression)"
    kind: Annotated[str, choice(("expression",))]
    """``"expression"``."""
    phi: Annotated[str, text("φ in x, y, z [m], e.g. 'z - 0.3 - 0.5*x**2'")]
    """φ as an expression of x, y, z (its zero set is the surface)."""
    name: Annotated[str | None, text("a label", optional=True)] = None
    """A label for metadata and figures."""

    def surface(self) -> Surface:
        """The surface the table describes (its derivatives derived symbolically)."""
        return ImplicitSurface.from_expression(self.phi, name=self.name)


SURFACE_TABLES: dict[str, type[SurfaceTable]] = {
    "plane": PlaneTable,
    "sphere": SphereTable,
    "cylinder": CylinderTable,
    "expression": ExpressionTable,
}
"""The table of each kind of ``[[constraint.surfaces]]``; each builds its surface
(``table.surface()``)."""


def _tagged(value: Any, tag: str, tables: Mapping[str, type[_Table]], default: str | None) -> Any:
    """The table of ``value``'s kind (its ``tag`` key) validated."""
    if not isinstance(value, Mapping):
        raise _Problem("value", given=value, expected=f"a table with a '{tag}'")
    kind = value.get(tag, default)
    if kind is None:
        raise _Problem("missing", key=tag, expected="one of " + ", ".join(sorted(tables)))
    if not (isinstance(kind, str) and kind in tables):
        raise _Problem("value", (tag,), given=kind, expected="one of " + ", ".join(sorted(tables)))
    return _validated(tables[kind], value)


def _surfaces(value: Any) -> tuple[Any, ...]:
    expected = "a list of tables ([[constraint.surfaces]]), at least one"
    entries = _sequence(value, expected)
    if not entries:
        raise _Problem("value", given=value, expected=expected)
    checked = []
    for index, entry in enumerate(entries):
        if isinstance(entry, Surface):  # built in Python (an ImplicitSurface …)
            checked.append(entry)
            continue
        try:
            checked.append(_tagged(entry, "kind", SURFACE_TABLES, None))
        except _Problem as problem:
            raise problem.under((index,)) from None
    return tuple(checked)


class ConstraintTable(_Table):
    """``[constraint]``."""

    frame: Annotated[
        str | None, text("the constrained frame (default: the end effector)", optional=True)
    ] = None
    """The frame whose point is constrained (default: the end effector)."""
    offset: Annotated[tuple[float, float, float] | None, vector3("m", optional=True)] = None
    """The constrained point in that frame [m] (default: its origin)."""
    independent_joints: Annotated[
        tuple[str, ...] | None,
        names("nv − m joints (default: chosen at the posture)", optional=True),
    ] = None
    """The nv − m joints used as independent coordinates (default: chosen at the posture)."""
    branch_hint: Annotated[
        tuple[float, ...] | None,
        finite_list("rad/s", "a tangent direction, nv entries", optional=True),
    ] = None
    """A tangent direction (nv,) choosing the branch where two cross at the start."""
    surfaces: Annotated[
        tuple[Any, ...],
        BeforeValidator(_surfaces),
        Field(description="a list of tables ([[constraint.surfaces]]), at least one"),
    ]
    """The surfaces the point stays on (a list of tables, or of Surface objects in Python)."""


class _ReferenceTable(_Table):
    force: Annotated[float | tuple[float, ...], numbers("N", ANY, "surface")] = 10.0
    """The push of each surface on the tool [N] (< 0: a pull), one number or one per surface."""
    force_ramp: Annotated[float, number("s", NON_NEGATIVE)] = 0.5
    """The force rises smoothly from 0 over this time [s]."""
    posture: Annotated[
        tuple[float, ...] | None, finite_list("rad or m", "one per entry of q (nq)", optional=True)
    ] = None
    """The redundancy target and IK start (nq,) [rad or m] (default: the neutral one)."""
    sample_dt: Annotated[float, number("s", POSITIVE)] = 2e-3
    """Spacing of the inverse-kinematics samples [s]."""
    end_margin: Annotated[float, number("s", NON_NEGATIVE)] = 0.25
    """How long past t_end the path is sampled [s] (the splines' clamped end stays outside the
    run)."""


class CircleReference(_ReferenceTable):
    """``[reference]`` of kind ``circle``."""

    label: ClassVar[str] = " (circle)"
    kind: Annotated[str, choice(("circle",))]
    """``"circle"``."""
    center: Annotated[tuple[float, float, float], vector3("m")]
    """The circle's centre [m] (moved onto the surface)."""
    radius: Annotated[float, number("m", POSITIVE)]
    """Its radius [m]."""
    normal: Annotated[
        tuple[float, float, float] | None, vector3("-", direction=True, optional=True)
    ] = None
    """The normal of its plane (default: the surface's normal at the centre)."""
    period: Annotated[float, number("s", POSITIVE)]
    """Time per turn [s]."""
    ramp: Annotated[float, number("s", NON_NEGATIVE)] = 1.0
    """The angular speed ramps up from rest over this time [s]."""


class LineReference(_ReferenceTable):
    """``[reference]`` of kind ``line``: there and back."""

    label: ClassVar[str] = " (line)"
    kind: Annotated[str, choice(("line",))]
    """``"line"``."""
    start: Annotated[tuple[float, float, float], vector3("m")]
    """The first end [m]."""
    end: Annotated[tuple[float, float, float], vector3("m")]
    """The other end [m]."""
    period: Annotated[float, number("s", POSITIVE)]
    """Time per return trip [s]."""


REFERENCE_TABLES: dict[str, type[_Table]] = {"circle": CircleReference, "line": LineReference}
"""The table of each kind of ``[reference]``."""


@functools.cache
def controller_table(name: str, gains: type) -> type[_Table]:
    """The ``[controller]`` table of the law ``name``: ``name`` and the fields of its gains
    dataclass, each validated by its :class:`~hybridctl.controllers.gains.GainSpec`."""

    def field_of(key: str, spec: GainSpec) -> Any:
        def check(value: Any) -> Any:
            fault = spec.problem(value)
            if fault is not None:
                where, given = fault
                loc = tuple(int(i) for i in where.strip("[]").split("][")) if where else ()
                raise _Problem("value", loc, given=given, expected=spec.expected())
            return value

        return (
            Annotated[Any, BeforeValidator(check), Field(description=spec.expected())],
            None,
        )

    fields = {key: field_of(key, spec) for key, spec in gain_specs(gains).items()}
    table = create_model(  # type: ignore[call-overload]
        f"ControllerTable_{gains.__name__}",
        __base__=_Table,
        __doc__=f"``[controller]`` with name = {name!r}: the fields of {gains.__name__}.",
        name=(Annotated[str, choice((name,))], name),
        **fields,
    )
    table.label = f" ({name})"
    return table  # type: ignore[no-any-return]


def _controller(value: Any) -> Any:
    from hybridctl import registry

    if not isinstance(value, Mapping):
        raise _Problem("value", given=value, expected="a table with a 'name' and its gains")
    name = value.get("name", registry.DEFAULT_CONTROLLER)
    if not (isinstance(name, str) and name in registry.CONTROLLERS):
        known = ", ".join(sorted(registry.CONTROLLERS))
        raise _Problem("value", ("name",), given=name, expected=f"one of {known}")
    return _validated(controller_table(name, registry.CONTROLLERS[name].gains), value)


class FrictionTable(_Table):
    """``[plant.friction]``: f = b q̇ + f_c tanh(q̇ / v_s) per joint."""

    viscous: Annotated[float | tuple[float, ...], numbers("N·m·s/rad", NON_NEGATIVE, "joint")] = 0.0
    """Viscous friction b [N·m·s/rad]."""
    coulomb: Annotated[float | tuple[float, ...], numbers("N·m", NON_NEGATIVE, "joint")] = 0.0
    """Coulomb friction f_c [N·m]."""
    smoothing_velocity: Annotated[float, number("rad/s", POSITIVE)] = 0.01
    """v_s, over which the Coulomb term changes sign [rad/s]."""


def _plants() -> Collection[str]:
    from hybridctl import registry

    return registry.PLANTS


def _sensors() -> Collection[str]:
    from hybridctl import registry

    return registry.SENSORS


def _integrators() -> Collection[str]:
    from hybridctl.integrators import INTEGRATORS

    return INTEGRATORS


def _pair(value: Any) -> tuple[float, float]:
    expected = "2 numbers (α, β), each finite and ≥ 0 [1/s]"
    entries = _sequence(value, expected)
    if len(entries) != 2:
        raise _Problem("value", given=value, expected=expected)
    alpha, beta = (_real(x, (i,), NON_NEGATIVE, expected) for i, x in enumerate(entries))
    return alpha, beta


class PlantTable(_Table):
    """``[plant]``."""

    PLANT_SETTINGS: ClassVar[dict[str, tuple[str, ...]]] = {
        "rigid": ("formulation", "baumgarte"),
        "compliant": ("stiffness", "damping"),
        "mujoco": ("tool_radius", "contact", "solid_sides"),
    }
    """The settings of each kind of plant."""
    kind: Annotated[str, choice(_plants)] = "rigid"
    """``"rigid"``, ``"compliant"`` or ``"mujoco"``."""
    formulation: Annotated[str | None, choice(("kkt", "reduced"), optional=True)] = None
    """Rigid plant: ``"kkt"`` or ``"reduced"``."""
    baumgarte: Annotated[Any, BeforeValidator(_pair)] = None
    """Rigid plant (``"kkt"``): the drift correction's (α, β) [1/s]."""
    stiffness: Annotated[float | None, number("N/m", POSITIVE, optional=True)] = None
    """Compliant plant: the contact stiffness [N/m]."""
    damping: Annotated[float | None, number("N·s/m", NON_NEGATIVE, optional=True)] = None
    """Compliant plant: the contact damping [N·s/m]."""
    tool_radius: Annotated[float | None, number("m", POSITIVE, optional=True)] = None
    """MuJoCo plant: the radius of the sphere at the constrained point [m]."""
    contact: dict[str, Any] | None = None
    """MuJoCo plant: :class:`~hybridctl.plant.mujoco_model.ContactParameters` (solref, solimp,
    friction, margin, cone)."""
    solid_sides: list[Literal["negative", "positive"]] | None = None
    """MuJoCo plant: each surface's solid side, where φ < 0 (``"negative"``) or φ > 0."""
    friction: FrictionTable | None = None
    """The joints' friction."""

    @model_validator(mode="after")
    def _settings_of_its_kind(self) -> PlantTable:
        for kind, keys in self.PLANT_SETTINGS.items():
            for key in keys:
                if kind != self.kind and self.given(key) and getattr(self, key) is not None:
                    own = ", ".join(self.PLANT_SETTINGS.get(self.kind, ())) or "none"
                    raise _Problem(
                        "custom",
                        (key,),
                        given=getattr(self, key),
                        text=f"plant.{key} is a setting of kind = {kind!r}; this plant is "
                        f"kind = {self.kind!r} (its settings: {own})",
                    )
        return self


class SimulationTable(_Table):
    """``[simulation]``."""

    t_end: Annotated[float, number("s", POSITIVE)] = 10.0
    """Duration [s], at least one step."""
    dt: Annotated[float, number("s", POSITIVE)] = 5e-4
    """Step [s]."""
    integrator: Annotated[str, choice(_integrators)] = "semi-implicit-euler"
    """The integrator's name."""
    sensor: Annotated[str, choice(_sensors)] = "ideal"
    """``"ideal"`` or ``"sampled"``."""
    sensor_filter: Annotated[float, number("s", NON_NEGATIVE)] = 0.0
    """Time constant of the sampled sensor's first-order filter [s]."""
    sensor_noise: Annotated[float, number("N", NON_NEGATIVE)] = 0.0
    """Standard deviation of the sampled sensor's noise [N]."""

    @model_validator(mode="after")
    def _a_step_at_least(self) -> SimulationTable:
        if self.t_end < self.dt:
            raise _Problem(
                "custom",
                ("t_end",),
                given=self.t_end,
                text=f"simulation.t_end = {self.t_end:g} s is shorter than one step "
                f"(simulation.dt = {self.dt:g} s): give t_end ≥ dt",
            )
        return self


class ClaimsTable(_Table):
    """``[claims]``: the bounds the run must meet, measured from t_from on."""

    t_from: Annotated[float, number("s", NON_NEGATIVE)] = 1.0
    """Start of the claims window [s], before t_end; left out, 1 s, or half the run if it is
    shorter than 2 s."""
    position_mm: Annotated[float | None, number("mm", NON_NEGATIVE, optional=True)] = None
    """Bound on the tool point's distance to its reference [mm]."""
    force_N: Annotated[float | None, number("N", NON_NEGATIVE, optional=True)] = None
    """Bound on |λ − λ_d| [N]."""
    phi_m: Annotated[float | None, number("m", NON_NEGATIVE, optional=True)] = None
    """Bound on |Φ(q)| [m]."""


class ScenarioSpec(_Table):
    """A whole scenario description (the top level of a scenario file)."""

    name: Annotated[str, scenario_name()]
    """The scenario's name (:data:`SCENARIO_NAME`)."""
    description: Annotated[str | None, text("one sentence", optional=True)] = None
    """One sentence."""
    robot: RobotTable
    """``[robot]``."""
    constraint: ConstraintTable
    """``[constraint]``."""
    reference: Annotated[
        Any,
        BeforeValidator(lambda v: _tagged(v, "kind", REFERENCE_TABLES, None)),
        Field(description="a table with kind = 'circle' or 'line'"),
    ]
    """``[reference]`` (:class:`CircleReference` or :class:`LineReference`)."""
    controller: Annotated[Any, BeforeValidator(_controller)] = None
    """``[controller]``: ``name`` and that law's gains (:func:`controller_table`)."""
    plant: PlantTable = Field(default_factory=PlantTable)
    """``[plant]``."""
    simulation: SimulationTable = Field(default_factory=SimulationTable)
    """``[simulation]``."""
    claims: ClaimsTable = Field(default_factory=ClaimsTable)
    """``[claims]``."""
    world: dict[str, Any] | None = None
    """``[world]``: the world the plant simulates (:class:`hybridctl.world.World`, which
    validates it)."""

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioSpec:
        force, m = self.reference.force, len(self.constraint.surfaces)
        if isinstance(force, tuple) and len(force) not in (1, m):
            raise _Problem(
                "custom",
                ("reference", "force"),
                given=list(force),
                text=f"reference.force = {list(force)!r}: expected one number or {m} (one per "
                "surface), the push of each surface on the tool [N]",
            )
        t_from, t_end = self.claims.t_from, self.simulation.t_end
        if "t_from" in self.claims.model_fields_set and not t_from < t_end:
            raise _Problem(
                "custom",
                ("claims", "t_from"),
                given=t_from,
                text=f"[claims] t_from = {t_from!r} s must lie in [0, t_end = {t_end:g} s): the "
                "claims are measured from t_from on; run longer ([simulation] t_end) or set "
                "[claims] t_from",
            )
        return self


_OPTIONAL_SECTIONS = ("description", "controller", "plant", "simulation", "claims")


def validate_spec(spec: Mapping[str, Any]) -> ScenarioSpec:
    """The whole description validated against the schema (before anything is loaded).

    Raises:
        ScenarioKeyError: the first key at fault, with its path, its value and what it accepts.
    """
    if isinstance(spec, Mapping):  # an optional section given as None is left out (Python)
        spec = {k: v for k, v in spec.items() if v is not None or k not in _OPTIONAL_SECTIONS}
    try:
        return ScenarioSpec.model_validate(spec)
    except ValidationError as error:
        raise _first_problem(error, ScenarioSpec).error() from None
    except _Problem as problem:  # raised outside a field (the top level's own keys)
        raise problem.error() from None


def run_timing(spec: ScenarioSpec, t_end: Any = None, dt: Any = None) -> tuple[float, float]:
    """The run's (t_end, dt) [s]: the description's, or the values given to override them (the
    command line's ``--t-end`` and ``--dt``), checked as ``[simulation]`` checks its own.

    Raises:
        ScenarioKeyError: an override that is not a positive number, or t_end < dt.
    """
    values = {
        "t_end": spec.simulation.t_end if t_end is None else t_end,
        "dt": spec.simulation.dt if dt is None else dt,
    }
    checked = _checked(SimulationTable, values, ("simulation",))
    return checked.t_end, checked.dt


def _checked(model: type[_Table], value: Any, loc: tuple[str | int, ...]) -> Any:
    try:
        return _validated(model, value, loc)
    except _Problem as problem:
        raise problem.error() from None


def check_against_robot(spec: ScenarioSpec, robot: Any, m: int) -> None:
    """The sizes that depend on the loaded robot: the posture has nq entries, a unit (cos θ,
    sin θ) pair for each continuous joint (nq = 2, nv = 1), and the branch hint nv; the
    independent joints are nv − m distinct joints of the robot.

    Raises:
        ScenarioKeyError: naming the key, the value and the size it needs.
    """
    joints = ", ".join(robot.joint_names)
    posture = spec.reference.posture
    if posture is not None:
        continuous = getattr(robot, "continuous_joints", ())
        expected = f"{robot.nq} numbers, one per entry of q (the joints {joints}" + (
            f"; (cos θ, sin θ) for each continuous joint: {', '.join(continuous)})"
            if continuous
            else ")"
        )
        if len(posture) != robot.nq:
            raise _Problem(
                "value", ("reference", "posture"), given=list(posture), expected=expected
            ).error()
        try:
            robot.check_configuration(np.asarray(posture))
        except RobotError as error:
            raise _Problem(
                "custom",
                ("reference", "posture"),
                given=list(posture),
                text=f"reference.posture = {list(posture)!r}: {error}",
            ).error() from None
    hint = spec.constraint.branch_hint
    if hint is not None and len(hint) != robot.nv:
        raise _Problem(
            "value",
            ("constraint", "branch_hint"),
            given=list(hint),
            expected=f"{robot.nv} numbers, a tangent direction in velocity space (nv)",
        ).error()
    independent = spec.constraint.independent_joints
    if independent is not None:
        for index, joint in enumerate(independent):
            if joint not in robot.joint_names:
                raise _Problem(
                    "value",
                    ("constraint", "independent_joints", index),
                    given=joint,
                    expected=f"a joint of the robot: {joints}",
                ).error()
        k = robot.nv - m
        if len(set(independent)) != len(independent) or len(independent) != k:
            raise _Problem(
                "value",
                ("constraint", "independent_joints"),
                given=list(independent),
                expected=f"{k} distinct joints (nv − m = {robot.nv} − {m}) of {joints}",
            ).error()
