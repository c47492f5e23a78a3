"""Scenarios described as data (a TOML file or a dict): robot, surfaces, reference, gains, plant.

Every key is validated before anything is simulated: a misspelt key, an unknown value, a frame
that does not exist or a path out of reach raise :class:`~hybridctl.exceptions.ScenarioError`
naming the key and what would be allowed. The file format, section by section::

    name = "ur5-plane"                 # required
    description = "…"
    [robot]        model (name or URDF path, required), ee_frame, locked_joints, gravity
    [constraint]   frame, offset, independent_joints, surfaces (required: a list of tables)
      [[constraint.surfaces]]  kind = "plane" (point, normal) | "sphere" (center, radius)
                               | "cylinder" (point, axis, radius)
    [reference]    kind = "circle" (center, radius, normal, period, ramp)
                   | "line" (start, end, period); and force [N], force_ramp [s],
                   posture [rad] (the redundancy target and IK start), sample_dt [s]
                   force = 10: the surface PUSHES the tool with 10 N, along the surface's
                   outward normal (one number, or one per surface; < 0 is a pull, which only
                   a bilateral constraint can make). Outward is the side of the surface the
                   tool is on, read from the posture: n_out = sign(φ(x(posture))) ∇φ. With
                   eq. (1) the surface acts on the tool with −λ∇φ, so the commanded
                   λ_d = −force · sign(φ(x(posture))); a posture whose tool point lies on a
                   surface (|φ| ≤ 1e-6 m) takes the side ∇φ points to (a plane's normal as
                   written is then the outward one). See hybridctl.world.sign.
    [controller]   name (a key of hybridctl.registry.CONTROLLERS), and that law's gains
    [plant]        kind = "rigid" (formulation, baumgarte) | "compliant" (stiffness, damping);
                   friction = {viscous, coulomb, smoothing_velocity}
    [simulation]   t_end [s], dt [s], integrator, sensor = "ideal" | "sampled",
                   sensor_filter [s], sensor_noise [N]
    [claims]       t_from [s], position_mm, force_N, phi_m (the bounds the run must meet)

Lengths in m, angles in rad, forces in N, times in s.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import robots
from constraints import (
    ConstraintError,
    Cylinder,
    Plane,
    Sphere,
    Surface,
    SurfaceConstraint,
)
from hybridctl import registry
from hybridctl.exceptions import InvalidParameterError, ScenarioError
from hybridctl.integrators import INTEGRATORS
from hybridctl.plant import JointFriction
from hybridctl.result import SimulationResult
from hybridctl.scenarios.base import Claim, Scenario
from hybridctl.task_reference import TaskSpaceReference, circle_path, line_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["build_scenario", "load_spec", "task_space_claims"]

logger = logging.getLogger(__name__)

_SECTIONS = {
    "": {
        "name",
        "description",
        "robot",
        "constraint",
        "reference",
        "controller",
        "plant",
        "simulation",
        "claims",
    },
    "robot": {"model", "ee_frame", "locked_joints", "gravity"},
    "constraint": {"frame", "offset", "independent_joints", "branch_hint", "surfaces"},
    "reference": {
        "kind",
        "center",
        "radius",
        "normal",
        "period",
        "ramp",
        "start",
        "end",
        "force",
        "force_ramp",
        "posture",
        "sample_dt",
    },
    "plant": {
        "kind",
        "formulation",
        "baumgarte",
        "stiffness",
        "damping",
        "friction",
        "tool_radius",
        "contact",
        "solid_sides",
    },
    "friction": {"viscous", "coulomb", "smoothing_velocity"},
    "simulation": {"t_end", "dt", "integrator", "sensor", "sensor_filter", "sensor_noise"},
    "claims": {"t_from", "position_mm", "force_N", "phi_m"},
}
_SURFACES = {
    "plane": {"point", "normal"},
    "sphere": {"center", "radius"},
    "cylinder": {"point", "axis", "radius"},
}


def load_spec(path: str | Path) -> dict[str, Any]:
    """Read a scenario TOML file (no validation yet: see :func:`build_scenario`); a relative
    URDF path in [robot] model is taken relative to the file's folder."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"no scenario file at '{path}'")
    try:
        spec = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"'{path}' is not valid TOML: {error}") from None
    robot = spec.get("robot")
    if isinstance(robot, dict) and "model" in robot:  # a relative URDF path: the file's folder
        robot["model"] = robots.resolve_model(robot["model"], path.parent)
    return spec


