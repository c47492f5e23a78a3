"""What a first run compiles before its scenario is built, on both cores.

Building a scenario calls compiled kernels from Python before any step: the surfaces' φ and
∇φ and the task-space inverse kinematics (``damped_minimum_norm``) for the reference, the
tangent basis and the FNN's rule layer for the gains' sizing, the orientation kernels for a
held tool axis. On a first run each compiled where it was first called, one after the other on
one core (about 10 s of a first ``hybridctl run ur5-plane``), and then the run's constructor
(4 s), before the step's parts compiled on both cores: ``settle``, the law's kernel and the
constraint's geometry (about 15 s each), and the rest (about 9 s together), where two of the
three long ones shared a core. The geometry, the constructor and ``command`` have the same types
in every run (:func:`~hybridctl.simulation.compiled_setup.template_run_fields`; ``settle``
too, but it is left to compile beside the law's kernel, which needs the build).

:func:`compile_library_kernels` compiles (or finds in the disk cache) the build's kernels and
those three before the build, for the types the library calls them with, on both cores
(:func:`~hybridctl.simulation.compile_ahead.compile_shared`). On a warm cache it reads each
function's cache index and returns. ``tests/test_library_kernels.py`` holds the lists to what
building every shipped scenario calls, and the template to every run's type.
"""

from __future__ import annotations

import logging
from typing import Any

from numba import types

from constraints.kernels import (
    TangentLayout,
    TangentMemory,
    surface_gradient,
    surface_value,
    tangent_basis,
)
from constraints.linalg import damped_minimum_norm
from constraints.orientation_kernels import (
    DirectionMotion,
    RotationMotion,
    axis_alignment_terms,
    frame_rotation_motion,
    unit_normal,
)
from hybridctl.fnn import fnn_firing
from hybridctl.references.task_space import task_newton_step
from hybridctl.simulation import compiled_step
from hybridctl.simulation.compile_ahead import Job, compile_shared
from hybridctl.simulation.compiled_setup import template_run_fields
from robots.robot import PinocchioViews, _symmetric_from_upper, frame_kinematics, point_kinematics

__all__ = ["ORIENTATION_KERNELS", "SURFACE_KERNELS", "compile_library_kernels"]

logger = logging.getLogger(__name__)

_VECTOR = types.float64[::1]
_MATRIX = types.float64[:, ::1]
_FORTRAN = types.Array(types.float64, 2, "F")
"""Pinocchio's matrices (``data.M``, ``data.J``) as numpy sees them: column-major."""
_INDICES = types.int64[::1]

_TANGENT_LAYOUT = types.NamedTuple(
    [_INDICES, _INDICES, _MATRIX, types.float64, _MATRIX, types.boolean], TangentLayout
)
_TANGENT_MEMORY = types.NamedTuple([_MATRIX, _INDICES], TangentMemory)
_ROTATION = types.NamedTuple([_MATRIX, _MATRIX, _VECTOR, _VECTOR], RotationMotion)
_DIRECTION = types.NamedTuple([_VECTOR, _MATRIX, _VECTOR, _VECTOR], DirectionMotion)
_VIEWS = types.NamedTuple(
    [_FORTRAN, _VECTOR, _FORTRAN, _FORTRAN, *[_VECTOR] * 3, _MATRIX, *[_VECTOR] * 3],
    PinocchioViews,
)

SURFACE_KERNELS: tuple[Job, ...] = (
    (tangent_basis, (_TANGENT_LAYOUT, _TANGENT_MEMORY, _MATRIX)),
    (damped_minimum_norm, (_MATRIX, _VECTOR, types.float64)),
    (surface_gradient, (types.int64, _VECTOR, _VECTOR)),
    (fnn_firing, (_VECTOR, _MATRIX, _MATRIX)),
    (surface_value, (types.int64, _VECTOR, _VECTOR)),
    (task_newton_step, (_MATRIX, _VECTOR, _VECTOR)),
    (_symmetric_from_upper, (_MATRIX,)),
)
"""(kernel, the numba types the build calls it with) of every surface constraint's build (this
process takes them from the first, its helper from the last: the longest first)."""

ORIENTATION_KERNELS: tuple[Job, ...] = (
    (axis_alignment_terms, (_ROTATION, _MATRIX, _DIRECTION)),
    (unit_normal, (_VECTOR, _MATRIX, _VECTOR, _MATRIX, _VECTOR, _VECTOR)),
    (damped_minimum_norm, (_FORTRAN, _VECTOR, types.float64)),
    (frame_kinematics, (_VIEWS,)),
    (point_kinematics, (_MATRIX, _MATRIX, _VECTOR, _VECTOR, _VECTOR, types.boolean)),
    (frame_rotation_motion, (_MATRIX, _MATRIX, _VECTOR, _VECTOR)),
)
"""Those the build of a constraint with orientation rows calls besides (otherwise the step's
geometry compiles them as its callees, in the step's own shared compilation)."""


def compile_library_kernels(*, orientation: bool) -> None:
    """Compile (or find in the disk cache) every kernel of :data:`SURFACE_KERNELS`, and of
    :data:`ORIENTATION_KERNELS` for a constraint with ``orientation`` rows, and the geometry,
    the run's constructor, ``command`` and ``advance`` (:func:`~hybridctl.simulation.
    compiled_step.run_jobs`), that are not compiled yet, on both cores (the module docstring):
    this process takes the geometry, the longest (15 s), its helper the rest from the last
    back."""
    kernels = [*SURFACE_KERNELS, *(ORIENTATION_KERNELS if orientation else ())]
    geometry, constructor, command, advance = compiled_step.run_jobs(template_run_fields())
    compile_shared([geometry, *kernels, advance, command, constructor], _announce)


def _announce(*_: Any) -> None:
    logger.info(
        "numba is compiling the library's kernels on both cores: once, then cached on disk for "
        "every later run",
        extra={"notice": True},  # hybridctl.cli.commands.NOTICE: shown by the command line
    )
