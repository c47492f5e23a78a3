"""What a compiled run is built from, for both compiled steppers (the library's plants' and
MuJoCo's): the components' compiled forms, checked once (:func:`compiled_parts`), and the
:class:`~hybridctl.simulation.compiled_step.Run` that holds them with the constraint models,
the tables and the log (:func:`compiled_run`)."""

from __future__ import annotations

from typing import Any, NamedTuple, get_type_hints

import numpy as np

from constraints.combined import ConstraintGeometry, compiled_geometry, empty_geometry
from constraints.kernels import TangentLayout, TangentMemory
from hybridctl.hardware.actuators import Actuators
from hybridctl.hardware.encoders import fresh_memory
from hybridctl.hardware.sensors import WristForceSensor
from hybridctl.hooks import actuator_kernel
from hybridctl.plant.base import OneSided
from hybridctl.plant.disturbance import sample_disturbance
from hybridctl.references import ReferenceTable
from hybridctl.simulation import compiled_step
from hybridctl.simulation.log import SimulationLog
from robots.robot import JointLayout, PinocchioViews

__all__ = [
    "CompiledParts",
    "CompiledRun",
    "actuator_state",
    "compiled_parts",
    "compiled_run",
    "step_settings",
    "template_run_fields",
]

_NO_ACTUATORS = Actuators(None)
"""Actuators that pass the command through: the record of a run without any, so that
:func:`~hybridctl.simulation.compiled_step.respond` has one type with and without."""


class CompiledParts(NamedTuple):
    """The compiled forms of a run's law, sensor, encoders, actuators and constraint models."""

    law: Any
    """The law's :class:`~hybridctl.controllers.base.CompiledLaw` (its record and memory)."""
    sensor: Any
    """The sensor's record."""
    encoders: Any
    """The encoders' record."""
    actuators: Any
    """The actuators' record (pass-through where the run has none)."""
    plant_geometry: ConstraintGeometry
    controller_geometry: ConstraintGeometry


def actuator_state(setup: Any) -> Any:
    """The record of the run's actuators at its step (pass-through where it has none)."""
    actuators = _NO_ACTUATORS if setup.actuators is None else setup.actuators
    return actuators.state(setup.plant.robot, setup.dt)