def _check_keys(table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"unknown key '{key}' in {where or 'the top level'}; allowed: "
                f"{', '.join(sorted(allowed))}"
            )


def _section(spec: Mapping[str, Any], name: str, required: bool = False) -> dict[str, Any]:
    value = spec.get(name)
    if value is None:
        if required:
            raise ScenarioError(f"the scenario needs a [{name}] section")
        return {}
    if not isinstance(value, Mapping):
        raise ScenarioError(f"[{name}] must be a table; got {value!r}")
    _check_keys(value, _SECTIONS[name], f"[{name}]")
    return dict(value)


def _choice(value: Any, allowed: Mapping[str, Any] | set[str], key: str) -> str:
    if value not in allowed:
        raise ScenarioError(
            f"{key} = {value!r} is not known; allowed: {', '.join(sorted(allowed))}"
        )
    return str(value)


def _surface(table: Any, index: int) -> Surface:
    if isinstance(table, Surface):
        return table
    where = f"[[constraint.surfaces]] #{index + 1}"
    if not isinstance(table, Mapping) or "kind" not in table:
        raise ScenarioError(f"{where} must be a table with a 'kind'")
    kind = _choice(table["kind"], _SURFACES, f"{where} kind")
    _check_keys(table, _SURFACES[kind] | {"kind"}, where)
    missing = _SURFACES[kind] - set(table)
    if missing:
        raise ScenarioError(f"{where} ({kind}) is missing {', '.join(sorted(missing))}")
    try:
        if kind == "plane":
            return Plane(table["point"], table["normal"])
        if kind == "sphere":
            return Sphere(table["center"], table["radius"])
        return Cylinder(table["point"], table["axis"], table["radius"])
    except ConstraintError as error:
        raise ScenarioError(f"{where}: {error}") from None


