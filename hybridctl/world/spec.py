r"""The world specification: what the plant simulates, declared once, validated, drawn from a seed.

A :class:`World` says how the real world differs from the model the controller believes::

    World(seed, arm, surface, contact, actuators, sensors, control)

    [world]        preset = "nominal" | "realistic" (then the keys below override it), seed
    [world.arm]    mass_scale [-], com_shift [m], inertia_scale [-] (per link),
                   length_offset [m], viscous [N·m·s/rad], coulomb [N·m],
                   friction_scale [-] (per joint)
    [world.surface]    offset [m], tilt [rad], tilt_axis (per surface)
    [world.contact]    model ("bilateral", "unilateral", "compliant", "groove"), restitution [-],
                       stiffness [N/m], damping, law, friction μ [-], pad_radius [m] (a groove
                       rocking a pad held flat)
    [world.actuators]  torque_limit [N·m] ("urdf", a number, a list, "none"), lag [s]
    [world.sensors.encoder]  resolution [counts/turn], noise [rad], velocity_filter [s]
    [world.sensors.force]    rate [Hz] or "control", latency [samples], noise [N], bias [N],
                             drift [N/√s], resolution [N], filter [s]
    [world.control]    rate [Hz] or "every-step", delay [control periods]
    [world.tool]       mass [kg], com [m] (in the constrained frame), compensation
                       ("gravity" or "none"): a tool on a wrist force sensor

Links and joints. The arm's *links* are its moving bodies, one per joint of the loaded
:class:`~robots.Robot`, in the order of :attr:`~robots.Robot.joint_names`: link i is the child link
of joint i with every link fixed to it (through fixed joints, or joints locked at loading) — the
body Pinocchio merges them into. Its values are in that joint's frame.

Values. Each per-link, per-joint or per-surface value is one of

- a number: the same value for every link, joint or surface;
- a list with one number per link, joint or surface;
- a distribution, drawn independently for each link, joint or surface with the world's ``seed``:
  ``{dist = "uniform", low, high}``, ``{dist = "normal", mean, std}`` or
  ``{dist = "log-uniform", low, high}`` (0 < low < high; log x uniform); a distribution spreads
  (std > 0, low < high: :class:`~hybridctl.world.values.Distribution`, a study's too).

``com_shift`` is a length: a number, a list (one per link) or a distribution gives the length of
each link's shift, in a direction drawn uniformly on the sphere (isotropically, with the seed); a
list of 3-vectors gives each link's shift itself, in its joint's frame [m].

Draws are reproducible and independent: the value of key ``k`` for item ``i`` of an arm named
``a`` comes from the generator of numpy's ``SeedSequence([seed, crc32(a), crc32(k), i])``, so it
depends neither on the number of links nor on the other keys, and two arms in one world do not
share a sequence of factors.

A world is built from a table (:meth:`World.from_table`, a scenario's ``[world]``), a standalone
file (:meth:`World.from_file`), a preset (:meth:`World.preset`, :mod:`hybridctl.world.presets`)
or in Python (``World(arm=ArmSpec(mass_scale=1.1))``). Every key is checked: a misspelt key, a
value of the wrong kind (a string or a bool for a number, 2.5 for a count) or out of its physical
range raises :class:`~hybridctl.world.exceptions.WorldError`, one line naming the key path
(``world.arm.mass_scale``), the value and what it accepts; a value in its range but outside its
plausible band is logged as a warning, once per key, when the world is built. Each key declares
both beside it, with its unit (a :class:`~hybridctl.validation.Quantity`, its range the field's
bounds); docs/worlds.md § Ranges tabulates them, with the reasons.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import BeforeValidator, Field, ValidationError, ValidationInfo, model_validator

from hybridctl.toml_file import UnreadableToml, read_toml
from hybridctl.validation import (
    Expect,
    Quantity,
    Refused,
    fault,
    integer,
    number,
    number_text,
    vector3,
)
from hybridctl.validation import per_item as _numbers
from hybridctl.world.exceptions import WorldError
from hybridctl.world.values import (
    DISTRIBUTION_WORDS,
    Distribution,
    LogUniform,
    Normal,
    PerItem,
    Section,
    Uniform,
    band,
    implausible,
    length_within,
    logger,
    merge,
    per_item,
    quantity_of,
    word_or,
    world_error,
)

__all__ = [
    "ActuatorSpec",
    "ArmSpec",
    "ContactSpec",
    "ControlSpec",
    "Distribution",
    "DrawnWorld",
    "EncoderSpec",
    "ForceSensorSpec",
    "LogUniform",
    "Normal",
    "SensorSpec",
    "SurfaceSpec",
    "ToolSpec",
    "Uniform",
    "World",
]

_INF, _HALF_PI = math.inf, math.pi / 2
_SCALE = Quantity("-", gt=0.0, le=100.0, plausible=(0.5, 2.0))
_COM_SHIFT = Quantity("m", ge=0.0, le=1.0, plausible=(-_INF, 0.05))


# ----------------------------------------------------------------------------------- sections
class ArmSpec(Section):
    """How the true arm differs from the nominal URDF (module docstring: links, joints, values).

    The nominal values (the defaults) leave the arm as it is.
    """

    _path: ClassVar[str] = "world.arm"
    mass_scale: Annotated[PerItem, per_item(_SCALE, "link")] = 1.0
    """Factor on each link's mass [-], in (0, 100], plausible [0.5, 2]; its rotational inertia
    is left to inertia_scale."""
    com_shift: Annotated[
        float | tuple[float, ...] | tuple[tuple[float, float, float], ...] | Distribution,
        per_item(
            _COM_SHIFT,
            "link",
            "a length [m] in [0, 1] (each link shifted by it in a direction drawn isotropically), "
            "a list of lengths (one per link), a list of 3-vectors of such lengths (each link's "
            f"shift in its joint's frame) or a distribution of the length {DISTRIBUTION_WORDS}",
            rows=Annotated[
                tuple[
                    Annotated[tuple[float, float, float], length_within(_COM_SHIFT, "a shift")], ...
                ],
                Field(strict=False),
            ],
        ),
    ] = 0.0
    """Shift of each link's centre of mass [m] (module docstring), of length in [0, 1],
    plausible ≤ 0.05."""
    inertia_scale: Annotated[PerItem, per_item(_SCALE, "link")] = 1.0
    """Factor on each link's rotational inertia about its centre of mass [-], in (0, 100],
    plausible [0.5, 2]."""
    length_offset: Annotated[
        PerItem, per_item(Quantity("m", ge=-1.0, le=1.0, plausible=(-0.01, 0.01)), "joint")
    ] = 0.0
    """Lengthening of each joint's origin along its translation [m], in [-1, 1], plausible
    [-0.01, 0.01] (the distance from the parent link's frame to the joint becomes ‖t‖ + offset,
    which must stay > 0); a joint whose origin has no translation has no length and keeps it (a
    number or a distribution applies to the others; a non-zero entry of a list for it is
    refused)."""
    viscous: (
        Annotated[
            PerItem,
            per_item(Quantity("N·m·s/rad", ge=0.0, le=1000.0, plausible=(-_INF, 100.0)), "joint"),
        ]
        | None
    ) = None
    """Viscous friction b of each joint [N·m·s/rad], in [0, 1000], plausible ≤ 100; None: the
    scenario's [plant] friction."""
    coulomb: (
        Annotated[
            PerItem, per_item(Quantity("N·m", ge=0.0, le=1000.0, plausible=(-_INF, 100.0)), "joint")
        ]
        | None
    ) = None
    """Coulomb friction f_c of each joint [N·m], in [0, 1000], plausible ≤ 100; None: the
    scenario's [plant] friction."""
    friction_scale: Annotated[
        PerItem, per_item(Quantity("-", gt=0.0, le=100.0, plausible=(0.2, 5.0)), "joint")
    ] = 1.0
    """Factor on each joint's friction, viscous and Coulomb alike [-], in (0, 100], plausible
    [0.2, 5], applied to the world's viscous and coulomb or, where they are None, to the
    scenario's friction."""