def compiled_parts(setup: Any, steps: int) -> tuple[CompiledParts | None, str]:
    """The compiled forms of the run's components other than the plant, or None and what has
    none. The tangent bases are prepared at q0 where every part has one."""
    plant, controller, sensor = setup.plant, setup.controller, setup.sensor
    law = controller.compiled_law()
    if law is None:
        return None, f"the controller {type(controller).__name__}"
    if isinstance(sensor, WristForceSensor) and (
        sensor.robot is not plant.robot or sensor.frame != getattr(plant.constraint, "frame", None)
    ):
        return None, "the wrist sensor (on another arm or frame than the plant's constrained one)"
    sensor_form = sensor.compiled_sensor(steps, plant.constraint.m)
    if sensor_form is None:
        return None, f"the sensor {type(sensor).__name__}"
    actuators = actuator_state(setup)
    try:
        actuator_kernel(type(actuators))
    except KeyError:
        return None, f"the actuators {type(setup.actuators).__name__}"
    models = (plant.constraint, controller.constraint)
    geometries = [compiled_geometry(model) for model in models]
    if geometries[0] is None or geometries[1] is None:
        return None, (
            "a constraint (joint-space, a surface evaluated in Python, or parts on two points "
            "or frames)"
        )
    if plant.robot.joint_layout() is None:
        return None, "a joint of the arm (neither revolute, prismatic nor continuous)"
    if (
        controller.constraint.robot.nv != plant.robot.nv
        or controller.constraint.m != plant.constraint.m
    ):
        return None, "the controller's model (another joint structure than the plant's)"
    for model in models:
        model.tangent.prepare(model.jacobian(setup.q0))
    period = setup.control_period
    encoders = setup.encoders.state(plant.robot.nv, steps // period + 1, period * setup.dt)
    return CompiledParts(law, sensor_form, encoders, actuators, *geometries), ""


def step_settings(
    setup: Any, *, correct: bool, one_sided: OneSided, joint_solve: bool
) -> compiled_step.StepSettings:
    """The run's :class:`~hybridctl.simulation.compiled_step.StepSettings`: its step, limits,
    tolerances, timing and sensor, with the plant's correction (``correct``, ``one_sided``) and
    whether it solves λ with the torque (``joint_solve``)."""
    velocity_limit, force_limit = setup.limits
    return compiled_step.StepSettings(
        dt=setup.dt,
        velocity_limit=velocity_limit,
        force_limit=force_limit,
        position_tolerance=setup.correction_tolerances[0],
        velocity_tolerance=setup.correction_tolerances[1],
        correct=correct,
        control_period=int(setup.control_period),
        delay=bool(setup.timing.delay),
        actuators=setup.actuators is not None,
        one_sided=bool(one_sided.active),
        restitution=float(one_sided.restitution),
        side=float(one_sided.side),
        ideal_sensor=setup.sensor.measure() is None,
        joint_solve=joint_solve,
    )


class CompiledRun(NamedTuple):
    """A compiled run and what its stepper reads of it between the compiled calls."""

    run: Any
    """The :class:`~hybridctl.simulation.compiled_step.Run`."""
    fields: compiled_step.RunFields
    """Its fields (the state arrays q, v, ``lam``, ``v_next`` the stepper reads)."""
    plant_model: compiled_step.ModelState
    controller_model: compiled_step.ModelState
    """The controller's model: the plant's own where :attr:`shared`."""
    shared: bool
    """The controller reads the plant's model at the true state (exact encoders, one
    constraint object)."""
    controller_robot: Any
    """The arm of the controller's model (the plant's where :attr:`shared`)."""
    controller_form: Any
    law_links: tuple[Any, ...]
    """The :class:`~hybridctl.address_calls.KernelLink` s that write the law's kernel's
    address into :attr:`controller_form` and its entry's into the run
    (:func:`~hybridctl.simulation.compiled_step.controller_form`)."""
    geometry_link: Any
    """The one that writes the constraints' geometry's into the run
    (:func:`~hybridctl.simulation.compiled_step.geometry_link`)."""
    sensor_form: Any
    encoders_form: Any


def compiled_run(
    setup: Any,
    log: Any,
    parts: CompiledParts,
    q: np.ndarray,
    v: np.ndarray,
    settings: compiled_step.StepSettings,
    *,
    hold_independent: bool,
) -> CompiledRun:
    """The :class:`CompiledRun` of ``parts`` with the state arrays (q, v) (shared, not copied),
    the controller's reference table ``setup.reference_table`` and step ``settings``."""
    plant, controller = setup.plant, setup.controller
    robot, nv, m = plant.robot, plant.robot.nv, plant.constraint.m
    tangent = plant.constraint.tangent
    plant_model = compiled_step.model_state(
        parts.plant_geometry, tangent.layout(), tangent.memory, nv
    )
    plant_views = controller_views = robot.views(parts.plant_geometry.frame_id)
    shared = controller.constraint is plant.constraint and setup.encoders.exact
    controller_model, controller_robot = plant_model, robot
    if not shared:
        memory = controller.constraint.tangent.memory
        if controller.constraint is plant.constraint:  # encoders: its own branch history
            memory = fresh_memory(memory)
        controller_model = compiled_step.model_state(
            parts.controller_geometry, controller.constraint.tangent.layout(), memory, nv
        )
        controller_robot = controller.constraint.robot
        controller_views = controller_robot.views(parts.controller_geometry.frame_id)
    fields = compiled_step.RunFields(
        plant_model=plant_model,
        controller_model=controller_model,
        plant_views=plant_views,
        controller_views=controller_views,
        shared_model=shared,
        joints=robot.joint_layout(),
        measured=np.zeros(m),
        held=compiled_step.HeldCommand(
            np.zeros(nv), np.zeros((nv, m)), np.zeros(nv), np.zeros((nv, m))
        ),
        reference=ReferenceTable(
            *(np.ascontiguousarray(column) for column in setup.reference_table)
        ),
        disturbance=np.ascontiguousarray(sample_disturbance(plant.disturbance, setup.times, nv)),
        log=log,
        q=q,
        v=v,
        q_measured=setup.q0.copy(),
        v_measured=setup.v0.copy(),
        J_step=np.zeros((m, nv)),
        normals_step=np.zeros((m, 3)),
        hold_independent=hold_independent,
        lam=np.zeros(m),
        v_next=np.zeros(nv),
        addresses=np.zeros(compiled_step.ADDRESSES, np.int64),
        settings=settings,
    )
    return CompiledRun(
        compiled_step.new_run(fields),
        fields,
        plant_model,
        controller_model,
        shared,
        controller_robot,
        *compiled_step.controller_form(parts.law.law, parts.law.memory, fields.addresses),
        compiled_step.geometry_link(fields.addresses),
        compiled_step.component_form(parts.sensor),
        compiled_step.component_form(parts.encoders),
    )


def template_run_fields() -> compiled_step.RunFields:
    """The fields of a run of one joint and no constraint rows, zeros throughout: each of the
    numba type it has in every compiled run (the run's type does not depend on the arm, the
    constraint, the law, the plant or the sensor, whose forms are passed apart), so that the
    functions that take a run compile before any is built
    (:mod:`hybridctl.simulation.library_kernels`)."""
    index, vector, matrix = np.zeros(0, np.int64), np.zeros(1), np.zeros((1, 1))
    fortran = np.zeros((2, 2), order="F")  # (1, 1) would be C-contiguous too: typed C
    layout = TangentLayout(index, index.copy(), matrix, 0.0, matrix.copy(), False)
    model = compiled_step.model_state(
        empty_geometry(), layout, TangentMemory(matrix.copy(), index.copy()), 1
    )
    views = PinocchioViews(
        fortran, vector, fortran, fortran, vector, vector, vector, matrix, vector, vector, vector
    )
    held = compiled_step.HeldCommand(vector, np.zeros((1, 0)), vector, np.zeros((1, 0)))
    defaults = {float: 0.0, bool: False, int: 0}
    hints = get_type_hints(compiled_step.StepSettings)
    settings = compiled_step.StepSettings(
        *(defaults[hints[name]] for name in compiled_step.StepSettings._fields)
    )
    return compiled_step.RunFields(
        plant_model=model,
        controller_model=model,
        plant_views=views,
        controller_views=views,
        shared_model=True,
        joints=JointLayout(index, index, index),
        measured=np.zeros(0),
        held=held,
        reference=ReferenceTable(*[matrix] * len(ReferenceTable._fields)),
        disturbance=matrix,
        log=SimulationLog.allocate(1, 1, 1, 0),
        q=vector,
        v=vector,
        q_measured=vector,
        v_measured=vector,
        J_step=np.zeros((0, 1)),
        normals_step=np.zeros((0, 3)),
        hold_independent=False,
        lam=np.zeros(0),
        v_next=vector,
        addresses=np.zeros(compiled_step.ADDRESSES, np.int64),
        settings=settings,
    )