def build_scenario(
    spec: Mapping[str, Any],
    *,
    t_end: float | None = None,
    dt: float | None = None,
    controller: str | None = None,
    plant: str | None = None,
    sensor: str | None = None,
) -> Scenario:
    """Validate a scenario description and build everything it needs (before simulating).

    Keyword arguments override the description (the command line's options).
    """
    _check_keys(spec, _SECTIONS[""], "")
    if "name" not in spec:
        raise ScenarioError("the scenario needs a 'name'")
    robot_spec = _section(spec, "robot", required=True)
    constraint_spec = _section(spec, "constraint", required=True)
    reference_spec = _section(spec, "reference", required=True)
    plant_spec = _section(spec, "plant")
    simulation = _section(spec, "simulation")
    claims_spec = _section(spec, "claims")
    controller_spec = dict(spec.get("controller") or {})
    controllers = registry.CONTROLLERS
    described = _choice(controller_spec.pop("name", "fnn-smc"), controllers, "[controller] name")
    _check_keys(controller_spec, controllers[described].keys, f"[controller] ({described})")
    name = described if controller is None else _choice(controller, controllers, "controller")
    if controllers[name].gains is not controllers[described].gains:
        controller_spec = {}  # the described gains belong to another law: use name's defaults

    if "model" not in robot_spec:
        raise ScenarioError("[robot] needs a 'model' (a model name or a URDF path)")
    try:
        arm = robots.load(
            robot_spec["model"],
            ee_frame=robot_spec.get("ee_frame"),
            gravity=robot_spec.get("gravity"),
            locked_joints=robot_spec.get("locked_joints", ()),
        )
        surfaces_spec = constraint_spec.get("surfaces")
        if not surfaces_spec:
            raise ScenarioError("[constraint] needs at least one [[constraint.surfaces]]")
        surfaces = [_surface(s, i) for i, s in enumerate(surfaces_spec)]
        constraint = SurfaceConstraint(
            arm,
            surfaces,
            constraint_spec.get("frame"),
            constraint_spec.get("offset"),
            independent_joints=constraint_spec.get("independent_joints"),
            branch_hint=constraint_spec.get("branch_hint"),
        )
    except robots.RobotError as error:
        raise ScenarioError(f"[robot]/[constraint]: {error}") from None

    t_end = float(t_end if t_end is not None else simulation.get("t_end", 10.0))
    dt = float(dt if dt is not None else simulation.get("dt", 5e-4))
    reference = _reference(reference_spec, constraint, t_end)
    try:
        control = registry.controller(name, constraint, reference, controller_spec)
    except (InvalidParameterError, TypeError) as error:
        raise ScenarioError(f"[controller] ({name}): {error}") from None

    plant_kind = _choice(plant or plant_spec.get("kind", "rigid"), registry.PLANTS, "[plant] kind")
    friction_spec = dict(plant_spec.get("friction") or {})
    _check_keys(friction_spec, _SECTIONS["friction"], "[plant.friction]")
    plant_settings = {k: v for k, v in plant_spec.items() if k not in ("kind", "friction")}
    if plant_kind == "mujoco":
        plant_settings["dt"] = dt
    if plant_kind == "rigid" and "formulation" in plant_settings:
        _choice(plant_settings["formulation"], {"kkt", "reduced"}, "[plant] formulation")
    try:
        friction = JointFriction(**friction_spec)
        plant_object = registry.plant(plant_kind, constraint, friction, None, plant_settings)
    except InvalidParameterError as error:
        raise ScenarioError(f"[plant]: {error}") from None

    sensor_kind = _choice(
        sensor or simulation.get("sensor", "ideal"), registry.SENSORS, "[simulation] sensor"
    )
    sensor_object = registry.sensor(
        sensor_kind,
        float(simulation.get("sensor_noise", 0.0)),
        float(simulation.get("sensor_filter", 0.0)),
    )
    integrator = _choice(
        simulation.get("integrator", "semi-implicit-euler"), INTEGRATORS, "[simulation] integrator"
    )
    bounds = {"t_from": 1.0, "position_mm": None, "force_N": None, "phi_m": None, **claims_spec}
    t_from, own_t_end = bounds["t_from"], float(simulation.get("t_end", 10.0))
    if not (isinstance(t_from, int | float) and 0.0 <= t_from < own_t_end):
        raise ScenarioError(
            f"[claims] t_from = {t_from!r} s must lie in [0, t_end = {own_t_end:g} s): the claims "
            "are measured from t_from on; run longer ([simulation] t_end) or set [claims] t_from"
        )
    if t_from >= t_end:
        logger.warning(
            "the run is shortened to %g s, before the claims window (t ≥ %g s): its claims are "
            "measured over the whole run",
            t_end,
            t_from,
        )
        bounds["t_from"] = 0.0
    return Scenario(
        name=str(spec["name"]),
        description=str(spec.get("description", spec["name"])),
        constraint=constraint,
        plant=plant_object,
        controller=control,
        q0=reference.q0,
        v0=None,
        t_end=t_end,
        dt=dt,
        sensor=sensor_object,
        integrator=integrator,
        claims=lambda result: task_space_claims(result, reference, constraint, bounds),
        settings={
            "spec": _jsonable(spec),
            "controller": name,
            "plant": plant_kind,
            "sensor": sensor_kind,
        },
    )


