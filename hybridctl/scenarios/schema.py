r"""The scenario schema: every key of a scenario description, with its type, range and unit.

A scenario (a TOML file read by :func:`~hybridctl.scenarios.load_spec`, or the same mapping built
in Python) is validated as a whole by :func:`validate_spec` before anything is loaded or run:
each section is a pydantic model below (strict, ``extra="forbid"``: a misspelt key is refused),
each key has one declared kind of value (:mod:`hybridctl.validation`), and the consistency of
the keys with each other (the claims window inside [0, t_end), t_end ≥ dt, one force or one per
surface) is a model validator. What depends on the robot (the posture's and the branch hint's
sizes, the gains' sizes, the joints' names) is checked once it is loaded
(:func:`check_against_robot`, and the builders).

The ``[controller]`` keys are not listed here: they are the fields of the gains dataclass of the
chosen law, ``hybridctl.registry.CONTROLLERS[name].gains``, each with the pydantic type of its
:class:`~hybridctl.controllers.gains.GainSpec`, so that the schema follows the registry.

Numbers are numbers: a string (``k1 = "20"``, ``t_end = "ten"``) or a boolean is refused where a
number is expected; lists hold numbers; directions are 3 numbers, not all zero.

Errors are :class:`ScenarioKeyError` (a :class:`~hybridctl.exceptions.ScenarioError`), one line
naming the key path, the value given and what the key accepts::

    controller.k_d[2] = 'x': expected a finite number ≥ 0 [N·m·s/rad] or a list of them (one per joint)
    [[constraint.surfaces]] #1 radius = -0.3: expected a finite number > 0 [m]
    unknown key 'stifness' in [plant]; allowed: baumgarte, damping, … (did you mean 'stiffness'?)
"""  # noqa: E501

from __future__ import annotations

import difflib
import functools
import os
import re
from collections.abc import Collection, Mapping, Sequence
from typing import Annotated, Any, ClassVar, Literal, Union

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    InstanceOf,
    Tag,
    ValidationError,
    create_model,
    model_validator,
)

from constraints import (
    AxisAlignment,
    Constraint,
    Cylinder,
    FixedAxis,
    FixedOrientation,
    ImplicitSurface,
    Plane,
    Sphere,
    Surface,
    SurfaceOrientation,
)
from constraints.motion import Motion, Rotation, Translation
from hybridctl.controllers.gains import gain_specs
from hybridctl.exceptions import ScenarioError
from hybridctl.validation import (
    Expect,
    Fault,
    Quantity,
    Record,
    Refused,
    fault,
    integer,
    names,
    number,
    one_of,
    per_item,
    text,
    vector3,
)
from robots import RobotError