class SurfaceSpec(Section):
    """Where the true surfaces are, against the nominal ones (one value per surface).

    A plane is moved by ``offset`` along its normal n̂ (∇φ) and tilted by ``tilt`` about an
    axis in the plane through its (moved) point. A sphere's centre, a cylinder's axis and an
    implicit surface are moved by ``offset`` along ∇φ at the tool's contact point (the
    constrained point at the configuration given to :func:`~hybridctl.world.realise`); a
    cylinder's axis is tilted about an axis perpendicular to it through its (moved) point. A
    tilt of a sphere or of an implicit surface is refused. The tilt axis is ``tilt_axis``
    projected onto the plane (the plane normal to the cylinder's axis), the world x axis by
    default (y where x is within 1e-6 of the normal); the rotation is right-handed about it.
    """

    _path: ClassVar[str] = "world.surface"
    offset: Annotated[
        PerItem, per_item(Quantity("m", ge=-1.0, le=1.0, plausible=(-0.02, 0.02)), "surface")
    ] = 0.0
    """Displacement of each surface along its normal ∇φ [m], in [-1, 1], plausible
    [-0.02, 0.02]."""
    tilt: Annotated[
        PerItem,
        per_item(
            Quantity("rad", ge=-math.pi / 2, le=math.pi / 2, plausible=(-0.1, 0.1)), "surface"
        ),
    ] = 0.0
    """Rotation of each plane (or cylinder axis) about the tilt axis [rad], in [-π/2, π/2],
    plausible [-0.1, 0.1]."""
    tilt_axis: Annotated[tuple[float, float, float], vector3("-", direction=True)] | None = None
    """Direction of the tilt axis in the world frame (3,), projected as above; None: world x."""


