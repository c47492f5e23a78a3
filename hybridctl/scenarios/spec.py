"""Scenarios described as data (a TOML file or a dict): robot, surfaces, reference, gains, plant.

The whole description is validated before anything is loaded or simulated, against the schema
declared once in :mod:`hybridctl.scenarios.schema` (each key's type, range and unit): a misspelt
key, a value of the wrong type (a word or a numeric string where a number is expected), out of its
range or inconsistent with another (the claims window outside [0, t_end), t_end < dt) raises
:class:`~hybridctl.scenarios.schema.ScenarioKeyError`, a
:class:`~hybridctl.exceptions.ScenarioError` of one line naming the key path, the value given and
what the key accepts. Then the robot is loaded and what depends on it is checked (the posture's
size, the gains' sizes, the joints named, a frame that does not exist, a path out of reach). The
file format, section by section::

    name = "ur5-plane"                 # required
    description = "…"
    [robot]        model (name or URDF path, required), ee_frame, locked_joints, chain (a frame:
                   the limb to keep of a larger robot), gravity [m/s²]
    [constraint]   frame, offset [m], independent_joints, branch_hint, surfaces (required: a list
                   of tables)
      [[constraint.surfaces]]  kind = "plane" (point [m], normal) | "sphere" (center [m],
                               radius [m]) | "cylinder" (point [m], axis, radius [m])
                               | "expression" (phi: φ(x, y, z) as text, name)
      [[constraint.orientation]]  rows on the tool's rotation, held with the surfaces:
                               kind = "axis-alignment" (axis, surface, tilt [rad], tilt_axis)
                               | "fixed-axis" (axis, direction) | "fixed-orientation"
                               (rotation) | "surface-orientation" (surface, direction,
                               rotation); frame (default: [constraint] frame). An axis or a
                               direction is "x", "y", "z", "-x", "-y", "-z" or 3 numbers;
                               surface the index of a [[constraint.surfaces]] entry
      [constraint.motion]  the known motion carrying every surface (no orientation tables):
                               kind = "translation" (velocity [m/s], acceleration [m/s²],
                               ramp [s]) | "rotation" (axis, rate [rad/s], centre [m]); the
                               reference is then drawn on the surfaces at rest and carried
    [reference]    kind = "circle" (center [m], radius [m], normal, period [s], ramp [s])
                   | "line" (start [m], end [m], period [s]); and force [N], force_ramp [s],
                   posture [rad] (the redundancy target and IK start), sample_dt [s], end_margin [s]
                   force = 10: the surface PUSHES the tool with 10 N, along the surface's
                   outward normal (one number, or one per surface; < 0 is a pull, which only
                   a bilateral constraint can make). Outward is the side of the surface the
                   tool is on, read from the posture: n_out = sign(φ(x(posture))) ∇φ. With
                   eq. (1) the surface acts on the tool with −λ∇φ, so the commanded
                   λ_d = −force · sign(φ(x(posture))); a posture whose tool point lies on a
                   surface (|φ| ≤ 1e-6 m) takes the side ∇φ points to (a plane's normal as
                   written is then the outward one). See hybridctl.world.sign.
    [controller]   name (a key of hybridctl.registry.CONTROLLERS; without a [controller] table
                   or a name, registry.DEFAULT_CONTROLLER, fnn-smc-sampled, the library's law
                   with gains sized for the arm and the run), and that law's gains (the fields
                   of its gains dataclass, with their units)
    [plant]        kind = "rigid" (formulation, baumgarte [1/s]) | "compliant" (stiffness [N/m],
                   damping [N·s/m]); friction = {viscous, coulomb, smoothing_velocity}
    [simulation]   t_end [s] (≥ dt), dt [s], integrator, sensor = "ideal" | "sampled" | a table
                   {kind = "sampled", noise [N], filter [s]} (as [world.sensors.force] names them)
    [claims]       t_from [s] (in [0, t_end)), position_mm, force_N, phi_m (the bounds the run
                   must meet)

Lengths in m, angles in rad, forces in N, times in s.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import robots
from constraints import (
    CombinedConstraint,
    Constraint,
    ConstraintError,
    MovingSurface,
    MovingSurfaceConstraint,
    Surface,
    SurfaceConstraint,
    tool_point,
)
from hybridctl import registry
from hybridctl.exceptions import InvalidParameterError, ScenarioError
from hybridctl.plant import JointFriction
from hybridctl.references import CarriedPathReference, ForceProfile
from hybridctl.references.task_space import TaskSpaceReference, circle_path, line_path
from hybridctl.results.result import SimulationResult
from hybridctl.scenarios.base import Claim, Scenario, finite_claim, residual_claim
from hybridctl.scenarios.schema import (
    ForceProfileTable,
    ScenarioKeyError,
    ScenarioSpec,
    SurfaceTable,
    check_against_robot,
    key_path,
    run_timing,
    validate_spec,
)
from hybridctl.simulation.library_kernels import compile_library_kernels
from hybridctl.toml_file import UnreadableToml, read_toml
from hybridctl.world.sign import tool_sides
from hybridctl.world.spec import World

__all__ = ["build_scenario", "load_spec", "task_space_claims"]

logger = logging.getLogger(__name__)


def load_spec(path: str | Path) -> dict[str, Any]:
    """Read a scenario TOML file (no validation yet: see :func:`build_scenario`); a relative
    URDF path in [robot] model is taken relative to the file's folder."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"no scenario file at '{path}'")
    try:
        spec = read_toml(path)
    except UnreadableToml as error:
        raise ScenarioError(str(error)) from None
    robot = spec.get("robot")
    if isinstance(robot, dict) and "model" in robot:  # a relative URDF path: the file's folder
        robot["model"] = robots.resolve_model(robot["model"], path.parent)
    return spec


