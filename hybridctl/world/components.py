"""A world turned into what the simulation runs: the plant on the true arm and surfaces, and the
hardware (force sensor, encoders, actuators, control timing); the controller keeps its nominal
model."""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from constraints import CombinedConstraint, Constraint, OrientationConstraint, SurfaceConstraint
from constraints.exceptions import SurfaceUnreachable
from hybridctl.hardware.actuators import Actuators
from hybridctl.hardware.encoders import Encoders
from hybridctl.hardware.record import Hardware
from hybridctl.hardware.sensors import (
    ForceSensor,
    IdealForceSensor,
    SampledForceSensor,
    WristForceSensor,
)
from hybridctl.hardware.timing import ControlTiming
from hybridctl.plant.base import Plant, UnsupportedConstraintRows, torque_rows
from hybridctl.plant.compliant import CompliantPlant
from hybridctl.plant.contact import ContactLaw, ContactPlant
from hybridctl.world.exceptions import WorldError
from hybridctl.world.presets import (
    CONTROL_PRESETS,
    SCENARIO_WORLDS,
    SENSOR_PRESETS,
    TOOL_PRESETS,
)
from hybridctl.world.realise import TrueWorld, realise
from hybridctl.world.sign import tool_sides
from hybridctl.world.spec import World

__all__ = ["WorldRun", "world_from_option", "world_run"]

logger = logging.getLogger(__name__)


def world_from_option(option: str | None, scenario: str | None = None) -> World | None:
    """The world a command line names: a preset name (``nominal``: the idealised simulation,
    whatever the scenario's own ``[world]``; ``realistic`` is ``paper-realistic`` for the
    paper's case, :data:`~hybridctl.world.presets.SCENARIO_WORLDS`), or the path of a world TOML
    file, followed by ``+``-joined force sensor, control and tool presets that replace its own
    (``realistic+robotiq-ft300+ur-rtde+tool-1kg``); None when none is named (the scenario's own
    world).

    Raises:
        WorldError: an unknown preset or component, or an invalid world file.
    """
    if option is None:
        return None
    if option.endswith(".toml") or Path(option).is_file():
        return World.from_file(option)
    base, *components = option.split("+")
    table: dict[str, Any] = {"preset": SCENARIO_WORLDS.get(scenario or "", {}).get(base, base)}
    for name in components:
        if name in SENSOR_PRESETS:
            table["sensors"] = {"force": name}
        elif name in CONTROL_PRESETS:
            table["control"] = name
        elif name in TOOL_PRESETS:
            table["tool"] = name
        else:
            allowed = ", ".join([*SENSOR_PRESETS, *CONTROL_PRESETS, *TOOL_PRESETS])
            raise WorldError(
                "--world",
                f"{name!r} in {option!r} is neither a force sensor, a control nor a tool preset",
                f"allowed after '+': {allowed}",
            )
    return World.from_table(table)


class WorldRun(NamedTuple):
    """The pieces of a run in a world."""

    plant: Plant
    """The plant on the true arm and surfaces."""
    q0: np.ndarray
    """The start projected onto the true surfaces (nq,)."""
    hardware: Hardware
    """The force sensor and encoders the controller reads, the actuators, the control timing."""
    true: TrueWorld
    """The realised world (``plant.urdf``, the values drawn)."""


def _not_simulated(world: World) -> WorldError | None:
    """The first part of the world this simulation does not model yet, if any."""
    if world.contact.model == "bilateral" and world.contact.friction > 0:
        return WorldError(
            "world.contact.friction",
            "friction on a bilateral constraint is not simulated (it would hold the tool on a "
            "wall that also pulls)",
            "give 0, a compliant groove that holds both ways (model = 'groove'), or a contact that "
            "can let go (model = 'unilateral' or 'compliant')",
        )
    return None