def _tuples(table: Mapping[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, Surface):
        return value.describe()
    return value


def _reference(
    spec: dict[str, Any], constraint: SurfaceConstraint, t_end: float
) -> TaskSpaceReference:
    """The [reference] table as a :class:`TaskSpaceReference`; ``force`` is the push of each
    surface on the tool [N] (module docstring), turned into λ_d = −force · sign(φ(x(posture)))."""
    from hybridctl.world.sign import push_to_multiplier

    kind = _choice(spec.get("kind"), {"circle", "line"}, "[reference] kind")
    needed = {"circle": {"center", "radius", "period"}, "line": {"start", "end", "period"}}[kind]
    missing = needed - set(spec)
    if missing:
        raise ScenarioError(f"[reference] ({kind}) is missing {', '.join(sorted(missing))}")
    robot = constraint.robot
    posture = np.asarray(spec.get("posture", robot.neutral()), dtype=float)
    if posture.shape != (robot.nq,):
        raise ScenarioError(
            f"[reference] posture must have {robot.nq} entries (the joints "
            f"{', '.join(robot.joint_names)}); got {len(posture)}"
        )
    if kind == "circle":
        center = np.asarray(spec["center"], dtype=float)
        normal = spec.get("normal") or constraint.surfaces[0].gradient(center).tolist()
        path = circle_path(
            center,
            float(spec["radius"]),
            normal,
            float(spec["period"]),
            float(spec.get("ramp", 1.0)),
        )
    else:
        path = line_path(spec["start"], spec["end"], float(spec["period"]))
    try:
        constraint.nullspace_info(constraint.project(posture))
    except ConstraintError as error:
        raise ScenarioError(f"[reference] posture: {error}") from None
    return TaskSpaceReference(
        constraint,
        path,
        push_to_multiplier(spec.get("force", 10.0), constraint, posture, "[reference] force"),
        t_end=t_end,
        posture=posture,
        sample_dt=float(spec.get("sample_dt", 2e-3)),
        force_ramp=float(spec.get("force_ramp", 0.5)),
    )


def task_space_claims(
    result: SimulationResult,
    reference: TaskSpaceReference,
    constraint: SurfaceConstraint,
    bounds: Mapping[str, Any],
) -> list[Claim]:
    """Tool-point tracking on the surface (mm), force and constraint figures of a run."""
    t_from = float(bounds.get("t_from", 1.0))
    late = result.t >= t_from
    points = np.array([constraint.point(q) for q in result.q[late]])
    position_mm = float(
        np.linalg.norm(points - reference.point(result.t[late]), axis=1).max() * 1e3
    )
    force = result.force_tracking_error(t_from)
    phi = result.max_constraint_violation(t_from)
    residual = result.dynamics_residual(None if "world" in result.metadata else constraint)

    def verdict(value: float, bound: Any) -> bool | None:
        return None if bound is None else bool(value <= float(bound))

    note = f"t ≥ {t_from} s"
    return [
        Claim(
            "tool-point error on the surface",
            _bound(bounds.get("position_mm"), "mm"),
            position_mm,
            "mm",
            verdict(position_mm, bounds.get("position_mm")),
            "max ‖x(q) − x_d‖, " + note,
        ),
        Claim(
            "normal force error",
            _bound(bounds.get("force_N"), "N"),
            force,
            "N",
            verdict(force, bounds.get("force_N")),
            "max |λ − λ_d|, " + note,
        ),
        Claim(
            "constraint violation",
            _bound(bounds.get("phi_m"), "m"),
            phi,
            "m",
            verdict(phi, bounds.get("phi_m")),
            "max |Φ(q)|, " + note,
        ),
        Claim(
            "joint tracking error",
            "—",
            float(result.joint_tracking_error(t_from).max()),
            "rad",
            None,
            "max over joints of max |q − q_d|, " + note,
        ),
        Claim(
            "finite",
            "no NaN",
            float(result.rank_deficient.sum()),
            "rank-loss steps",
            bool(result.is_finite()),
            "every logged signal finite",
        ),
        Claim(
            "dynamics residual",
            "eq. (1) holds",
            residual.relative,
            "relative",
            residual.passes(1e-6),
            f"{residual.skipped_rank_deficient} rank-loss steps left out",
        ),
    ]


def _bound(value: Any, unit: str) -> str:
    return "—" if value is None else f"≤ {value} {unit}"