class ContactSpec(Section):
    """How the tool and the true surface touch.

    ``model``: ``"bilateral"`` — rigid, holds the tool on the surface both ways (the scenario's
    own constraint; a stiffness or damping is refused there, see ``"groove"``);
    ``"unilateral"`` — rigid, can only push: the tool may lift off, and an impact reverses the
    normal approach velocity times ``restitution``; ``"compliant"`` — a one-sided
    spring-damper on the penetration δ ≥ 0 (it can only push; unlike ``[plant] kind =
    "compliant"``, which is bilateral): ``law = "spring-damper"``, F = k δ + c δ̇ with damping c
    [N·s/m]; ``law = "hunt-crossley"``, F = k δ + c δ δ̇ with c [N·s/m²] (n = 1; no pull on
    separation); ``"groove"`` — the tool in a slot with compliant walls on both sides,
    F = k δ + c δ̇ for every δ (spring-damper only), which pushes and pulls and never lets go.
    ``friction`` is Coulomb's μ of the tangential force, ‖F_t‖ ≤ μ |F_n| (refused on the
    rigid bilateral constraint).
    """

    _path: ClassVar[str] = "world.contact"
    model: Literal["bilateral", "unilateral", "compliant", "groove"] = "bilateral"
    restitution: Annotated[float, number("-", ge=0.0, le=1.0)] = 0.0
    """Coefficient of restitution e of a unilateral impact [-], in [0, 1]."""
    stiffness: Annotated[float, number("N/m", gt=0.0, le=1e10, plausible=(100.0, 1e7))] | None = (
        None
    )
    """k [N/m], in (0, 1e10], plausible [100, 1e7]; needed by the compliant and groove
    models."""
    damping: Annotated[float, number("N·s/m or N·s/m²", ge=0.0, le=1e10)] | None = None
    """c [N·s/m] (spring-damper, groove) or [N·s/m²] (hunt-crossley), in [0, 1e10]; None: 0."""
    law: Literal["spring-damper", "hunt-crossley"] = "spring-damper"
    """The compliant model's force law."""
    friction: Annotated[float, number("-", ge=0.0, le=10.0, plausible=(-_INF, 1.5))] = 0.0
    """Coulomb friction coefficient μ of the contact [-], in [0, 10], plausible ≤ 1.5."""
    pad_radius: Annotated[float, number("m", gt=0.0, le=1.0, plausible=(1e-3, 0.2))] | None = None
    """The radius a of a pad held flat on the surface (an axis alignment without tilt) [m], in
    (0, 1], plausible [0.001, 0.2]: a groove then holds the pad as a disc on a Winkler layer,
    k and c along the normal, k a²/4 and c a²/4 about its axes
    (:class:`~hybridctl.plant.CompliantPlant`), without the contact's friction; needed for
    orientation rows on a groove."""

    @model_validator(mode="after")
    def _compliant_needs_stiffness(self) -> ContactSpec:
        if self.model in ("compliant", "groove") and self.stiffness is None:
            raise Refused(
                f"the {self.model} model needs a stiffness k > 0 [N/m] (e.g. 1e5)",
                at=("stiffness",),
            )
        if self.model == "groove" and self.law != "spring-damper":
            raise Refused(
                "a groove is a spring-damper on both walls; got 'hunt-crossley' (which cannot "
                "pull), give law = 'spring-damper' or model = 'compliant'",
                at=("law",),
            )
        if self.pad_radius is not None and self.model != "groove":
            raise Refused(
                f"a pad's radius is read by the groove (compliant both ways), which rocks a "
                f"pad held flat; this contact is {self.model!r}: give model = 'groove' or leave "
                "pad_radius out",
                at=("pad_radius",),
            )
        if self.model == "bilateral" and (self.stiffness is not None or self.damping is not None):
            raise Refused(
                "the bilateral contact is rigid and would ignore a stiffness or damping; leave "
                "them out, or give model = 'groove' (compliant both ways)",
                at=("stiffness",),
            )
        return self