def _sensor(
    world: World, dt: float, control_period: int, true: TrueWorld, start: np.ndarray
) -> ForceSensor:
    """The world's force sensor: on the wrist, under the tool, where the world has one
    (:class:`~hybridctl.hardware.sensors.WristForceSensor`, zeroed at ``start``); else of λ
    itself, ideal where nothing in the world samples, delays or perturbs it."""
    force, tool = world.sensors.force, world.tool
    ideal = (
        force.rate == "control"
        and force.latency == 0
        and force.noise == 0
        and force.filter == 0
        and force.drift == 0
        and force.resolution == 0
        and not np.any(np.asarray(force.bias, dtype=float))
    )
    if ideal and world.control.delay == 0 and tool.mass == 0:
        return IdealForceSensor()  # the force of the same instant, as the spec says
    if force.rate == "control":
        period = control_period
    else:
        period = ControlTiming(rate=float(force.rate)).period(dt)
    sampling = {
        "noise": force.noise,
        "filter_time_constant": force.filter,
        "seed": world.seed,
        "period": period,
        "latency": force.latency,
        "bias": force.bias,
        "drift": force.drift,
        "resolution": force.resolution,
    }
    if tool.mass == 0:
        return SampledForceSensor(**sampling)
    if not isinstance(true.constraint, SurfaceConstraint):
        raise WorldError(
            "world.tool.mass",
            f"a wrist sensor under a tool reads λ from the wrench along the surfaces' normals, "
            f"and this {type(true.constraint).__name__} also has rows that are not a surface's "
            "(an orientation's torques), which it does not read",
            "0 (no tool on the wrist sensor) with a combined constraint",
        )
    return WristForceSensor(
        true.robot,
        true.constraint.frame,
        start,
        tool.mass,
        tool.com,
        compensate=tool.compensation == "gravity",
        **sampling,
    )


START_NUDGE = 1e-3
"""Joint displacement [rad or m] from which the start is projected again onto the true surfaces
where Newton stalls at it (a configuration where J_Φ vanishes, like the paper's folded start)."""


def _start_on(constraint: Constraint, q0: np.ndarray) -> np.ndarray:
    """The scenario's start projected onto the true surfaces: Newton from q0, or where it stalls
    there (J_Φ(q0) = 0 gives it no direction), from q0 nudged by ±:data:`START_NUDGE` along
    each joint in turn, keeping the projection nearest q0.

    Raises:
        WorldError: no projection reaches the true surfaces.
    """
    try:
        return constraint.project(q0)
    except SurfaceUnreachable as stalled:
        robot = constraint.robot
        candidates = []
        for joint in range(robot.nv):
            for sign in (1.0, -1.0):
                nudge = np.zeros(robot.nv)
                nudge[joint] = sign * START_NUDGE
                try:
                    candidates.append(constraint.project(robot.integrate(q0, nudge)))
                except SurfaceUnreachable:
                    continue
        if not candidates:
            raise WorldError(
                "world.surface",
                f"the scenario's start cannot be brought onto the true surfaces ({stalled})",
                "a smaller offset or tilt",
            ) from None
        distances = [float(np.linalg.norm(robot.difference(q0, q))) for q in candidates]
        return candidates[int(np.argmin(distances))]


def _true_plant(world: World, plant: Plant, true: TrueWorld, dt: float, sides: np.ndarray) -> Plant:
    """The plant on the true arm and surfaces: the scenario's own plant for a bilateral
    contact, else a :class:`~hybridctl.plant.contact.ContactPlant` of the world's contact (one
    that can let go, or the groove)."""
    contact = world.contact
    if plant.kind == "mujoco":
        return _mujoco_plant(world, plant, true)
    if contact.model == "bilateral":
        return plant.on(true.constraint, true.friction)
    held = torque_rows(true.constraint).tolist()
    if held and contact.model == "groove" and contact.pad_radius is not None:
        return _pad_in_groove(world, plant, true)
    if held:
        raise WorldError(
            "world.contact.model",
            f"{contact.model!r} contact with rows {held} that are not a surface's but an "
            "orientation's (torques about the tool's axes) is not simulated (a pad that lets go "
            "would also tip onto its edge)",
            "'bilateral' (the scenario's plant holds them: rigid, or compliant with pad_radius)",
        )
    if true.constraint.m != 1:
        why = (
            "the compliant groove is built for one surface of the tool point"
            if contact.model == "groove"
            else "the surfaces could let go one at a time, which needs a complementarity solve"
        )
        raise WorldError(
            "world.contact.model",
            f"{contact.model!r} contact on {true.constraint.m} surfaces is not simulated ({why})",
            "'bilateral', or a scenario with one surface",
        )
    model = {"compliant": contact.law, "groove": "groove"}.get(contact.model, "unilateral")
    law = ContactLaw(
        model,
        stiffness=contact.stiffness or 0.0,
        damping=contact.damping or 0.0,
        friction_coefficient=contact.friction,
        restitution=contact.restitution,
    )
    return ContactPlant(
        true.constraint,
        float(sides[0]),
        law,
        dt,
        friction=true.friction,
        disturbance=plant.disturbance,
    )