__all__ = [
    "AxisAlignmentTable",
    "CircleReference",
    "ClaimsTable",
    "ConstraintTable",
    "CylinderTable",
    "FixedAxisTable",
    "FixedOrientationTable",
    "ForceProfileTable",
    "FrictionTable",
    "LineReference",
    "LissajousReference",
    "OrientationTable",
    "PlaneTable",
    "PlantTable",
    "RasterReference",
    "RobotTable",
    "ScenarioKeyError",
    "ScenarioSpec",
    "SensorTable",
    "SimulationTable",
    "SphereTable",
    "SpiralReference",
    "SurfaceOrientationTable",
    "WaypointsReference",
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

    @classmethod
    def of(cls, fault: Fault) -> Exception:
        """The one-line error of a fault (a typed error raised inside a check, as it is)."""
        if fault.kind == "error" and fault.error is not None:
            return fault.error
        label = getattr(fault.table, "label", "")
        *table, key = fault.keys or ("",)
        if fault.kind == "unknown":
            where = table_name(table)
            hint = difflib.get_close_matches(str(key), fault.expected.split(", "), n=1)
            return cls(
                f"unknown key '{key}' in {where}{label}; allowed: {fault.expected}"
                + (f" (did you mean '{hint[0]}'?)" if hint else ""),
                where,
                key,
                fault.expected,
            )
        path = key_path(fault.keys)
        if fault.kind == "missing":
            message = f"{table_name(table)}{label} needs '{key}': {fault.expected}"
            return cls(message, path, None, fault.expected)
        if fault.kind == "message":
            return cls(fault.message, path, fault.value, fault.expected)
        message = f"{path} = {fault.value!r}: expected {fault.expected}"
        return cls(message, path, fault.value, fault.expected)


def key_path(loc: Sequence[str | int]) -> str:
    """A key's path as messages write it: ``controller.k_d[2]``, ``plant.friction.viscous``,
    ``[[constraint.surfaces]] #1 radius`` (the entries of a list of tables are counted from 1,
    as in the file)."""
    parts = list(loc)
    if _listed_table(parts):
        rest = _dotted(parts[3:])
        head = f"[[constraint.{parts[1]}]] #{int(parts[2]) + 1}"
        return f"{head} {rest}" if rest else head
    return _dotted(parts) or "the top level"


def _listed_table(parts: Sequence[str | int]) -> bool:
    """Whether a key path is inside an entry of a list of tables, ``[[constraint.surfaces]]``
    or ``[[constraint.orientation]]``."""
    return (
        len(parts) > 2
        and parts[0] == "constraint"
        and parts[1] in ("surfaces", "orientation")
        and isinstance(parts[2], int)
    )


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
    if _listed_table(parts):
        return key_path(parts)
    return f"[{_dotted(parts)}]"


class Table(Record):
    """A table of a scenario: strictly keyed and typed, frozen; Python objects (a Surface) may
    stand for a table."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    @classmethod
    def refusal(cls, fault: Fault, data: Mapping[str, Any]) -> Exception:
        """The :class:`ScenarioKeyError` of a fault."""
        return ScenarioKeyError.of(fault)


def _validated(model: type[Table], value: Any, loc: tuple[str | int, ...]) -> Any:
    """``model`` validated from ``value``; a fault raises its :class:`ScenarioKeyError`
    located under ``loc``."""
    try:
        return model.model_validate(value)
    except ValidationError as error:
        raise ScenarioKeyError.of(fault(error, model).under(loc)) from None


# --------------------------------------------------------------------------------- kinds
_POSITIVE = {"gt": 0.0}
_NON_NEGATIVE = {"ge": 0.0}
Vector = tuple[float, float, float]

SCENARIO_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
"""A scenario's name: letters, digits, '.', '_' and '-', starting with a letter or a digit (it
names the run's folder, runs/NAME: a name is a name, not a path)."""


def _a_name(value: str) -> str:
    if not SCENARIO_NAME.fullmatch(value) or ".." in value:
        raise Refused()
    return value


def _finite_list(unit: str, what: str) -> Expect:
    """A non-empty list of finite numbers (its size is checked against the robot)."""
    entry = Annotated[float, Field(allow_inf_nan=False)]
    schema = Annotated[tuple[entry, ...], Field(strict=False, min_length=1)]
    return Expect(f"a list of numbers, {what} [{unit}]", schema=schema)


def _registry(name: str) -> Collection[str]:
    from hybridctl import registry

    return getattr(registry, name)  # type: ignore[no-any-return]


def _integrators() -> Collection[str]:
    from hybridctl.integrators import INTEGRATORS

    return INTEGRATORS


# -------------------------------------------------------------------------------- tables
class RobotTable(Table):
    """``[robot]``."""

    model: Annotated[
        Annotated[str, Field(min_length=1)] | InstanceOf[os.PathLike],
        Field(union_mode="left_to_right"),
        Expect("a model name (hybridctl robots lists them) or a URDF path"),
    ]
    """A model name (``hybridctl robots`` lists them) or a URDF path."""
    ee_frame: Annotated[str, text("the end-effector frame (default: the model's)")] | None = None
    """The end-effector frame (default: the model's)."""
    locked_joints: Annotated[tuple[str, ...], names("joints held at their neutral value")] = ()
    """Joints held at their neutral value (a gripper's mimic fingers are by default)."""
    chain: Annotated[str, text("a frame: the limb of the robot to keep, to that frame")] | None = (
        None
    )
    """A frame of one limb of a larger robot: the joints between the root and it stay, the
    others are locked, and it is the end effector unless ``ee_frame`` names another."""
    gravity: Annotated[Vector, vector3("m/s²", "[0, 0, -9.81]")] | None = None
    """The gravity vector in the world frame [m/s²] (default: the model's)."""


class SurfaceTable(Table):
    """A ``[[constraint.surfaces]]`` entry, which builds its surface."""

    def surface(self) -> Surface:
        """The surface the table describes."""
        raise NotImplementedError


class PlaneTable(SurfaceTable):
    """``[[constraint.surfaces]]`` of kind ``plane``: (x − point) · normal = 0."""

    label: ClassVar[str] = " (plane)"
    kind: Literal["plane"]
    """``"plane"``."""
    point: Annotated[Vector, vector3("m")]
    """A point of the plane [m]."""
    normal: Annotated[Vector, vector3("-", direction=True)]
    """Its normal (any length, not zero)."""

    def surface(self) -> Surface:
        """The surface the table describes."""
        return Plane(self.point, self.normal)


class SphereTable(SurfaceTable):
    """``[[constraint.surfaces]]`` of kind ``sphere``: ‖x − center‖ = radius."""

    label: ClassVar[str] = " (sphere)"
    kind: Literal["sphere"]
    """``"sphere"``."""
    center: Annotated[Vector, vector3("m")]
    """Its centre [m]."""
    radius: Annotated[float, number("m", **_POSITIVE)]
    """Its radius [m]."""

    def surface(self) -> Surface:
        """The surface the table describes."""
        return Sphere(self.center, self.radius)


class CylinderTable(SurfaceTable):
    """``[[constraint.surfaces]]`` of kind ``cylinder``: distance from the axis = radius."""

    label: ClassVar[str] = " (cylinder)"
    kind: Literal["cylinder"]
    """``"cylinder"``."""
    point: Annotated[Vector, vector3("m")]
    """A point of its axis [m]."""
    axis: Annotated[Vector, vector3("-", direction=True)]
    """The axis' direction (any length, not zero)."""
    radius: Annotated[float, number("m", **_POSITIVE)]
    """Its radius [m]."""

    def surface(self) -> Surface:
        """The surface the table describes."""
        return Cylinder(self.point, self.axis, self.radius)


class ExpressionTable(SurfaceTable):
    """``[[constraint.surfaces]]`` of kind ``expression``: φ(x, y, z) = 0 written as text, its
    gradient and Hessian derived symbolically (:meth:`ImplicitSurface.from_expression`)."""

    label: ClassVar[str] = " (expression)"
    kind: Literal["expression"]
    """``"expression"``."""
    phi: Annotated[str, text("φ in x, y, z [m], e.g. 'z - 0.3 - 0.5*x**2'")]
    """φ as an expression of x, y, z (its zero set is the surface)."""
    name: Annotated[str, text("a label")] | None = None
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
_SURFACE_TABLE: Any = Annotated[
    Union[tuple(SURFACE_TABLES.values())],  # noqa: UP007 - the union of the tables
    Discriminator("kind"),
]


AXIS_NAMES = ("x", "y", "z", "-x", "-y", "-z")
"""The axes a direction may be named by, in the frame's (or the world's) coordinates."""


def _axis(what: str) -> Expect:
    """A direction given by name (:data:`AXIS_NAMES`) or as 3 numbers, not all zero."""
    names_ = ", ".join(f'"{name}"' for name in AXIS_NAMES)
    words = f"{what}: one of {names_}, or 3 finite numbers, not all zero"
    vector = vector3("-", direction=True).schema
    schema = Annotated[
        Literal[AXIS_NAMES] | vector,  # type: ignore[valid-type]
        Field(union_mode="left_to_right"),
    ]
    return Expect(words, schema=schema)


def _rotation_matrix() -> Expect:
    entry = Annotated[float, Field(allow_inf_nan=False)]
    row = Annotated[tuple[entry, entry, entry], Field(strict=False)]
    return Expect(
        "a rotation matrix: 3 rows of 3 finite numbers (world ← frame, RᵀR = I, det R = 1)",
        schema=Annotated[tuple[row, row, row], Field(strict=False)],
    )


_Axis = Annotated[str | Vector, _axis("a frame axis")]
_Direction = Annotated[str | Vector, _axis("a world direction")]
_Rotation = Annotated[tuple[Vector, Vector, Vector], _rotation_matrix()]
_SurfaceIndex = Annotated[
    int, integer("-", "the index of a [[constraint.surfaces]] entry, from 0", ge=0)
]


class OrientationTable(Table):
    """A ``[[constraint.orientation]]`` entry: rows on the rotation of a tool frame
    (:mod:`constraints.orientation`), which builds its constraint."""

    frame: Annotated[str, text("the tool frame (default: [constraint] frame)")] | None = None
    """The tool frame (default: the constrained point's, ``[constraint] frame``, itself the end
    effector by default)."""

    def constraint(
        self, robot: Any, surfaces: Sequence[Surface], frame: str | None, offset: Any
    ) -> Constraint:
        """The constraint of the table on ``robot``, its ``surface`` read from ``surfaces``;
        ``frame`` and ``offset`` are the constrained point's (the frame by default, and the
        offset where the frame is the point's)."""
        raise NotImplementedError

    def _frame(self, frame: str | None, offset: Any) -> tuple[str | None, Any]:
        if self.frame is None or self.frame == frame:
            return frame, offset
        return self.frame, None


class AxisAlignmentTable(OrientationTable):
    """``[[constraint.orientation]]`` of kind ``axis-alignment``: a tool axis along a surface's
    normal at the contact, or at a tilt from it (:class:`constraints.AxisAlignment`, m = 2)."""

    label: ClassVar[str] = " (axis-alignment)"
    kind: Literal["axis-alignment"]
    """``"axis-alignment"``."""
    axis: _Axis
    """The tool axis, in the frame's coordinates ("-z" for a pad facing down its z axis)."""
    surface: _SurfaceIndex = 0
    """Which surface's normal it follows (the index of a ``[[constraint.surfaces]]`` entry)."""
    tilt: Annotated[float, number("rad", gt=-np.pi / 2, lt=np.pi / 2)] = 0.0
    """The angle between the axis and the normal [rad]."""
    tilt_axis: _Axis | None = None
    """The frame direction the tilt turns about, perpendicular to ``axis`` (default: chosen)."""

    def constraint(
        self, robot: Any, surfaces: Sequence[Surface], frame: str | None, offset: Any
    ) -> Constraint:
        """The :class:`~constraints.AxisAlignment` of the table."""
        frame, offset = self._frame(frame, offset)
        return AxisAlignment(
            robot, frame, self.axis, surfaces[self.surface], self.tilt,
            tilt_axis=self.tilt_axis, offset=offset,
        )  # fmt: skip


class FixedAxisTable(OrientationTable):
    """``[[constraint.orientation]]`` of kind ``fixed-axis``: a tool axis along a fixed world
    direction (:class:`constraints.FixedAxis`, m = 2)."""

    label: ClassVar[str] = " (fixed-axis)"
    kind: Literal["fixed-axis"]
    """``"fixed-axis"``."""
    axis: _Axis
    """The tool axis, in the frame's coordinates."""
    direction: _Direction
    """The world direction it is held along."""

    def constraint(
        self, robot: Any, surfaces: Sequence[Surface], frame: str | None, offset: Any
    ) -> Constraint:
        """The :class:`~constraints.FixedAxis` of the table."""
        return FixedAxis(robot, self._frame(frame, offset)[0], self.axis, self.direction)


class FixedOrientationTable(OrientationTable):
    """``[[constraint.orientation]]`` of kind ``fixed-orientation``: the frame's whole rotation
    held (:class:`constraints.FixedOrientation`, m = 3)."""

    label: ClassVar[str] = " (fixed-orientation)"
    kind: Literal["fixed-orientation"]
    """``"fixed-orientation"``."""
    rotation: _Rotation
    """R_d, world ← frame, 3 rows of 3 numbers."""

    def constraint(
        self, robot: Any, surfaces: Sequence[Surface], frame: str | None, offset: Any
    ) -> Constraint:
        """The :class:`~constraints.FixedOrientation` of the table."""
        return FixedOrientation(robot, self._frame(frame, offset)[0], self.rotation)


class SurfaceOrientationTable(OrientationTable):
    """``[[constraint.orientation]]`` of kind ``surface-orientation``: the frame's whole
    rotation held on a surface's tangent frame at the contact
    (:class:`constraints.SurfaceOrientation`, m = 3)."""

    label: ClassVar[str] = " (surface-orientation)"
    kind: Literal["surface-orientation"]
    """``"surface-orientation"``."""
    surface: _SurfaceIndex = 0
    """Which surface's tangent frame (the index of a ``[[constraint.surfaces]]`` entry)."""
    direction: _Direction = "x"
    """The world direction that fixes the tangent frame's first axis (projected on the
    tangent plane)."""
    rotation: _Rotation | None = None
    """R_o, the frame in the tangent frame (default: the identity)."""

    def constraint(
        self, robot: Any, surfaces: Sequence[Surface], frame: str | None, offset: Any
    ) -> Constraint:
        """The :class:`~constraints.SurfaceOrientation` of the table."""
        frame, offset = self._frame(frame, offset)
        return SurfaceOrientation(
            robot, frame, surfaces[self.surface], self.direction, self.rotation, offset=offset
        )


ORIENTATION_TABLES: dict[str, type[OrientationTable]] = {
    table.model_fields["kind"].annotation.__args__[0]: table  # type: ignore[union-attr]
    for table in (
        AxisAlignmentTable,
        FixedAxisTable,
        FixedOrientationTable,
        SurfaceOrientationTable,
    )
}
"""The table of each kind of ``[[constraint.orientation]]``, named as the constraint classes'
``kind``; each builds its constraint (``table.constraint(...)``)."""
_ORIENTATION_TABLE: Any = Annotated[
    Union[tuple(ORIENTATION_TABLES.values())],  # noqa: UP007 - the union of the tables
    Discriminator("kind"),
]


class MotionTable(Table):
    """``[constraint.motion]``: the known motion that carries the surfaces (a conveyor, a
    turntable), which builds its :class:`~constraints.motion.Motion`; the constraint becomes
    a :class:`~constraints.MovingSurfaceConstraint` and the reference is drawn on the surfaces
    at rest and carried with them (:class:`~hybridctl.references.CarriedPathReference`)."""

    def motion(self) -> Motion:
        """The motion the table describes."""
        raise NotImplementedError


class TranslationTable(MotionTable):
    """``[constraint.motion]`` of kind ``translation``: p(t) = v w(t) + ½ a t², R = I
    (:class:`~constraints.motion.Translation`)."""

    label: ClassVar[str] = " (translation)"
    kind: Literal["translation"]
    """``"translation"``."""
    velocity: Annotated[Vector, vector3("m/s")]
    """v, the surfaces' velocity once at speed [m/s]."""
    acceleration: Annotated[Vector, vector3("m/s²")] = (0.0, 0.0, 0.0)
    """a, a constant acceleration on top [m/s²]."""
    ramp: Annotated[float, number("s", ge=0.0)] = 0.0
    """T_r, the start-up from rest to v [s] (a run starts at rest: give one where v ≠ 0)."""

    def motion(self) -> Motion:
        """The :class:`~constraints.motion.Translation` of the table."""
        return Translation(self.velocity, self.acceleration, ramp=self.ramp)


class RotationTable(MotionTable):
    """``[constraint.motion]`` of kind ``rotation``: a turn at a constant rate about a fixed
    axis (:class:`~constraints.motion.Rotation`)."""

    label: ClassVar[str] = " (rotation)"
    kind: Literal["rotation"]
    """``"rotation"``."""
    axis: Annotated[Vector, vector3("-", direction=True)]
    """The axis' direction (any length, not zero)."""
    rate: Annotated[float, number("rad/s")]
    """The turning rate about it [rad/s]."""
    centre: Annotated[Vector, vector3("m")]
    """A point of the axis [m]."""

    def motion(self) -> Motion:
        """The :class:`~constraints.motion.Rotation` of the table."""
        return Rotation(self.axis, self.rate, self.centre)


MOTION_TABLES: dict[str, type[MotionTable]] = {
    table.model_fields["kind"].annotation.__args__[0]: table  # type: ignore[union-attr]
    for table in (TranslationTable, RotationTable)
}
"""The table of each kind of ``[constraint.motion]``; each builds its motion."""
_MOTION_TABLE: Any = Annotated[
    Union[tuple(MOTION_TABLES.values())],  # noqa: UP007 - the union of the tables
    Discriminator("kind"),
]


class ConstraintTable(Table):
    """``[constraint]``."""

    frame: Annotated[str, text("the constrained frame (default: the end effector)")] | None = None
    """The frame whose point is constrained (default: the end effector)."""
    offset: Annotated[Vector, vector3("m")] | None = None
    """The constrained point in that frame [m] (default: its origin)."""
    independent_joints: (
        Annotated[tuple[str, ...], names("nv − m joints (default: chosen at the posture)")] | None
    ) = None
    """The nv − m joints used as independent coordinates (default: chosen at the posture)."""
    branch_hint: (
        Annotated[tuple[float, ...], _finite_list("rad/s", "a tangent direction, nv entries")]
        | None
    ) = None
    """A tangent direction (nv,) choosing the branch where two cross at the start."""
    surfaces: Annotated[
        tuple[
            Annotated[
                _SURFACE_TABLE | InstanceOf[Surface],
                Field(union_mode="left_to_right"),
            ],
            ...,
        ],
        Field(strict=False, min_length=1),
        Expect("a list of tables ([[constraint.surfaces]]), at least one"),
    ]
    """The surfaces the point stays on (a list of tables, or of Surface objects in Python)."""
    orientation: Annotated[
        tuple[_ORIENTATION_TABLE, ...],
        Field(strict=False),
        Expect("a list of tables ([[constraint.orientation]])"),
    ] = ()
    """Rows on the tool's rotation held with the surfaces (a pad flat on them, a probe
    normal to them): a list of tables."""
    motion: _MOTION_TABLE | None = None
    """The motion that carries every surface (a table); none: the surfaces are at rest."""

    @model_validator(mode="after")
    def _moving_surfaces_alone(self) -> ConstraintTable:
        if self.motion is not None and self.orientation:
            raise Refused(
                "[constraint.motion] with [[constraint.orientation]]: a moving surface is held "
                "by the tool point alone (constraints.MovingSurfaceConstraint); leave out "
                "either the motion or the orientation tables",
                at=("motion",),
                value=self.motion.kind,
            )
        return self

    @model_validator(mode="after")
    def _surfaces_named(self) -> ConstraintTable:
        for index, table in enumerate(self.orientation):
            surface = getattr(table, "surface", None)
            if surface is not None and surface >= len(self.surfaces):
                raise Refused(
                    f"[[constraint.orientation]] #{index + 1} surface = {surface}: expected the "
                    f"index of one of the {len(self.surfaces)} [[constraint.surfaces]] "
                    f"entries, from 0 to {len(self.surfaces) - 1}",
                    at=("orientation", index, "surface"),
                    value=surface,
                )
        return self


class ForceProfileTable(Table):
    """``[reference.force_profile]``: the push over time [N], in place of ``force`` and
    ``force_ramp`` (:class:`hybridctl.references.ForceProfile`)."""

    kind: Literal["constant", "ramp", "approach", "steps", "per-waypoint"]
    """Which profile."""
    value: Annotated[float, number("N")] | None = None
    """``constant``, ``ramp``: the push [N]."""
    duration: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.5
    """``ramp``: its rise time [s]."""
    start: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.0
    """``ramp``, ``approach``: when it starts rising [s]."""
    initial: Annotated[float, number("N")] = 0.0
    """``ramp``, ``steps``, ``per-waypoint``: the push before it [N]."""
    preload: Annotated[float, number("N")] | None = None
    """``approach``: the small push first [N]."""
    force: Annotated[float, number("N")] | None = None
    """``approach``: the working push after ``start`` [N]."""
    preload_rise: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.2
    """``approach``: the pre-load's rise time [s]."""
    rise: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.5
    """``approach``: the working push's rise time [s]."""
    steps: (
        Annotated[
            tuple[Annotated[tuple[float, float], Field(strict=False)], ...],
            Field(strict=False, min_length=1),
            Expect("a list of [t, push] pairs [s, N]"),
        ]
        | None
    ) = None
    """``steps``: [t, push] pairs [s, N]."""
    forces: Annotated[tuple[float, ...], _finite_list("N", "one per waypoint")] | None = None
    """``per-waypoint``: the push held on each waypoint's segment [N]."""
    transition: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.2
    """``steps``, ``per-waypoint``: each change's duration [s]."""

    @model_validator(mode="after")
    def _its_keys(self) -> ForceProfileTable:
        needed = {
            "constant": ("value",),
            "ramp": ("value",),
            "approach": ("preload", "force"),
            "steps": ("steps",),
            "per-waypoint": ("forces",),
        }[self.kind]
        for key in needed:
            if getattr(self, key) is None:
                raise Refused(
                    f"[reference.force_profile] ({self.kind}) needs '{key}'",
                    at=(key,),
                    value=None,
                )
        return self

    def profile(self) -> Any:
        """The :class:`~hybridctl.references.ForceProfile` of pushes [N] the table says."""
        from hybridctl.references import ForceProfile

        if self.kind == "constant":
            return ForceProfile.constant(self.value)
        if self.kind == "ramp":
            return ForceProfile.ramp(
                self.value, self.duration, start=self.start, initial=self.initial
            )
        if self.kind == "approach":
            return ForceProfile.approach(
                self.preload, self.force, self.start, preload_rise=self.preload_rise,
                rise=self.rise,
            )  # fmt: skip
        if self.kind == "steps":
            return ForceProfile.steps(
                [tuple(step) for step in self.steps], transition=self.transition,
                initial=self.initial,
            )  # fmt: skip
        return None  # per-waypoint: built with its waypoints (hybridctl.scenarios.spec)


class _ReferenceTable(Table):
    force_profile: ForceProfileTable | None = None
    """``[reference.force_profile]``: the push over time, in place of ``force`` and
    ``force_ramp``."""
    force: Annotated[float | tuple[float, ...], per_item(Quantity("N"), "surface")] = 10.0
    """The push of each surface on the tool [N] (< 0: a pull), one number or one per surface."""
    force_ramp: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.5
    """The force rises smoothly from 0 over this time [s]."""
    posture: (
        Annotated[tuple[float, ...], _finite_list("rad or m", "one per entry of q (nq)")] | None
    ) = None
    """The redundancy target and IK start (nq,) [rad or m] (default: the neutral one)."""
    sample_dt: Annotated[float, number("s", **_POSITIVE)] = 2e-3
    """Spacing of the inverse-kinematics samples [s]."""
    end_margin: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.25
    """How long past t_end the path is sampled [s] (the splines' clamped end stays outside the
    run)."""

    @model_validator(mode="after")
    def _one_force(self) -> _ReferenceTable:
        given = {"force", "force_ramp"} & self.model_fields_set
        if self.force_profile is not None and given:
            key = sorted(given)[0]
            raise Refused(
                f"reference.{key} and [reference.force_profile] both say the push: give one",
                at=(key,),
                value=getattr(self, key),
            )
        if (
            self.force_profile is not None
            and self.force_profile.kind == "per-waypoint"
            and (not isinstance(self, WaypointsReference))
        ):
            raise Refused(
                '[reference.force_profile] per-waypoint needs kind = "waypoints"',
                at=("force_profile", "kind"),
                value="per-waypoint",
            )
        return self


class CircleReference(_ReferenceTable):
    """``[reference]`` of kind ``circle``."""

    label: ClassVar[str] = " (circle)"
    kind: Literal["circle"]
    """``"circle"``."""
    center: Annotated[Vector, vector3("m")]
    """The circle's centre [m] (moved onto the surface)."""
    radius: Annotated[float, number("m", **_POSITIVE)]
    """Its radius [m]."""
    normal: Annotated[Vector, vector3("-", direction=True)] | None = None
    """The normal of its plane (default: the surface's normal at the centre)."""
    period: Annotated[float, number("s", **_POSITIVE)]
    """Time per turn [s]."""
    ramp: Annotated[float, number("s", **_NON_NEGATIVE)] = 1.0
    """The angular speed ramps up from rest over this time [s]."""


class LineReference(_ReferenceTable):
    """``[reference]`` of kind ``line``: there and back."""

    label: ClassVar[str] = " (line)"
    kind: Literal["line"]
    """``"line"``."""
    start: Annotated[Vector, vector3("m")]
    """The first end [m]."""
    end: Annotated[Vector, vector3("m")]
    """The other end [m]."""
    period: Annotated[float, number("s", **_POSITIVE)]
    """Time per return trip [s]."""


class _PatternReference(_ReferenceTable):
    """A pattern drawn in the surface's own (u, v) chart around a centre and mapped onto it
    (:class:`hybridctl.references.SurfaceChart`)."""

    center: Annotated[Vector, vector3("m")]
    """The pattern's centre [m] (moved onto the surface)."""
    u_axis: Annotated[Vector, vector3("-", direction=True)] | None = None
    """The chart's u direction, projected onto the tangent plane (default: chosen from it)."""
    surface: Annotated[int, integer("-", ge=0)] = 0
    """Which of the constraint's surfaces the pattern is drawn on (its index)."""


class _TimedPattern(_PatternReference):
    ramp: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.5
    """The speed rises from rest and falls back to it over this time [s]."""


class RasterReference(_TimedPattern):
    """``[reference]`` of kind ``raster``: lines along u, ``spacing`` apart across v, joined by
    smooth turns."""

    label: ClassVar[str] = " (raster)"
    kind: Literal["raster"]
    """``"raster"``."""
    width: Annotated[float, number("m", **_POSITIVE)]
    """The lines' length along u [m]."""
    height: Annotated[float, number("m", **_NON_NEGATIVE)]
    """The span across the lines, along v [m]."""
    spacing: Annotated[float, number("m", **_POSITIVE)]
    """The distance between lines [m]."""
    speed: Annotated[float, number("m/s", **_POSITIVE)]
    """The tool's speed along a line [m/s]."""


class SpiralReference(_TimedPattern):
    """``[reference]`` of kind ``spiral``: an Archimedean spiral at a constant speed."""

    label: ClassVar[str] = " (spiral)"
    kind: Literal["spiral"]
    """``"spiral"``."""
    inner_radius: Annotated[float, number("m", **_NON_NEGATIVE)]
    """Where it starts [m]."""
    outer_radius: Annotated[float, number("m", **_POSITIVE)]
    """Where it ends [m]."""
    pitch: Annotated[float, number("m", **_POSITIVE)]
    """The distance between turns [m]."""
    speed: Annotated[float, number("m/s", **_POSITIVE)]
    """The tool's speed along it [m/s]."""
    phase: Annotated[float, number("rad")] = 0.0
    """Its starting angle from u [rad]."""


class LissajousReference(_TimedPattern):
    """``[reference]`` of kind ``lissajous``: u = a sin(2π f_u t + phase), v = b sin(2π f_v t)."""

    label: ClassVar[str] = " (lissajous)"
    kind: Literal["lissajous"]
    """``"lissajous"``."""
    a: Annotated[float, number("m", **_POSITIVE)]
    """The amplitude along u [m]."""
    b: Annotated[float, number("m", **_POSITIVE)]
    """The amplitude along v [m]."""
    frequency_u: Annotated[float, number("Hz", **_POSITIVE)]
    """The frequency along u [Hz]."""
    frequency_v: Annotated[float, number("Hz", **_POSITIVE)]
    """The frequency along v [Hz]."""
    duration: Annotated[float, number("s", **_POSITIVE)]
    """How long it runs [s]."""
    phase: Annotated[float, number("rad")] = 0.0
    """The phase of u [rad]."""


class WaypointsReference(_PatternReference):
    """``[reference]`` of kind ``waypoints``: through each point at its time, or at a speed."""

    label: ClassVar[str] = " (waypoints)"
    kind: Literal["waypoints"]
    """``"waypoints"``."""
    points: Annotated[
        tuple[Annotated[tuple[Annotated[float, Field(allow_inf_nan=False)], ...], Field(
            strict=False, min_length=2, max_length=3)], ...],
        Field(strict=False, min_length=2),
        Expect("a list of at least 2 points, each [u, v] in the chart or [x, y, z] [m]"),
    ]  # fmt: skip
    """The waypoints [m]."""
    times: Annotated[tuple[float, ...], _finite_list("s", "one per waypoint")] | None = None
    """The time at each waypoint [s] (or ``speeds``)."""
    speeds: Annotated[tuple[float, ...], _finite_list("m/s", "one, or one per segment")] | None = (
        None
    )
    """The speed along each segment [m/s] (or ``times``)."""

    @model_validator(mode="after")
    def _times_or_speeds(self) -> WaypointsReference:
        if (self.times is None) == (self.speeds is None):
            raise Refused(
                "[reference] (waypoints) needs 'times' (one per waypoint) or 'speeds' (one, or "
                "one per segment), not both",
                at=("times",),
                value=self.times,
            )
        return self


@functools.cache
def controller_table(name: str, gains: type) -> type[Table]:
    """The ``[controller]`` table of the law ``name``: ``name`` and the fields of its gains
    dataclass, each of the type of its :class:`~hybridctl.controllers.gains.GainSpec`."""
    fields: dict[str, Any] = {
        key: (spec.annotation(), Field(None, validate_default=False))
        for key, spec in gain_specs(gains).items()
    }
    table = create_model(  # type: ignore[call-overload]
        f"ControllerTable_{gains.__name__}",
        __base__=Table,
        __doc__=f"``[controller]`` with name = {name!r}: the fields of {gains.__name__}.",
        name=(Literal[name], name),  # type: ignore[valid-type]
        **fields,
    )
    table.label = f" ({name})"
    return table  # type: ignore[no-any-return]


def _controller(value: Any) -> Any:
    """The ``[controller]`` table of its law (read from the registry when it is checked)."""
    from hybridctl import registry

    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise Refused(expected="a table with a 'name' and its gains")
    name = value.get("name", registry.DEFAULT_CONTROLLER)
    if not (isinstance(name, str) and name in registry.CONTROLLERS):
        known = ", ".join(sorted(registry.CONTROLLERS))
        raise Refused(at=("name",), value=name, expected=f"one of {known}")
    table = controller_table(name, registry.CONTROLLERS[name].gains)
    try:
        return table.model_validate(value)
    except ValidationError as error:
        raise Refused(inner=fault(error, table)) from None


class FrictionTable(Table):
    """``[plant.friction]``: f = b q̇ + f_c tanh(q̇ / v_s) per joint."""

    viscous: Annotated[
        float | tuple[float, ...], per_item(Quantity("N·m·s/rad", ge=0.0), "joint")
    ] = 0.0
    """Viscous friction b [N·m·s/rad]."""
    coulomb: Annotated[float | tuple[float, ...], per_item(Quantity("N·m", ge=0.0), "joint")] = 0.0
    """Coulomb friction f_c [N·m]."""
    smoothing_velocity: Annotated[float, number("rad/s", **_POSITIVE)] = 0.01
    """v_s, over which the Coulomb term changes sign [rad/s]."""


_RATE = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class PlantTable(Table):
    """``[plant]``."""

    PLANT_SETTINGS: ClassVar[dict[str, tuple[str, ...]]] = {
        "rigid": ("formulation", "baumgarte"),
        "compliant": ("stiffness", "damping"),
        "mujoco": ("tool_radius", "contact", "solid_sides"),
    }
    """The settings of each kind of plant."""
    kind: Annotated[str, one_of(lambda: _registry("PLANTS"))] = "rigid"
    """``"rigid"``, ``"compliant"`` or ``"mujoco"``."""
    formulation: Literal["kkt", "reduced"] | None = None
    """Rigid plant: ``"kkt"`` or ``"reduced"``."""
    baumgarte: (
        Annotated[
            tuple[_RATE, _RATE],
            Field(strict=False),
            Expect("2 numbers (α, β), each finite and ≥ 0 [1/s]"),
        ]
        | None
    ) = None
    """Rigid plant (``"kkt"``): the drift correction's (α, β) [1/s]."""
    stiffness: Annotated[float, number("N/m", **_POSITIVE)] | None = None
    """Compliant plant: the contact stiffness [N/m]."""
    damping: Annotated[float, number("N·s/m", **_NON_NEGATIVE)] | None = None
    """Compliant plant: the contact damping [N·s/m]."""
    tool_radius: Annotated[float, number("m", **_POSITIVE)] | None = None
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
                    raise Refused(
                        f"plant.{key} is a setting of kind = {kind!r}; this plant is "
                        f"kind = {self.kind!r} (its settings: {own})",
                        at=(key,),
                        value=getattr(self, key),
                    )
        return self


class SensorTable(Table):
    """``[simulation.sensor]``: the force sensor and its settings, named as in
    ``[world.sensors.force]``."""

    kind: Annotated[str, one_of(lambda: _registry("SENSORS"))] = "sampled"
    """``"ideal"`` or ``"sampled"``."""
    noise: Annotated[float, number("N", **_NON_NEGATIVE)] = 0.0
    """Standard deviation of the sampled sensor's noise [N]."""
    filter: Annotated[float, number("s", **_NON_NEGATIVE)] = 0.0
    """Time constant of the sampled sensor's first-order filter [s]."""

    @model_validator(mode="after")
    def _settings_of_a_sampled_sensor(self) -> SensorTable:
        if self.kind == "ideal" and (self.noise or self.filter):
            raise Refused(
                'simulation.sensor: the ideal sensor has no noise or filter; give kind = "sampled"',
                value=self.kind,
            )
        return self


def _table_or_name(value: Any) -> str:
    return "table" if isinstance(value, Mapping | BaseModel) else "name"


class SimulationTable(Table):
    """``[simulation]``."""

    t_end: Annotated[float, number("s", **_POSITIVE)] = 10.0
    """Duration [s], at least one step."""
    dt: Annotated[float, number("s", **_POSITIVE)] = 5e-4
    """Step [s]."""
    integrator: Annotated[str, one_of(_integrators)] = "semi-implicit-euler"
    """The integrator's name."""
    sensor: Annotated[
        Annotated[str, one_of(lambda: _registry("SENSORS")), Tag("name")]
        | Annotated[SensorTable, Tag("table")],
        Discriminator(_table_or_name),
    ] = "ideal"
    """The force sensor: ``"ideal"``, ``"sampled"``, or a table with its ``kind``, ``noise``
    [N] and ``filter`` [s] (:class:`SensorTable`)."""

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data: Any) -> Any:
        for old, new, unit in (("sensor_noise", "noise", "N"), ("sensor_filter", "filter", "s")):
            if isinstance(data, Mapping) and old in data:
                raise Refused(
                    f"simulation.{old} is now {new} in the sensor's table: give [simulation] "
                    f'sensor = {{ kind = "sampled", {new} = {data[old]!r} }} [{unit}]',
                    at=(old,),
                    value=data[old],
                )
        return data

    @model_validator(mode="after")
    def _a_step_at_least(self) -> SimulationTable:
        if self.t_end < self.dt:
            raise Refused(
                f"simulation.t_end = {self.t_end:g} s is shorter than one step "
                f"(simulation.dt = {self.dt:g} s): give t_end ≥ dt",
                at=("t_end",),
                value=self.t_end,
            )
        return self

    def sensor_settings(self) -> tuple[str, float, float]:
        """The sensor's kind, noise [N] and filter time constant [s]."""
        if isinstance(self.sensor, SensorTable):
            return self.sensor.kind, self.sensor.noise, self.sensor.filter
        return self.sensor, 0.0, 0.0