_TORQUE = Quantity("N·m", gt=0.0, le=1e5, plausible=(0.1, 1e4))


class ActuatorSpec(Section):
    """The joints' motors."""

    _path: ClassVar[str] = "world.actuators"
    torque_limit: Annotated[
        Annotated[float | tuple[float, ...], _numbers(_TORQUE, "joint")] | Literal["urdf"] | None,
        Field(union_mode="left_to_right"),
        BeforeValidator(lambda value: None if value == "none" else value),
        Expect(
            f'"urdf" (the URDF efforts), {_TORQUE.a_number()} or a list of them (one per joint), '
            'or "none"',
            _TORQUE,
        ),
    ] = None
    """|τ_i| ≤ limit_i [N·m]: ``"urdf"`` (each joint's effort in the URDF), a number, a list
    (one per joint), in (0, 1e5], plausible [0.1, 1e4], or None / ``"none"`` (no limit)."""
    lag: Annotated[float, number("s", ge=0.0, le=1.0, plausible=(-_INF, 0.01))] = 0.0
    """First-order lag of the applied torque behind the command, time constant [s], in [0, 1],
    plausible ≤ 0.01; 0: none."""


class EncoderSpec(Section):
    """The joint encoders."""

    _path: ClassVar[str] = "world.sensors.encoder"
    resolution: (
        Annotated[int, integer("counts/turn", ge=1, le=1e10, plausible=(1024.0, _INF))] | None
    ) = None
    """Counts per turn [counts/turn], in [1, 1e10], plausible ≥ 1024: q is read in steps of
    2π/resolution [rad] (of the same number [m] for a prismatic joint); None: exact."""
    noise: Annotated[float, number("rad", ge=0.0, le=0.1, plausible=(-_INF, 0.001))] = 0.0
    """Standard deviation of white noise on each reading [rad], in [0, 0.1], plausible
    ≤ 0.001."""
    velocity_filter: Annotated[float, number("s", ge=0.0, le=1.0, plausible=(-_INF, 0.02))] = 0.0
    """τ_v of the first-order filter of the velocity estimated from successive readings [s], in
    [0, 1], plausible ≤ 0.02 (:mod:`hybridctl.hardware.encoders`); 0: the raw difference."""


