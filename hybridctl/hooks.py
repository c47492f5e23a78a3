"""The hooks through which the compiled step calls a law's and a plant's kernel.

A controller or a plant that has a compiled form describes itself by a *record*, a
``NamedTuple`` of arrays and scalars, and names the compiled function that implements it for
that record type with a decorator on the kernel, in the record's own module (so that the record
cannot be used without its kernel being known, whatever the order of imports):

.. code-block:: python

    class MyLaw(NamedTuple):
        k_p: float

    @compiled_law(MyLaw)
    @njit(cache=True)
    def my_command(law, memory, inputs):  # -> (τ₀ (nv,), T (nv, m), finite)
        ...

The generic hooks :func:`law_command` and :func:`plant_response`, called from compiled code, are
resolved at compile time by the record's type, so one compiled step serves every registered
combination. The hooks themselves are not written to the disk cache: the compiled functions
that call them are, for the library's records (:func:`~hybridctl.simulation.compiled_step.
from_the_library`), and an index entry for a record of a user's script would break every process
that cannot import it. A component without a record runs through the object API.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numba.extending import overload

__all__ = [
    "compiled_law",
    "compiled_response",
    "law_command",
    "law_kernel",
    "learned_output",
    "plant_response",
]

Kernel = TypeVar("Kernel")

_LAWS: dict[type, object] = {}
_PLANTS: dict[type, object] = {}


def compiled_law(record: type) -> Callable[[Kernel], Kernel]:
    """Decorator: the decorated kernel ``kernel(law, memory, inputs) -> (τ₀ (nv,), T (nv, m),
    finite)`` is the compiled form of the laws described by ``record`` (a NamedTuple class);
    ``memory`` is the law's mutable state record and ``inputs`` a
    :class:`~hybridctl.step_inputs.LawInputs`."""

    def link(kernel: Kernel) -> Kernel:
        _LAWS[record] = kernel
        return kernel

    return link


def compiled_response(record: type) -> Callable[[Kernel], Kernel]:
    """Decorator: the decorated kernel ``kernel(plant, inputs) -> (q̈ (nv,), λ (m,), τ (nv,),
    F_t (3,), contact)`` is the compiled form of the plants described by ``record``; ``inputs``
    is a :class:`~hybridctl.step_inputs.PlantInputs`.

    λ is the normal multiplier (the surfaces act on the point with −Σ λ_i ∇φ_i), F_t the
    tangential (friction) force of the surface on the point in the world frame [N] (zeros for a
    frictionless plant), and ``contact`` whether the surface touches the tool (always True for a
    bilateral constraint)."""

    def link(kernel: Kernel) -> Kernel:
        _PLANTS[record] = kernel
        return kernel

    return link


def law_kernel(record: type) -> Any:
    """The kernel :func:`compiled_law` linked to ``record``.

    Raises:
        KeyError: none is (the message names the record and the decorator).
    """
    try:
        return _LAWS[record]
    except KeyError:
        raise KeyError(
            f"no compiled law for {record.__name__}: decorate its kernel with "
            f"@compiled_law({record.__name__})"
        ) from None


def law_command(law, memory, inputs):  # type: ignore[no-untyped-def]
    """Compiled hook: the command of the law described by ``law`` (see :func:`compiled_law`)."""
    raise NotImplementedError("law_command is called from compiled code only")


def learned_output(memory):  # type: ignore[no-untyped-def]
    """Compiled hook: the law's learned output of its last call, its memory's ``output`` (or
    its ``fnn.output``), an empty array for a law without one
    (:meth:`hybridctl.controllers.base.Controller.learned_output`)."""
    raise NotImplementedError("learned_output is called from compiled code only")


def plant_response(plant, inputs):  # type: ignore[no-untyped-def]
    """Compiled hook: q̈, λ, τ, F_t and the contact flag of the plant described by ``plant``
    (see :func:`compiled_response`)."""
    raise NotImplementedError("plant_response is called from compiled code only")


@overload(law_command)
def _law_command(law, memory, inputs):  # type: ignore[no-untyped-def]
    implementation = _LAWS.get(getattr(law, "instance_class", None))
    if implementation is None:
        return None
    return lambda law, memory, inputs: implementation(law, memory, inputs)


@overload(learned_output)
def _learned_output(memory):  # type: ignore[no-untyped-def]
    fields = getattr(memory, "fields", ())
    if "output" in fields:
        return lambda memory: memory.output
    if "fnn" in fields:
        return lambda memory: memory.fnn.output
    return lambda memory: np.zeros(0)


@overload(plant_response)
def _plant_response(plant, inputs):  # type: ignore[no-untyped-def]
    implementation = _PLANTS.get(getattr(plant, "instance_class", None))
    if implementation is None:
        return None
    return lambda plant, inputs: implementation(plant, inputs)