def _choice(value: Any, allowed: Mapping[str, Any] | set[str], key: str) -> str:
    if value not in allowed:
        raise ScenarioError(
            f"{key} = {value!r} is not known; allowed: {', '.join(sorted(allowed))}"
        )
    return str(value)


def _surface(table: Any, index: int) -> Surface:
    """The surface of a validated ``[[constraint.surfaces]]`` entry (or the Surface given)."""
    if isinstance(table, Surface):
        return table
    if not isinstance(table, SurfaceTable):
        where = key_path(("constraint", "surfaces", index))
        raise ScenarioError(f"{where}: not a surface: {table!r}")
    try:
        return table.surface()
    except ConstraintError as error:
        raise ScenarioError(f"{key_path(('constraint', 'surfaces', index))}: {error}") from None


def _load_constraint(table: ScenarioSpec) -> Constraint:
    """The robot and its constraint (the surfaces' point, and the orientation rows held with
    it, as one :class:`~constraints.CombinedConstraint`), with the keys that depend on the
    robot checked."""
    robot_table, constraint_table = table.robot, table.constraint
    try:
        arm = robots.load(
            robot_table.model,
            ee_frame=robot_table.ee_frame,
            gravity=None if robot_table.gravity is None else list(robot_table.gravity),
            locked_joints=robot_table.locked_joints,
            chain=robot_table.chain,
        )
    except robots.RobotError as error:
        raise ScenarioError(f"[robot]: {error}") from None
    surfaces = [_surface(s, i) for i, s in enumerate(constraint_table.surfaces)]
    offset = None if constraint_table.offset is None else list(constraint_table.offset)
    orientations = []
    for index, entry in enumerate(constraint_table.orientation):
        try:
            orientations.append(entry.constraint(arm, surfaces, constraint_table.frame, offset))
        except (robots.RobotError, ConstraintError) as error:
            where = key_path(("constraint", "orientation", index))
            raise ScenarioError(f"{where} ({entry.kind}): {error}") from None
    check_against_robot(table, arm, len(surfaces) + sum(part.m for part in orientations))
    independent, hint = constraint_table.independent_joints, constraint_table.branch_hint
    try:
        if constraint_table.motion is not None:
            motion = constraint_table.motion.motion()
            return MovingSurfaceConstraint(
                arm, [MovingSurface(surface, motion) for surface in surfaces],
                constraint_table.frame, offset, independent_joints=independent, branch_hint=hint,
            )  # fmt: skip
        if not orientations:
            return SurfaceConstraint(
                arm, surfaces, constraint_table.frame, offset,
                independent_joints=independent, branch_hint=hint,
            )  # fmt: skip
        point = SurfaceConstraint(arm, surfaces, constraint_table.frame, offset)
        return CombinedConstraint(
            [point, *orientations], independent_joints=independent, branch_hint=hint
        )
    except (robots.RobotError, ConstraintError) as error:
        raise ScenarioError(f"[constraint]: {error}") from None