class ForceSensorSpec(Section):
    """The contact-force sensor, which measures λ (m,) [N].

    ``latency = 0`` at ``rate = "control"`` is the ideal sensor: the force of the same instant,
    solved together with the command (today's algebraic loop, which only a simulation can do).
    """

    _path: ClassVar[str] = "world.sensors.force"
    rate: Annotated[
        float | Literal["control"],
        word_or(Quantity("Hz", ge=1.0, le=1e6, plausible=(50.0, 1e4)), "control"),
    ] = "control"
    """Sampling rate [Hz], in [1, 1e6], plausible [50, 1e4], or ``"control"``: one sample per
    control period."""
    latency: Annotated[int, integer("samples", ge=0, le=10_000)] = 0
    """Delay of a reading, in sensor samples [samples], in [0, 1e4]; as a time (where the
    world knows the rate, :class:`World`), in [0, 1] s, plausible ≤ 0.02 s."""
    noise: Annotated[float, number("N", ge=0.0, le=100.0, plausible=(-_INF, 5.0))] = 0.0
    """Standard deviation of white noise on each reading [N], in [0, 100], plausible ≤ 5."""
    bias: Annotated[
        float | tuple[float, ...],
        _numbers(Quantity("N", ge=-1000.0, le=1000.0, plausible=(-10.0, 10.0)), "surface"),
    ] = 0.0
    """Constant offset of the reading, one number or one per surface [N], in [-1000, 1000],
    plausible [-10, 10]."""
    drift: Annotated[float, number("N/√s", ge=0.0, le=10.0, plausible=(-_INF, 0.5))] = 0.0
    """σ_w of the bias's random walk [N/√s], in [0, 10], plausible ≤ 0.5 (after t seconds it
    has moved by σ_w √t, standard deviation); 0: none."""
    resolution: Annotated[float, number("N", ge=0.0, le=10.0, plausible=(-_INF, 1.0))] = 0.0
    """The reading's step [N], in [0, 10], plausible ≤ 1: each sample is rounded to a multiple
    of it; 0: exact."""
    filter: Annotated[float, number("s", ge=0.0, le=1.0, plausible=(-_INF, 0.02))] = 0.0
    """First-order low-pass filter of the reading, time constant [s], in [0, 1], plausible
    ≤ 0.02; 0: none."""


class SensorSpec(Section):
    """The sensors the controller reads."""

    _path: ClassVar[str] = "world.sensors"
    encoder: EncoderSpec = EncoderSpec()
    force: ForceSensorSpec = ForceSensorSpec()


class ControlSpec(Section):
    """When the controller runs (its torque is held between runs: zero-order hold)."""

    _path: ClassVar[str] = "world.control"
    rate: Annotated[
        float | Literal["every-step"],
        word_or(Quantity("Hz", ge=1.0, le=1e6, plausible=(100.0, 1e4)), "every-step"),
    ] = "every-step"
    """Control rate [Hz], in [1, 1e6], plausible [100, 1e4], or ``"every-step"``: once per
    simulation step."""
    delay: Annotated[int, Field(ge=0, le=1), Expect("0 or 1 [control periods]")] = 0
    """Computation delay [control periods], 0 or 1: 0, the torque applies at once; 1, at the
    next control instant."""


class ToolSpec(Section):
    r"""A tool of mass m_t on a wrist force sensor, between the sensor and the contact point.

    The tool is fixed to the constrained frame (the sensor's frame, the flange), its centre of
    mass at ``com`` in that frame; the true arm carries it (``plant.urdf`` gains the link
    ``hybridctl_tool``, a solid sphere of :data:`~hybridctl.hardware.sensors.TOOL_RADIUS` about
    its centre of mass), the controller's model does not. The force sensor then measures, in
    its frame, :math:`R^\top(F_c + m_t (g - a_c))` (contact, weight and inertia) plus its bias
    and noise; ``compensation = "gravity"`` zeroes it in free space at the start and takes the
    tool's weight out (:class:`~hybridctl.hardware.sensors.WristForceSensor`). ``mass = 0``: no
    tool, the sensor measures the contact force λ itself.
    """

    _path: ClassVar[str] = "world.tool"
    mass: Annotated[float, number("kg", ge=0.0, le=100.0, plausible=(-_INF, 10.0))] = 0.0
    """m_t [kg], in [0, 100], plausible ≤ 10; 0: no tool."""
    com: Annotated[
        tuple[float, float, float],
        length_within(Quantity("m", ge=0.0, le=1.0, plausible=(-_INF, 0.3)), "the centre of mass"),
    ] = (0.0, 0.0, 0.0)
    """The tool's centre of mass in the constrained frame (3,) [m], of length in [0, 1],
    plausible ≤ 0.3."""
    compensation: Literal["gravity", "none"] = "gravity"
    """``"gravity"``: the library zeroes the sensor in free space at the start pose and
    subtracts the tool's weight from every reading; ``"none"``: the controller sees the raw
    reading."""

    @model_validator(mode="after")
    def _com_needs_mass(self) -> ToolSpec:
        if self.mass == 0.0 and any(self.com):
            raise Refused(
                "a centre of mass is given for a tool of mass 0; give the tool's mass [kg] > 0, "
                "or leave com out",
                at=("com",),
            )
        return self