class ClaimsTable(Table):
    """``[claims]``: the bounds the run must meet, measured from t_from on."""

    t_from: Annotated[float, number("s", **_NON_NEGATIVE)] = 1.0
    """Start of the claims window [s], before t_end; left out, 1 s, or half the run if it is
    shorter than 2 s."""
    position_mm: Annotated[float, number("mm", **_NON_NEGATIVE)] | None = None
    """Bound on the tool point's distance to its reference [mm]."""
    force_N: Annotated[float, number("N", **_NON_NEGATIVE)] | None = None
    """Bound on |λ − λ_d| [N]."""
    phi_m: Annotated[float, number("m", **_NON_NEGATIVE)] | None = None
    """Bound on |Φ(q)| of the surfaces [m]."""
    orientation_deg: Annotated[float, number("deg", **_NON_NEGATIVE)] | None = None
    """Bound on the angle of each ``[[constraint.orientation]]`` to its target [deg] (the held
    axis to the surface normal, or the whole rotation's)."""


class ScenarioSpec(Table):
    """A whole scenario description (the top level of a scenario file)."""

    name: Annotated[
        str,
        AfterValidator(_a_name),
        Expect("a name of letters, digits, '.', '_' and '-' (it names the folder runs/NAME)"),
    ]
    """The scenario's name (:data:`SCENARIO_NAME`)."""
    description: Annotated[str, text("one sentence")] | None = None
    """One sentence."""
    robot: RobotTable
    """``[robot]``."""
    constraint: ConstraintTable
    """``[constraint]``."""
    reference: Annotated[
        CircleReference
        | LineReference
        | RasterReference
        | SpiralReference
        | LissajousReference
        | WaypointsReference,
        Discriminator("kind"),
    ]
    """``[reference]``: a circle, a line, or a pattern in the surface's chart (raster, spiral,
    Lissajous, waypoints)."""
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
            raise Refused(
                f"reference.force = {list(force)!r}: expected one number or {m} (one per "
                "surface), the push of each surface on the tool [N]",
                at=("reference", "force"),
                value=list(force),
            )
        t_from, t_end = self.claims.t_from, self.simulation.t_end
        if self.claims.given("t_from") and not t_from < t_end:
            raise Refused(
                f"[claims] t_from = {t_from!r} s must lie in [0, t_end = {t_end:g} s): the "
                "claims are measured from t_from on; run longer ([simulation] t_end) or set "
                "[claims] t_from",
                at=("claims", "t_from"),
                value=t_from,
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
    return _validated(ScenarioSpec, spec, ())  # type: ignore[no-any-return]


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
    checked = _validated(SimulationTable, values, ("simulation",))
    return checked.t_end, checked.dt


def _refused(loc: tuple[str | int, ...], value: Any, expected: str = "", message: str = "") -> Any:
    kind = "message" if message else "value"
    return ScenarioKeyError.of(Fault(kind, loc, value, expected, message=message))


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
            raise _refused(("reference", "posture"), list(posture), expected)
        try:
            robot.check_configuration(np.asarray(posture))
        except RobotError as error:
            message = f"reference.posture = {list(posture)!r}: {error}"
            raise _refused(("reference", "posture"), list(posture), message=message) from None
    hint = spec.constraint.branch_hint
    if hint is not None and len(hint) != robot.nv:
        expected = f"{robot.nv} numbers, a tangent direction in velocity space (nv)"
        raise _refused(("constraint", "branch_hint"), list(hint), expected)
    independent = spec.constraint.independent_joints
    if independent is not None:
        for index, joint in enumerate(independent):
            if joint not in robot.joint_names:
                loc = ("constraint", "independent_joints", index)
                raise _refused(loc, joint, f"a joint of the robot: {joints}")
        k = robot.nv - m
        if len(set(independent)) != len(independent) or len(independent) != k:
            expected = f"{k} distinct joints (nv − m = {robot.nv} − {m}) of {joints}"
            raise _refused(("constraint", "independent_joints"), list(independent), expected)