def build_scenario(
    spec: Mapping[str, Any],
    *,
    t_end: float | None = None,
    dt: float | None = None,
    controller: str | None = None,
    plant: str | None = None,
    sensor: str | None = None,
    world: World | None = None,
) -> Scenario:
    """Validate a scenario description and build everything it needs (before simulating).

    Keyword arguments override the description (the command line's options) and are checked
    the same way; ``world`` replaces the description's ``[world]``. A controller (plant) named
    here whose gains (settings) are of another kind than the described one's runs with its own
    defaults.

    Raises:
        ScenarioError: the first problem found (:class:`~hybridctl.scenarios.schema.
            ScenarioKeyError` for a key of the description), before anything runs.
    """
    table = validate_spec(spec)
    controllers = registry.CONTROLLERS
    controller_spec = dict(spec.get("controller") or {})
    described = str(controller_spec.pop("name", registry.DEFAULT_CONTROLLER))
    name = described if controller is None else _choice(controller, controllers, "controller")
    if controllers[name].gains is not controllers[described].gains:
        controller_spec = {}  # the described gains belong to another law: use name's defaults
    plant_kind = table.plant.kind if plant is None else _choice(plant, registry.PLANTS, "plant")
    described_sensor, noise, filter_time_constant = table.simulation.sensor_settings()
    sensor_kind = (
        described_sensor if sensor is None else _choice(sensor, registry.SENSORS, "sensor")
    )
    t_end, dt = run_timing(table, t_end, dt)

    constraint = _load_constraint(table)  # the robot's keys checked before any compilation
    compile_library_kernels(orientation=bool(table.constraint.orientation))  # on both cores
    reference = _reference(dict(spec["reference"]), constraint, t_end)
    try:
        control = registry.controller(name, constraint, reference, controller_spec)
    except (InvalidParameterError, TypeError) as error:
        raise ScenarioError(f"[controller] ({name}): {error}") from None

    plant_spec = dict(spec.get("plant") or {})
    friction_spec = dict(plant_spec.get("friction") or {})
    plant_settings = {k: v for k, v in plant_spec.items() if k not in ("kind", "friction")}
    if plant_kind != table.plant.kind:
        plant_settings = {}  # the described settings belong to another plant: its defaults
    if plant_kind == "mujoco":
        plant_settings["dt"] = dt
    try:
        friction = JointFriction(**friction_spec)
        plant_object = registry.plant(plant_kind, constraint, friction, None, plant_settings)
    except InvalidParameterError as error:
        raise ScenarioError(f"[plant]: {error}") from None

    simulation = table.simulation
    sensor_object = registry.sensor(sensor_kind, noise, filter_time_constant)
    claims = table.claims
    bounds: dict[str, Any] = {
        "t_from": claims.t_from,
        "position_mm": claims.position_mm,
        "force_N": claims.force_N,
        "phi_m": claims.phi_m,
        "orientation_deg": claims.orientation_deg,
    }
    if "t_from" not in claims.model_fields_set:
        bounds["t_from"] = min(claims.t_from, 0.5 * t_end)
    elif claims.t_from >= t_end:
        logger.info(
            "the run is shortened to %g s, before the claims window (t ≥ %g s): its claims are "
            "measured over the whole run",
            t_end,
            claims.t_from,
        )
        bounds["t_from"] = 0.0
    return Scenario(
        name=table.name,
        description=table.description or table.name,
        constraint=constraint,
        plant=plant_object,
        controller=control,
        q0=reference.q0,
        v0=None,
        t_end=t_end,
        dt=dt,
        sensor=sensor_object,
        integrator=simulation.integrator,
        claims=lambda result: task_space_claims(result, reference, constraint, bounds),
        settings={
            "spec": _jsonable(spec),
            "controller": name,
            "plant": plant_kind,
            "sensor": sensor_kind,
        },
        world=world
        if world is not None
        else (None if spec.get("world") is None else World.from_table(spec["world"])),
        sides=tool_sides(
            constraint,
            np.asarray(spec["reference"].get("posture", constraint.robot.neutral()), dtype=float),
        ),
    )


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, Surface):
        return value.describe()
    return value