# ------------------------------------------------------------------------------------ draws
class DrawnWorld(NamedTuple):
    """The values of a world for an arm of nv links (joints) and m surfaces, drawn."""

    mass_scale: np.ndarray
    """(nv,) [-]."""
    com_shift: np.ndarray
    """(nv, 3) [m], each in its joint's frame."""
    inertia_scale: np.ndarray
    """(nv,) [-]."""
    length_offset: np.ndarray
    """(nv,) [m]."""
    viscous: np.ndarray | None
    """(nv,) [N·m·s/rad], None: the scenario's friction."""
    coulomb: np.ndarray | None
    """(nv,) [N·m], None: the scenario's friction."""
    friction_scale: np.ndarray
    """(nv,) [-]."""
    surface_offset: np.ndarray
    """(m,) [m]."""
    tilt: np.ndarray
    """(m,) [rad]."""

    def describe(self) -> dict[str, Any]:
        """The values as lists (JSON-serialisable)."""
        return {
            name: None if value is None else np.asarray(value).tolist()
            for name, value in self._asdict().items()
        }


def _generator(seed: int, arm: str, key: str, index: int) -> np.random.Generator:
    """The generator of item ``index`` of ``key`` for the arm named ``arm`` (module docstring)."""
    entropy = [seed, zlib.crc32(arm.encode()), zlib.crc32(key.encode()), index]
    return np.random.default_rng(np.random.SeedSequence(entropy))


def _named_components(data: dict[str, Any], prefix: str) -> dict[str, Any]:
    """``data`` with a force sensor, a control interface or a tool given by name
    (``[world.sensors] force = "robotiq-ft300"``, ``[world] control = "ur-rtde"``, ``[world]
    tool = "tool-1kg"``) replaced by its preset's table (:data:`~hybridctl.world.presets.
    SENSOR_PRESETS`, :data:`~hybridctl.world.presets.CONTROL_PRESETS`,
    :data:`~hybridctl.world.presets.TOOL_PRESETS`)."""
    from hybridctl.world.presets import CONTROL_PRESETS, SENSOR_PRESETS, TOOL_PRESETS

    def named(value: Any, presets: Mapping[str, Any], path: str) -> Any:
        if not isinstance(value, str):
            return value
        if value not in presets:
            raise WorldError(path, f"{value!r} is not a preset", f"allowed: {', '.join(presets)}")
        return _plain(presets[value])

    if "control" in data:
        data["control"] = named(data["control"], CONTROL_PRESETS, f"{prefix}.control")
    if "tool" in data:
        data["tool"] = named(data["tool"], TOOL_PRESETS, f"{prefix}.tool")
    sensors = data.get("sensors")
    if isinstance(sensors, Mapping) and "force" in sensors:
        force = named(sensors["force"], SENSOR_PRESETS, f"{prefix}.sensors.force")
        data["sensors"] = {**sensors, "force": force}
    return data


# ------------------------------------------------------------------------------------ world
_LATENCY = Quantity("s", ge=0.0, le=1.0, plausible=(-math.inf, 0.02))
"""The force sensor's latency as a time [s]: a reading a second late is no longer feedback; one
20 ms late is already slower than any sensor of docs/worlds.md (FT 300: 10 ms)."""


