"""The hooks through which the compiled step calls a law's, a plant's, a sensor's, the
encoders', the actuators' and the joint friction's kernel.

A controller, a plant, a force sensor, joint encoders, actuators or a joint friction that have a
compiled form describe themselves by a *record*, a ``NamedTuple`` of arrays and scalars, and
name the compiled function that implements it for
that record type with a decorator on the kernel, in the record's own module (so that the record
cannot be used without its kernel being known, whatever the order of imports):

.. code-block:: python

    class MyLaw(NamedTuple):
        k_p: float

    @compiled_law(MyLaw)
    @njit(cache=True)
    def my_command(law, memory, inputs):  # -> (τ₀ (nv,), T (nv, m), finite)
        ...

A law's and a plant's kernel are called through their address (:func:`call_law`,
:func:`call_plant`): each compiles on its own, once per record type, and the part of the step
that calls it (``command``, ``respond`` in :mod:`hybridctl.simulation.compiled_step`) holds
only an indirect call, so it neither links nor optimises the kernel's code a second time
(``docs/design.md``, "A kernel called through its address"). The inputs of each have one
numba type (:data:`LAW_INPUTS`, :data:`PLANT_INPUTS`) and so do its results
(:data:`LAW_RESULT`, :data:`PLANT_RESULT`); a :class:`~hybridctl.address_calls.KernelLink`
compiles the kernel for it,
checks what it returns and writes its address where the step reads it (:func:`law_link`,
:func:`plant_link`). The smaller
components' generic hooks :func:`sensor_reading`, :func:`encoder_reading`,
:func:`actuator_torque` and :func:`friction_torque`, called from compiled code, are resolved at
compile time by the record's type; each is called from its own part of the step (``sense``,
``measure_joints``; the actuators and the friction from ``respond``, whose plant handle carries
their records), which compiles once per record type of that kind whatever the others are. The
hooks themselves are not written to the disk cache: the compiled functions that call them
are, for the library's records
(:func:`~hybridctl.simulation.compiled_step.from_the_library`), and an index entry for a record
of a user's script would break every process that cannot import it. A component without a
record runs through the object API.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numba import typeof, types
from numba.core.errors import TypingError
from numba.extending import intrinsic, overload

from hybridctl.address_calls import KernelLink, call_through_address
from hybridctl.references.base import ReferenceTable
from hybridctl.step_inputs import LawInputs, PlantInputs, empty_model_terms

__all__ = [
    "LAW_INPUTS",
    "LAW_RESULT",
    "PLANT_INPUTS",
    "PLANT_RESULT",
    "actuator_kernel",
    "actuator_torque",
    "call_law",
    "call_plant",
    "check_inputs",
    "compiled_actuators",
    "compiled_encoders",
    "compiled_friction",
    "compiled_law",
    "compiled_response",
    "compiled_sensor",
    "encoder_kernel",
    "encoder_reading",
    "friction_kernel",
    "friction_torque",
    "law_kernel",
    "law_link",
    "learned_output",
    "plant_kernel",
    "plant_link",
    "sensor_kernel",
    "sensor_reading",
]

Kernel = TypeVar("Kernel")

_LAWS: dict[type, object] = {}
_PLANTS: dict[type, object] = {}
_SENSORS: dict[type, object] = {}
_ENCODERS: dict[type, object] = {}
_ACTUATORS: dict[type, object] = {}
_FRICTIONS: dict[type, object] = {}


def _linker(table: dict[type, object], record: type) -> Callable[[Kernel], Kernel]:
    """The decorator that links a kernel to ``record`` in ``table``."""

    def link(kernel: Kernel) -> Kernel:
        table[record] = kernel
        return kernel

    return link


def _linked(table: dict[type, object], typ: Any) -> Any:
    """The kernel linked to the record type of the numba type ``typ``, or None."""
    return table.get(getattr(typ, "instance_class", None))


def compiled_law(record: type) -> Callable[[Kernel], Kernel]:
    """Decorator: the decorated kernel ``kernel(law, memory, inputs) -> (τ₀ (nv,), T (nv, m),
    finite)`` is the compiled form of the laws described by ``record`` (a NamedTuple class);
    ``memory`` is the law's mutable state record and ``inputs`` a
    :class:`~hybridctl.step_inputs.LawInputs`."""
    return _linker(_LAWS, record)


def compiled_response(record: type) -> Callable[[Kernel], Kernel]:
    """Decorator: the decorated kernel ``kernel(plant, inputs) -> (q̈ (nv,), λ (m,), τ (nv,),
    F_t (3,), contact)`` is the compiled form of the plants described by ``record``; ``inputs``
    is a :class:`~hybridctl.step_inputs.PlantInputs`.

    λ is the normal multiplier (the surfaces act on the point with −Σ λ_i ∇φ_i), F_t the
    tangential (friction) force of the surface on the point in the world frame [N] (zeros for a
    frictionless plant), and ``contact`` whether the surface touches the tool (always True for a
    bilateral constraint)."""
    return _linker(_PLANTS, record)


def compiled_sensor(record: type) -> Callable[[Kernel], Kernel]:
    """Decorator: the decorated kernel ``kernel(sensor, inputs) -> λ_meas (m,)`` is the compiled
    form of the force sensors described by ``record``: at step k, after the state was settled, it
    takes what it samples of the last step (``inputs``, a
    :class:`~hybridctl.step_inputs.SensorInputs`) into its state, updated in place, and returns the
    measurement the controller reads at step k [N]."""
    return _linker(_SENSORS, record)


def compiled_encoders(record: type) -> Callable[[Kernel], Kernel]:
    """Decorator: the decorated kernel ``kernel(encoders, layout, q, v, q_measured,
    v_measured) -> None`` is the compiled form of the joint encoders described by ``record``:
    one reading of the true (q, v) into (q_measured, v_measured), in place, at a control
    instant (``layout``: the arm's :class:`robots.robot.JointLayout`)."""
    return _linker(_ENCODERS, record)


def compiled_actuators(record: type) -> Callable[[Kernel], Kernel]:
    """Decorator: the decorated kernel ``kernel(actuators, command) -> τ (nv,)`` is the compiled
    form of the actuators described by ``record``: the torque the joints receive at this step for
    the commanded torque ``command`` (nv,) [N·m], the actuators' state updated in place."""
    return _linker(_ACTUATORS, record)


def compiled_friction(record: type) -> Callable[[Kernel], Kernel]:
    """Decorator: the decorated kernel ``kernel(friction, v) -> f (nv,)`` is the compiled form
    of the joint frictions described by ``record``: the friction torque f(q̇) [N·m] that the
    joints lose at the velocity ``v`` (nv,) (the plant's dynamics take M q̈ = τ − f − …)."""
    return _linker(_FRICTIONS, record)


def _kernel(table: dict[type, object], record: type, decorator: str) -> Any:
    try:
        return table[record]
    except KeyError:
        raise KeyError(
            f"no kernel for {record.__name__}: decorate its kernel with "
            f"@{decorator}({record.__name__})"
        ) from None


def law_kernel(record: type) -> Any:
    """The kernel :func:`compiled_law` linked to ``record``.

    Raises:
        KeyError: none is (the message names the record and the decorator).
    """
    return _kernel(_LAWS, record, "compiled_law")


def plant_kernel(record: type) -> Any:
    """The kernel :func:`compiled_response` linked to ``record`` (KeyError as
    :func:`law_kernel`)."""
    return _kernel(_PLANTS, record, "compiled_response")


def sensor_kernel(record: type) -> Any:
    """The kernel :func:`compiled_sensor` linked to ``record`` (KeyError as
    :func:`law_kernel`)."""
    return _kernel(_SENSORS, record, "compiled_sensor")


def encoder_kernel(record: type) -> Any:
    """The kernel :func:`compiled_encoders` linked to ``record`` (KeyError as
    :func:`law_kernel`), which the object path calls too."""
    return _kernel(_ENCODERS, record, "compiled_encoders")


def actuator_kernel(record: type) -> Any:
    """The kernel :func:`compiled_actuators` linked to ``record`` (KeyError as
    :func:`law_kernel`), which the object path calls too."""
    return _kernel(_ACTUATORS, record, "compiled_actuators")


def friction_kernel(record: type) -> Any:
    """The kernel :func:`compiled_friction` linked to ``record`` (KeyError as
    :func:`law_kernel`), which the object path calls too."""
    return _kernel(_FRICTIONS, record, "compiled_friction")


def learned_output(memory):  # type: ignore[no-untyped-def]
    """Compiled hook: the law's learned output of its last call, its memory's ``output`` (or
    its ``fnn.output``), an empty array for a law without one
    (:meth:`hybridctl.controllers.base.Controller.learned_output`)."""
    raise NotImplementedError("learned_output is called from compiled code only")


def sensor_reading(sensor, inputs):  # type: ignore[no-untyped-def]
    """Compiled hook: the measurement of the sensor described by ``sensor`` (see
    :func:`compiled_sensor`)."""
    raise NotImplementedError("sensor_reading is called from compiled code only")


def encoder_reading(encoders, layout, q, v, q_measured, v_measured):  # type: ignore[no-untyped-def]
    """Compiled hook: the reading of the encoders described by ``encoders`` (see
    :func:`compiled_encoders`)."""
    raise NotImplementedError("encoder_reading is called from compiled code only")


def actuator_torque(actuators, command):  # type: ignore[no-untyped-def]
    """Compiled hook: the joints' torque from the actuators described by ``actuators`` (see
    :func:`compiled_actuators`)."""
    raise NotImplementedError("actuator_torque is called from compiled code only")


def friction_torque(friction, v):  # type: ignore[no-untyped-def]
    """Compiled hook: the joint friction described by ``friction`` at v (see
    :func:`compiled_friction`)."""
    raise NotImplementedError("friction_torque is called from compiled code only")


@overload(learned_output)
def _learned_output(memory):  # type: ignore[no-untyped-def]
    fields = getattr(memory, "fields", ())
    if "output" in fields:
        return lambda memory: memory.output
    if "fnn" in fields:
        return lambda memory: memory.fnn.output
    return lambda memory: np.zeros(0)


@overload(sensor_reading)
def _sensor_reading(sensor, inputs):  # type: ignore[no-untyped-def]
    implementation = _linked(_SENSORS, sensor)
    if implementation is None:
        return None
    return lambda sensor, inputs: implementation(sensor, inputs)


@overload(encoder_reading)
def _encoder_reading(encoders, layout, q, v, q_measured, v_measured):  # type: ignore[no-untyped-def]
    implementation = _linked(_ENCODERS, encoders)
    if implementation is None:
        return None
    return lambda encoders, layout, q, v, q_measured, v_measured: implementation(
        encoders, layout, q, v, q_measured, v_measured
    )


@overload(actuator_torque)
def _actuator_torque(actuators, command):  # type: ignore[no-untyped-def]
    implementation = _linked(_ACTUATORS, actuators)
    if implementation is None:
        return None
    return lambda actuators, command: implementation(actuators, command)


@overload(friction_torque)
def _friction_torque(friction, v):  # type: ignore[no-untyped-def]
    implementation = _linked(_FRICTIONS, friction)
    if implementation is None:
        return None
    return lambda friction, v: implementation(friction, v)


_row = np.zeros(1)
LAW_INPUTS: Any = typeof(
    LawInputs(0.0, _row, _row, _row, empty_model_terms(), ReferenceTable(*(_row,) * 9))
)
"""The numba type of the :class:`~hybridctl.step_inputs.LawInputs` a law's kernel receives from
the compiled step: C-contiguous float64 arrays (int64 for ``model.dependent``), the reference a
row of a :class:`~hybridctl.references.ReferenceTable`."""
PLANT_INPUTS: Any = typeof(
    PlantInputs(empty_model_terms(), _row, _row, np.zeros((1, 1)), _row, False, _row, _row)
)
"""The numba type of the :class:`~hybridctl.step_inputs.PlantInputs` a plant's kernel receives
(C-contiguous float64 arrays)."""
_VECTOR = types.Array(types.float64, 1, "C")
LAW_RESULT: Any = types.Tuple((_VECTOR, types.Array(types.float64, 2, "C"), types.boolean))
"""What a law's kernel returns, as numba types: τ₀ (nv,), T (nv, m), whether τ₀ is finite."""
PLANT_RESULT: Any = types.Tuple((_VECTOR, _VECTOR, _VECTOR, _VECTOR, types.boolean))
"""What a plant's kernel returns, as numba types: q̈ (nv,), λ (m,), τ (nv,), F_t (3,), contact."""


def check_inputs(inputs: Any, expected: Any, what: str) -> None:
    """At compile time: a kernel's inputs (a type, or a tuple of them) are of the types its
    kernels are compiled for.

    Raises:
        TypingError: they are not (both types named).
    """
    if inputs != expected:
        raise TypingError(f"{what} are typed {inputs}, the kernels are compiled for {expected}")


def _call_law(typingctx: Any, address: Any, law: Any, memory: Any, inputs: Any) -> Any:
    check_inputs(inputs, LAW_INPUTS, "a law's inputs")
    return LAW_RESULT(address, law, memory, inputs), call_through_address(LAW_RESULT, "a law")


def _call_plant(typingctx: Any, address: Any, plant: Any, inputs: Any) -> Any:
    check_inputs(inputs, PLANT_INPUTS, "a plant's inputs")
    return PLANT_RESULT(address, plant, inputs), call_through_address(PLANT_RESULT, "a plant")


call_law: Any = intrinsic(_call_law)
"""Compiled: ``call_law(address, law, memory, inputs) -> (τ₀, T, finite)``, the law's kernel
at ``address`` (:func:`law_link`) for its record, its memory and :data:`LAW_INPUTS`."""
call_plant: Any = intrinsic(_call_plant)
"""Compiled: ``call_plant(address, plant, inputs) -> (q̈, λ, τ, F_t, contact)``, the plant's
kernel at ``address`` for its record and :data:`PLANT_INPUTS`."""


def law_link(law: Any, memory: Any, slot: np.ndarray) -> KernelLink:
    """The :class:`~hybridctl.address_calls.KernelLink` of the kernel of a law's record
    ``law`` for it, its ``memory`` and :data:`LAW_INPUTS`, its address into ``slot[0]``."""
    arguments = (typeof(law), typeof(memory), LAW_INPUTS)
    return KernelLink(law_kernel(type(law)), arguments, LAW_RESULT, slot, 0)


def plant_link(dynamics: Any, slot: np.ndarray) -> KernelLink:
    """The :class:`~hybridctl.address_calls.KernelLink` of the kernel of a plant's record
    ``dynamics`` for it and :data:`PLANT_INPUTS`, its address into ``slot[0]``."""
    arguments = (typeof(dynamics), PLANT_INPUTS)
    return KernelLink(plant_kernel(type(dynamics)), arguments, PLANT_RESULT, slot, 0)