_PATTERN_KEYS = {
    "raster": ("width", "height", "spacing", "speed"),
    "spiral": ("inner_radius", "outer_radius", "pitch", "speed"),
    "lissajous": ("a", "b", "frequency_u", "frequency_v", "duration"),
}
"""The positional keys of each pattern kind, in the order its class takes them."""


def _path(spec: dict[str, Any], constraint: Constraint) -> Any:
    """The [reference] table's path: a circle or a line in space, or a pattern in a surface's
    (u, v) chart (:mod:`hybridctl.references.patterns`), on the tool point's surfaces (at rest,
    for surfaces that move: the path is then in their own coordinates, carried with them)."""
    from hybridctl.references import Lissajous, Raster, Spiral, Waypoints

    constraint, _ = tool_point(constraint)
    surfaces = [getattr(surface, "surface", surface) for surface in constraint.surfaces]
    kind = spec["kind"]
    if kind == "circle":
        center = np.asarray(spec["center"], dtype=float)
        normal = spec.get("normal") or surfaces[0].gradient(center).tolist()
        return circle_path(
            center, float(spec["radius"]), normal, float(spec["period"]),
            float(spec.get("ramp", 1.0)),
        )  # fmt: skip
    if kind == "line":
        return line_path(spec["start"], spec["end"], float(spec["period"]))
    index = int(spec.get("surface", 0))
    if index >= len(surfaces):
        raise ScenarioKeyError(
            f"reference.surface = {index}: expected the index of one of the constraint's "
            f"{len(surfaces)} surface(s), from 0",
            "reference.surface",
            index,
        )
    surface, center, u_axis = surfaces[index], spec["center"], spec.get("u_axis")
    if kind == "waypoints":
        return Waypoints(
            surface, center, spec["points"], spec.get("times"), spec.get("speeds"),
            u_axis=u_axis,
        )  # fmt: skip
    pattern = {"raster": Raster, "spiral": Spiral, "lissajous": Lissajous}[kind]
    extra = {"phase": float(spec["phase"])} if "phase" in spec else {}
    return pattern(
        surface, center, *(float(spec[key]) for key in _PATTERN_KEYS[kind]), u_axis=u_axis,
        ramp=float(spec.get("ramp", 0.5)), **extra,
    )  # fmt: skip


def _reference(spec: dict[str, Any], constraint: Constraint, t_end: float) -> TaskSpaceReference:
    """The [reference] table as a :class:`TaskSpaceReference`; ``force`` (or the
    ``force_profile``) is the push of each surface on the tool [N] (module docstring), turned
    into λ_d = −force · sign(φ(x(posture)))."""
    from hybridctl.world.sign import push_to_multiplier

    robot = constraint.robot
    posture = np.asarray(spec.get("posture", robot.neutral()), dtype=float)
    if posture.shape != (robot.nq,):
        raise ScenarioError(
            f"[reference] posture must have {robot.nq} entries (the joints "
            f"{', '.join(robot.joint_names)}); got {len(posture)}"
        )
    path = _path(spec, constraint)
    try:
        constraint.nullspace_info(constraint.project(posture))
    except ConstraintError as error:
        raise ScenarioError(f"[reference] posture: {error}") from None
    profile = spec.get("force_profile")
    if profile is None:
        force: Any = push_to_multiplier(
            spec.get("force", 10.0), constraint, posture, "[reference] force"
        )
        force_ramp: float | None = float(spec.get("force_ramp", 0.5))
    else:
        table = ForceProfileTable.model_validate(profile)
        pushes = table.profile()
        if pushes is None:  # per waypoint: the path's own waypoints
            pushes = ForceProfile.per_waypoint(
                path, table.forces, transition=table.transition, initial=table.initial
            )
        force = pushes.scaled(push_to_multiplier(1.0, constraint, posture, "[reference] force"))
        force_ramp = None
    carried = isinstance(constraint, MovingSurfaceConstraint)
    return (CarriedPathReference if carried else TaskSpaceReference)(
        constraint,  # type: ignore[arg-type]
        path,
        force,
        t_end=t_end,
        posture=posture,
        sample_dt=float(spec.get("sample_dt", 2e-3)),
        end_margin=float(spec.get("end_margin", 0.25)),
        force_ramp=force_ramp,
    )