class World(Section):
    """What the plant simulates (module docstring). The defaults are the ``nominal`` world.

    Attributes:
        seed: seeds every draw of the world's distributions.
        arm, surface, contact, actuators, sensors, control, tool: the sections.

    A force sensor's latency is also bounded as a time, latency / rate (the sensor's rate, or
    the control rate for ``rate = "control"``), where the rate is known: in [0, 1] s, plausible
    ≤ 0.02 s (:data:`_LATENCY`). A world that is built logs one warning for each of its keys
    outside its plausible band (:func:`~hybridctl.world.values.implausible`).
    """

    _extra_keys: ClassVar[tuple[str, ...]] = ("preset",)
    seed: Annotated[int, integer("-", ge=0)] = 0
    """Seeds every draw of the world's distributions [-], ≥ 0."""
    arm: ArmSpec = ArmSpec()
    surface: SurfaceSpec = SurfaceSpec()
    contact: ContactSpec = ContactSpec()
    actuators: ActuatorSpec = ActuatorSpec()
    sensors: SensorSpec = SensorSpec()
    control: ControlSpec = ControlSpec()
    tool: ToolSpec = ToolSpec()

    @model_validator(mode="after")
    def _latency_in_time(self, info: ValidationInfo) -> World:
        seconds, late = self._latency()
        if seconds is not None and not _LATENCY.admits(seconds):
            raise Refused(
                f"{late}, which is not {_LATENCY.broken(seconds)} s; expected a latency "
                f"{_LATENCY.text()} s (fewer samples, or a faster rate)",
                at=("sensors", "force", "latency"),
            )
        prefix = (info.context or {}).get("prefix", "world")
        found = implausible(self, prefix)
        if seconds is not None and not _LATENCY.is_plausible(seconds, seconds):
            found.append((f"{prefix}.sensors.force.latency", f"{late}, {band(_LATENCY, 's')}"))
        for path, problem in found:
            logger.warning("%s: %s", path, problem)
        return self

    def _latency(self) -> tuple[float | None, str]:
        """The force sensor's latency as a time [s] (None where the rate is not known: the
        sensor's and the control's are ``"control"`` and ``"every-step"``), and in words."""
        force = self.sensors.force
        rate = self.control.rate if force.rate == "control" else force.rate
        if rate == "every-step":
            return None, ""
        seconds = force.latency / float(rate)
        words = f"{number_text(float(rate))} Hz are {number_text(seconds)} s"
        return seconds, f"{force.latency} samples at {words}"

    # ------------------------------------------------------------------------- building
    @classmethod
    def from_table(cls, table: Mapping[str, Any], where: str = "[world]") -> World:
        """A world from a table (a scenario's ``[world]``): ``preset = "<name>"`` starts from a
        preset (:mod:`hybridctl.world.presets`), whose values the other keys override (a
        section's keys one by one; a value, distributions included, as a whole).

        Args:
            table: the world's keys.
            where: the table's name in error messages (``[world]`` → ``world.arm.mass_scale``).

        Raises:
            WorldError: an unknown preset or key, a value of the wrong type or out of its range
                (one line naming the key path, the value and what it accepts). A value in its
                range but outside its plausible band is logged as a warning.
        """
        prefix = where.strip().strip("[]") or "world"
        if not isinstance(table, Mapping):
            raise WorldError(prefix, f"must be a table; got {table!r}")
        data = _named_components(_plain(table), prefix)
        name = data.pop("preset", None)
        if name is not None:
            from hybridctl.world.presets import PRESETS

            if name not in PRESETS:
                raise WorldError(
                    f"{prefix}.preset",
                    f"{name!r} is not a preset",
                    f"allowed: {', '.join(PRESETS)}",
                )
            data = merge(cls, _plain(PRESETS[name]), data)
        try:
            return cls.model_validate(data, context={"prefix": prefix})
        except ValidationError as error:
            raise world_error(fault(error, cls), cls, prefix) from None

    @classmethod
    def preset(cls, name: str) -> World:
        """A preset world by name (``"nominal"``, ``"realistic"``; see
        :mod:`hybridctl.world.presets`)."""
        return cls.from_table({"preset": name})

    @classmethod
    def from_file(cls, path: str | Path) -> World:
        """A world from a TOML file whose top-level table is the world, or which has a
        ``[world]`` table (a scenario file).

        Raises:
            WorldError: no such file, not TOML, or an invalid world (the message starts with
                the file's path).
        """
        path = Path(path)
        if not path.is_file():
            raise WorldError("", f"no world file at '{path}'")
        try:
            table = read_toml(path)
        except UnreadableToml as error:
            raise WorldError("", str(error)) from None
        if isinstance(table.get("world"), Mapping):
            table = table["world"]
        try:
            return cls.from_table(table)
        except WorldError as error:
            raise WorldError(error.path, f"(in {path}) {error.problem}", error.expected) from None

    # --------------------------------------------------------------------------- drawing
    def draw(self, nv: int, m: int, arm: str = "") -> DrawnWorld:
        """The world's values for the arm named ``arm`` of nv links (and joints) and m surfaces
        (the name seeds its draws, module docstring).

        Raises:
            WorldError: a list whose length is not nv (or m), or a normal draw out of its key's
                range (a mass scale ≤ 0 or > 100).
        """
        spec, surface = self.arm, self.surface

        def items(section: Section, name: str, n: int, item: str) -> np.ndarray:
            key = f"{section._path.removeprefix('world.')}.{name}"
            domain = quantity_of(type(section), name)  # the range the key declares
            if domain is None:  # a per-item key declared without its Quantity: the library's
                raise TypeError(f"{key} declares no Quantity (its unit and range)")
            return self._items(key, getattr(section, name), n, item, domain, arm)

        def friction(name: str) -> np.ndarray | None:
            return None if getattr(spec, name) is None else items(spec, name, nv, "joint")

        return DrawnWorld(
            mass_scale=items(spec, "mass_scale", nv, "link"),
            com_shift=self._com_shifts(nv, arm),
            inertia_scale=items(spec, "inertia_scale", nv, "link"),
            length_offset=items(spec, "length_offset", nv, "joint"),
            viscous=friction("viscous"),
            coulomb=friction("coulomb"),
            friction_scale=items(spec, "friction_scale", nv, "joint"),
            surface_offset=items(surface, "offset", m, "surface"),
            tilt=items(surface, "tilt", m, "surface"),
        )

    def _items(
        self, key: str, value: Any, n: int, item: str, domain: Quantity, arm: str
    ) -> np.ndarray:
        if isinstance(value, tuple):
            if len(value) != n:
                raise WorldError(
                    f"world.{key}",
                    f"a list of {len(value)} values for {n} {item}s",
                    f"give one per {item} ({n}), or one number for all",
                )
            return np.array(value, dtype=float)
        if isinstance(value, Distribution):
            draws = np.array([value.sample(_generator(self.seed, arm, key, i)) for i in range(n)])
            bad = [i for i in range(n) if not domain.admits(float(draws[i]))]
            if bad:
                raise WorldError(
                    f"world.{key}",
                    f"the draw for {item} {bad[0]} is {draws[bad[0]]:.6g}, not {domain.text()} "
                    f"(seed {self.seed})",
                    "narrow the distribution (a uniform or log-uniform one stays within its "
                    "bounds)",
                )
            return draws
        return np.full(n, float(value))

    def _com_shifts(self, nv: int, arm: str) -> np.ndarray:
        value = self.arm.com_shift
        if isinstance(value, tuple) and value and isinstance(value[0], tuple):
            if len(value) != nv:
                raise WorldError(
                    "world.arm.com_shift",
                    f"a list of {len(value)} shifts for {nv} links",
                    f"give one 3-vector per link ({nv}), or a length for all",
                )
            return np.array(value, dtype=float)
        domain = _COM_SHIFT
        lengths = self._items("arm.com_shift", value, nv, "link", domain, arm)
        shifts = np.zeros((nv, 3))
        for i in range(nv):
            if lengths[i] != 0.0:
                generator = _generator(self.seed, arm, "arm.com_shift.direction", i)
                direction = generator.normal(size=3)
                shifts[i] = lengths[i] * direction / np.linalg.norm(direction)
        return shifts

    # ------------------------------------------------------------------------ description
    def describe(
        self, nv: int | None = None, m: int | None = None, arm: str = ""
    ) -> dict[str, Any]:
        """The world as a JSON-serialisable table: its seed, its keys (``spec``, which
        :meth:`from_table` reads back) and, given nv and m, the values drawn for ``arm``
        (``drawn``)."""
        return {
            "seed": self.seed,
            "spec": self.model_dump(mode="json"),
            "drawn": None if nv is None or m is None else self.draw(nv, m, arm).describe(),
        }


# ------------------------------------------------------------------------------- helpers
def _plain(value: Any) -> Any:
    """Nested mappings as dicts (a preset's tables are read-only mappings)."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value