def _pad_in_groove(world: World, plant: Plant, true: TrueWorld) -> Plant:
    """A pad held flat in a groove: the :class:`~hybridctl.plant.CompliantPlant` of the world's
    k, c and pad radius on the true arm and surfaces (bilateral: the pad neither lets go nor
    tips onto its edge).

    Raises:
        WorldError: a contact friction μ > 0 (the compliant plant has none), or rows that are
            not a flat pad's rocking.
    """
    contact = world.contact
    if contact.friction > 0.0:
        raise WorldError(
            "world.contact.friction",
            f"μ = {contact.friction:g} on a pad held flat in a groove: the compliant plant "
            "that rocks the pad has no friction on the surface",
            "0 with pad_radius",
        )
    try:
        return CompliantPlant(
            true.constraint,
            float(contact.stiffness or 0.0),
            float(contact.damping or 0.0),
            true.friction,
            plant.disturbance,
            pad_radius=contact.pad_radius,
        )
    except UnsupportedConstraintRows as error:
        raise WorldError(
            "world.contact.pad_radius",
            str(error),
            "an axis alignment without tilt on a surface of the tool point (a pad held flat)",
        ) from None


def _mujoco_plant(world: World, plant: Plant, true: TrueWorld) -> Plant:
    """The MuJoCo plant on the true arm and surfaces: its own stiff one-sided contact for a
    ``bilateral`` or ``unilateral`` world (with the world's μ), or its contact matched to a
    ``compliant`` spring-damper's k, c and μ (:meth:`~hybridctl.plant.mujoco.MujocoPlant.
    matched`)."""
    contact = world.contact
    spring_damper = contact.model == "compliant" and contact.law == "spring-damper"
    if contact.model == "groove" or (contact.model == "compliant" and not spring_damper):
        what = "a groove, which pulls" if contact.model == "groove" else "a Hunt–Crossley law"
        raise WorldError(
            "world.contact.model",
            f"MuJoCo's contact only pushes, as a spring-damper: it cannot be {what}",
            "a compliant spring-damper or a unilateral contact with --plant mujoco, or the "
            "compliant plant (leave --plant out)",
        )
    on_true = plant.on(true.constraint, true.friction)
    if contact.model == "compliant":
        return on_true.matched(  # type: ignore[attr-defined, no-any-return]
            float(contact.stiffness or 0.0), float(contact.damping or 0.0), contact.friction
        )
    if contact.friction > 0.0:
        own = on_true.contact  # type: ignore[attr-defined]
        return on_true.with_contact(replace(own, friction=contact.friction))  # type: ignore[attr-defined, no-any-return]
    return on_true


def world_run(
    world: World,
    plant: Plant,
    q0: np.ndarray,
    dt: float,
    folder: str | Path | None = None,
    sides: np.ndarray | None = None,
) -> WorldRun:
    """The plant, start and hardware of ``plant``'s scenario in ``world``.

    Args:
        world: the world.
        plant: the scenario's plant on the nominal model (its constraint is the controller's).
        q0: the scenario's start on the nominal constraint (nq,).
        dt: the simulation step [s].
        folder: where ``plant.urdf`` is written (a run's output folder); temporary when None.
        sides: the tool's side s_i = ±1 of each surface (:mod:`hybridctl.world.sign`), which a
            contact that can let go pushes from; read at q0 when None (+1 on the surface).

    Raises:
        WorldError: a part of the world that is not simulated yet, or values the arm cannot take.
        InvalidParameterError: torque limits, an actuator lag or a delay with a force sensor
            that the world leaves ideal (:class:`~hybridctl.hardware.record.Hardware`).
    """
    missing = _not_simulated(world)
    if missing is not None:
        raise missing
    constraint = plant.constraint
    if not isinstance(constraint, SurfaceConstraint | CombinedConstraint | OrientationConstraint):
        raise WorldError(
            "world",
            f"a {type(constraint).__name__} has no surfaces to move",
            "a surface scenario (surfaces, orientations, or a CombinedConstraint of them)",
        )
    true = realise(world, constraint, folder, q=q0, friction=plant.friction)
    true_plant = _true_plant(
        world, plant, true, dt, tool_sides(constraint, q0) if sides is None else sides
    )
    start = _start_on(true.constraint, q0)
    timing = ControlTiming(
        rate=None if world.control.rate == "every-step" else float(world.control.rate),
        delay=world.control.delay,
    )
    period = timing.period(dt)
    limit, lag = true.torque_limit, world.actuators.lag
    actuators = None if limit is None and lag == 0 else Actuators(torque_limit=limit, lag=lag)
    encoder = world.sensors.encoder
    encoders = Encoders(encoder.resolution, encoder.noise, encoder.velocity_filter, world.seed)
    hardware = Hardware(_sensor(world, dt, period, true, start), encoders, actuators, timing)
    return WorldRun(true_plant, start, hardware, true)