def task_space_claims(
    result: SimulationResult,
    reference: TaskSpaceReference,
    constraint: Constraint,
    bounds: Mapping[str, Any],
) -> list[Claim]:
    """Tool-point tracking on the surface (mm), force and constraint figures of a run."""
    t_from = float(bounds.get("t_from", 1.0))
    late = result.t >= t_from
    point, _ = tool_point(constraint)
    points = np.array([point.point(q) for q in result.q[late]])
    position_mm = float(
        np.linalg.norm(points - reference.point(result.t[late]), axis=1).max() * 1e3
    )
    force = result.force_tracking_error(t_from)
    phi = result.surface_violation(t_from)
    residual = result.dynamics_residual(None if "world" in result.metadata else constraint)

    nominal = result.had_world  # the world holds its true surfaces to the bounds (report)

    def verdict(value: float, bound: Any) -> bool | None:
        return None if bound is None or nominal else bool(value <= float(bound))

    def claimed(bound: Any, unit: str) -> str:
        return "—" if nominal else _bound(bound, unit)

    on = "on the nominal surface" if nominal else "on the surface"
    note = f"t ≥ {t_from} s"
    model_note = note + (", the controller's model of the surfaces" if nominal else "")
    return [
        Claim(
            f"tool-point error {on}",
            claimed(bounds.get("position_mm"), "mm"),
            position_mm,
            "mm",
            verdict(position_mm, bounds.get("position_mm")),
            "max ‖x(q) − x_d‖, " + model_note,
            kind="tool",
        ),
        Claim(
            "normal force error (λ, nominal model)" if nominal else "normal force error",
            claimed(bounds.get("force_N"), "N"),
            force,
            "N",
            verdict(force, bounds.get("force_N")),
            "max |λ − λ_d|, " + model_note,
            kind="force",
        ),
        Claim(
            f"constraint violation {on}" if nominal else "constraint violation",
            claimed(bounds.get("phi_m"), "m"),
            phi,
            "m",
            verdict(phi, bounds.get("phi_m")),
            "max |Φ(q)|, " + model_note,
            kind="constraint",
        ),
        *_orientation_claims(result, t_from, bounds, on, model_note, nominal),
        Claim(
            "joint tracking error",
            "—",
            float(result.joint_tracking_error(t_from).max()),
            "rad",
            None,
            "max over joints of max |q − q_d|, " + note,
        ),
        finite_claim(result),
        residual_claim(residual),
    ]


def _orientation_claims(
    result: SimulationResult,
    t_from: float,
    bounds: Mapping[str, Any],
    on: str,
    note: str,
    nominal: bool,
) -> list[Claim]:
    """The orientation rows' claim, max θ [deg] (:meth:`SimulationResult.orientation_errors`),
    for a constraint with them; none otherwise."""
    angles = result.orientation_errors(t_from)
    if angles.shape[1] == 0:
        return []
    degrees = float(np.degrees(angles.max())) if angles.size else 0.0
    bound = bounds.get("orientation_deg")
    return [
        Claim(
            f"orientation error {on}",
            "—" if nominal else _bound(bound, "deg"),
            degrees,
            "deg",
            None if bound is None or nominal else bool(degrees <= float(bound)),
            "max θ = 2 arctan(‖Φ‖/2), the held axis to its target (the surface normal), " + note,
            kind="orientation",
        )
    ]


def _bound(value: Any, unit: str) -> str:
    return "—" if value is None else f"≤ {value} {unit}"
