r"""MuJoCo's ``mjData`` as compiled code reads it between two ``mj_step`` calls.

What a step's log needs of MuJoCo lives in two kinds of memory. The arrays of fixed size
(``qpos``, ``qvel``, ``ctrl``, ``qfrc_applied``, the solver's statistics and the warning
counters) stay where they are for the life of an ``MjData``: :class:`MujocoMemory` holds numpy
views of them, made once per run. The arrays MuJoCo sizes anew at every step (the contacts, the
constraint rows) move and change length: a view of one made by the bindings costs about a
microsecond, each step. Compiled code reads those through the pointers and counts stored in the
``mjData`` struct itself, at the byte offsets of :class:`DataLayout`.

The offsets come from MuJoCo's own description of its structs (``mujoco.introspect``, the
declarations its Python bindings are generated from), laid out by ``ctypes`` with the C
compiler's rules, and :func:`data_layout` accepts them only after checking every one against
the bindings' own views on a probe model with a contact and a dry-friction row (and the
function that reads a contact's force, ``mj_contactForce``, against the bindings' call). Where
a check fails (a MuJoCo build whose structs are laid out otherwise) it returns None with the
reason, and the MuJoCo plant runs through the object API. Compiled code never calls into
MuJoCo except ``mj_contactForce``, which only reads memory: ``mj_step`` itself is called from
Python, where the bindings turn MuJoCo's errors into exceptions.
"""

from __future__ import annotations

import ctypes
import functools
import logging
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

__all__ = [
    "DataLayout",
    "MujocoMemory",
    "constraint_rows",
    "data_layout",
    "dry_friction_rows",
    "mujoco_memory",
    "tool_contacts",
]

logger = logging.getLogger(__name__)


class DataLayout(NamedTuple):
    """Where compiled code finds MuJoCo's per-step arrays: byte offsets in ``mjData`` and in
    ``mjContact`` (checked by :func:`data_layout`)."""

    ncon: int
    """Of ``mjData.ncon`` (int): the number of contacts."""
    nefc: int
    """Of ``mjData.nefc`` (int): the number of constraint rows."""
    contact: int
    """Of ``mjData.contact`` (mjContact*)."""
    efc_type: int
    """Of ``mjData.efc_type`` (int*): each row's ``mjtConstraint``."""
    efc_id: int
    """Of ``mjData.efc_id`` (int*): the object of each row (a dof for a dry-friction row)."""
    efc_force: int
    """Of ``mjData.efc_force`` (mjtNum*): each row's force."""
    contact_size: int
    """sizeof(mjContact) [bytes]."""
    contact_frame: int
    """Of ``mjContact.frame`` (mjtNum[9]): the contact frame, its normal first, row-major."""
    contact_geom: int
    """Of ``mjContact.geom`` (int[2]): the two geoms."""


class MujocoMemory(NamedTuple):
    """One ``MjData`` (and its ``MjModel``) as compiled code reads and writes it in place. The
    views do not keep the data alive: whoever holds this holds the ``MjData``."""

    data: int
    """The address of the ``mjData`` struct."""
    model: int
    """The address of the ``mjModel`` struct."""
    contact_force: int
    """The address of MuJoCo's ``mj_contactForce``."""
    layout: DataLayout
    qpos: np.ndarray
    """``data.qpos`` (nq,)."""
    qvel: np.ndarray
    """``data.qvel`` (nv,)."""
    ctrl: np.ndarray
    """``data.ctrl`` (nu,)."""
    qfrc_applied: np.ndarray
    """``data.qfrc_applied`` (nv,) [N·m]."""
    warnings: np.ndarray
    """``data.warning.number`` (mjNWARNING,) int32: how often MuJoCo raised each warning."""
    fwdinv: np.ndarray
    """``data.solver_fwdinv`` (2,): the forward–inverse discrepancies of the last step."""
    niter: np.ndarray
    """``data.solver_niter`` (mjNISLAND,) int32: the solver's iterations per island."""
    wrench: np.ndarray
    """Scratch (6,) for one contact's force."""


# ------------------------------------------------------------------- memory at an address
def _int_at_typing(typingctx: Any, address: Any) -> Any:
    """The C ``int`` at ``address``."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        pointer = builder.inttoptr(args[0], ir.IntType(32).as_pointer())
        return builder.sext(builder.load(pointer), ir.IntType(64))

    return types.int64(types.int64), codegen


def _address_at_typing(typingctx: Any, address: Any) -> Any:
    """The pointer stored at ``address``, as an integer."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        pointer = builder.inttoptr(args[0], ir.IntType(64).as_pointer())
        return builder.load(pointer)

    return types.int64(types.int64), codegen


def _doubles_typing(typingctx: Any, address: Any) -> Any:
    """``address`` as a pointer to doubles (MuJoCo's ``mjtNum``)."""
    pointer = types.CPointer(types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], context.get_value_type(pointer))

    return pointer(types.int64), codegen


def _ints_typing(typingctx: Any, address: Any) -> Any:
    """``address`` as a pointer to C ``int``."""
    pointer = types.CPointer(types.int32)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], context.get_value_type(pointer))

    return pointer(types.int64), codegen


def _call_contact_force_typing(
    typingctx: Any, function: Any, model: Any, data: Any, index: Any, out: Any
) -> Any:
    """``mj_contactForce(model, data, index, out)`` through its address (it only reads)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        function, model, data, index, out = args
        void_pointer = ir.IntType(8).as_pointer()
        double_pointer = ir.DoubleType().as_pointer()
        prototype = ir.FunctionType(
            ir.VoidType(), [void_pointer, void_pointer, ir.IntType(32), double_pointer]
        )
        callee = builder.inttoptr(function, prototype.as_pointer())
        array = context.make_array(signature.args[4])(context, builder, value=out)
        builder.call(
            callee,
            [
                builder.inttoptr(model, void_pointer),
                builder.inttoptr(data, void_pointer),
                builder.trunc(index, ir.IntType(32)),
                array.data,
            ],
        )
        return context.get_dummy_value()

    return types.void(types.int64, types.int64, types.int64, types.int64, out), codegen


_int_at: Any = intrinsic(_int_at_typing)
_address_at: Any = intrinsic(_address_at_typing)
_doubles: Any = intrinsic(_doubles_typing)
_ints: Any = intrinsic(_ints_typing)
_call_contact_force: Any = intrinsic(_call_contact_force_typing)


# --------------------------------------------------------------------------- the readers
@njit(cache=True)
def tool_contacts(
    memory: MujocoMemory,
    tool: int,
    surfaces: np.ndarray,
    surface_normals: np.ndarray,
    force: np.ndarray,
) -> int:
    r"""The contact force of the surfaces on the tool after ``mj_step``, added into
    ``surface_normals`` (m, 3) [N] (per surface, the normal part N n̂ of its contacts' force,
    n̂ from the surface to the tool) and ``force`` (3,) [N] (the total, friction included,
    world frame); returns the number of the tool's contacts. The arithmetic of
    :func:`~hybridctl.plant.mujoco_model.tool_contact_force`: MuJoCo's ``mj_contactForce`` in
    the contact frame (normal first), negated where the tool is the contact's first geom."""
    base, layout = memory.data, memory.layout
    count = 0
    contacts = _address_at(base + layout.contact)
    wrench = memory.wrench
    for i in range(_int_at(base + layout.ncon)):
        address = contacts + i * layout.contact_size
        g1 = _int_at(address + layout.contact_geom)
        g2 = _int_at(address + layout.contact_geom + 4)
        if g1 != tool and g2 != tool:
            continue
        _call_contact_force(memory.contact_force, memory.model, base, i, wrench)
        frame = carray(_doubles(address + layout.contact_frame), (9,))
        sign = 1.0 if g2 == tool else -1.0
        for column in range(3):
            total = 0.0
            for row in range(3):
                total += frame[3 * row + column] * wrench[row]
            force[column] += sign * total
        other = g1 if g2 == tool else g2
        for s in range(surfaces.shape[0]):
            if surfaces[s] == other:
                for column in range(3):
                    surface_normals[s, column] += sign * wrench[0] * frame[column]
                break
        count += 1
    return count


@njit(cache=True)
def dry_friction_rows(memory: MujocoMemory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The constraint rows of the last step: (type (nefc,) int32, object id (nefc,) int32,
    force (nefc,)), views of MuJoCo's arrays valid until the next step."""
    base, layout = memory.data, memory.layout
    rows = _int_at(base + layout.nefc)
    return (
        carray(_ints(_address_at(base + layout.efc_type)), (rows,)),
        carray(_ints(_address_at(base + layout.efc_id)), (rows,)),
        carray(_doubles(_address_at(base + layout.efc_force)), (rows,)),
    )


@njit(cache=True)
def constraint_rows(memory: MujocoMemory) -> int:
    """``nefc`` of the last step."""
    return _int_at(memory.data + memory.layout.nefc)


# ------------------------------------------------------------------------------ the layout
_SCALARS: dict[str, Any] = {
    "int": ctypes.c_int,
    "unsigned int": ctypes.c_uint,
    "char": ctypes.c_char,
    "float": ctypes.c_float,
    "double": ctypes.c_double,
    "mjtNum": ctypes.c_double,
    "mjtByte": ctypes.c_ubyte,
    "mjtBool": ctypes.c_bool,
    "mjtSize": ctypes.c_int64,
    "size_t": ctypes.c_size_t,
    "uintptr_t": ctypes.c_size_t,
    "uint64_t": ctypes.c_uint64,
    "int64_t": ctypes.c_int64,
}


class _UnknownLayout(Exception):
    """A declaration that the ctypes layout below does not know how to lay out."""


def _ctype(node: Any, structures: dict[str, Any]) -> Any:
    from mujoco.introspect import ast_nodes

    if isinstance(node, ast_nodes.PointerType):
        return ctypes.c_void_p
    if isinstance(node, ast_nodes.ArrayType):
        inner = _ctype(node.inner_type, structures)
        for extent in reversed(node.extents):
            if not isinstance(extent, int):
                raise _UnknownLayout(f"array extent {extent!r}")
            inner = inner * extent
        return inner
    if isinstance(node, ast_nodes.ValueType):
        if node.name in _SCALARS:
            return _SCALARS[node.name]
        return _structure(node.name, structures)
    raise _UnknownLayout(f"declaration {node!r}")


def _structure(name: str, structures: dict[str, Any]) -> Any:
    """The ctypes structure of MuJoCo's struct ``name``, from ``mujoco.introspect``."""
    from mujoco.introspect import ast_nodes, structs

    if name not in structures:
        if name not in structs.STRUCTS:
            raise _UnknownLayout(f"type {name!r}")
        fields = []
        for field in structs.STRUCTS[name].fields:
            if not isinstance(field, ast_nodes.StructFieldDecl):
                raise _UnknownLayout(f"{name} has an anonymous member")
            fields.append((field.name, _ctype(field.type, structures)))
        structures[name] = type(name, (ctypes.Structure,), {"_fields_": fields})
    return structures[name]


_PROBE = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body pos="0 0 0.09">
      <joint name="x" type="slide" axis="1 0 0" frictionloss="1"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <geom name="ball" type="sphere" size="0.1" condim="3" friction="0.5"/>
    </body>
  </worldbody>
  <actuator><motor joint="x"/></actuator>
</mujoco>
"""
"""A ball sunk 1 cm into a floor, on a slide joint with dry friction: after ``mj_forward``, one
contact (condim 3) and a dry-friction row, so that ncon = 1 < nefc."""


def _library() -> ctypes.CDLL | None:
    """MuJoCo's shared library, the one the bindings load (from the ``mujoco`` package)."""
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        for path in sorted(folder.glob(pattern)):
            return ctypes.CDLL(str(path))
    return None


def _address(array: np.ndarray) -> int:
    return int(array.__array_interface__["data"][0])


def _checked_layout() -> tuple[DataLayout, int] | str:
    """(the layout, the address of ``mj_contactForce``), or why they cannot be trusted."""
    structures: dict[str, Any] = {}
    try:
        data_struct = _structure("mjData", structures)
        contact_struct = _structure("mjContact", structures)
        warning_struct = _structure("mjWarningStat", structures)
    except (_UnknownLayout, ImportError, AttributeError) as error:
        return f"mujoco.introspect does not describe mjData as expected ({error})"
    library = _library()
    if library is None:
        return "MuJoCo's shared library is not in the mujoco package"

    def offset(struct: Any, name: str) -> int:
        return int(getattr(struct, name).offset)

    layout = DataLayout(
        ncon=offset(data_struct, "ncon"),
        nefc=offset(data_struct, "nefc"),
        contact=offset(data_struct, "contact"),
        efc_type=offset(data_struct, "efc_type"),
        efc_id=offset(data_struct, "efc_id"),
        efc_force=offset(data_struct, "efc_force"),
        contact_size=ctypes.sizeof(contact_struct),
        contact_frame=offset(contact_struct, "frame"),
        contact_geom=offset(contact_struct, "geom"),
    )
    model = mujoco.MjModel.from_xml_string(_PROBE)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    base = data._address

    def pointer(name: str) -> int:
        return int(ctypes.c_void_p.from_address(base + offset(data_struct, name)).value or 0)

    def integer(at: int) -> int:
        return int(ctypes.c_int.from_address(base + at).value)

    def within(name: str) -> int:
        return base + offset(data_struct, name)

    contact = data.contact
    contacts = _address(contact.dist)
    warnings = within("warning") + offset(warning_struct, "number")
    checks = {
        "qpos": pointer("qpos") == _address(data.qpos),
        "qvel": pointer("qvel") == _address(data.qvel),
        "ctrl": pointer("ctrl") == _address(data.ctrl),
        "qfrc_applied": pointer("qfrc_applied") == _address(data.qfrc_applied),
        "solver_niter": within("solver_niter") == _address(data.solver_niter),
        "solver_fwdinv": within("solver_fwdinv") == _address(data.solver_fwdinv),
        "warning": warnings == _address(data.warning.number),
        "ncon": data.ncon == 1 and integer(layout.ncon) == data.ncon,
        "nefc": data.nefc > data.ncon and integer(layout.nefc) == data.nefc,
        "contact": pointer("contact") == contacts and offset(contact_struct, "dist") == 0,
        "efc_type": pointer("efc_type") == _address(data.efc_type),
        "efc_id": pointer("efc_id") == _address(data.efc_id),
        "efc_force": pointer("efc_force") == _address(data.efc_force),
        "sizeof(mjContact)": contact.dist.strides[0] == layout.contact_size,
        "mjContact.frame": _address(contact.frame) == contacts + layout.contact_frame,
        "mjContact.geom": _address(contact.geom) == contacts + layout.contact_geom,
        "dtypes": data.qpos.dtype == np.float64
        and data.efc_type.dtype == np.int32
        and data.warning.number.dtype == np.int32,
    }
    failed = [name for name, passed in checks.items() if not passed]
    if failed:
        return f"MuJoCo {mujoco.__version__}'s mjData is not laid out as described: {failed}"
    function = ctypes.cast(library.mj_contactForce, ctypes.c_void_p).value
    if not function:
        return "MuJoCo's library has no mj_contactForce"
    call = ctypes.CFUNCTYPE(
        None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_double)
    )(function)
    ours, theirs = np.zeros(6), np.zeros(6)
    call(model._address, base, 0, ours.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    mujoco.mj_contactForce(model, data, 0, theirs)
    if not (theirs[0] > 0.0 and np.array_equal(ours, theirs)):
        return "mj_contactForce of MuJoCo's library does not answer as the bindings' does"
    return layout, int(function)


@functools.cache
def data_layout() -> tuple[DataLayout, int] | None:
    """The checked :class:`DataLayout` and the address of ``mj_contactForce`` (module
    docstring), found once per process; None where a check failed (logged with the reason)."""
    checked = _checked_layout()
    if isinstance(checked, str):
        logger.info("MuJoCo plant: compiled reading of mjData is off: %s", checked)
        return None
    return checked


def mujoco_memory(model: mujoco.MjModel, data: mujoco.MjData) -> MujocoMemory | None:
    """The :class:`MujocoMemory` of ``data`` (None where :func:`data_layout` is)."""
    found = data_layout()
    if found is None:
        return None
    layout, function = found
    return MujocoMemory(
        int(data._address),
        int(model._address),
        function,
        layout,
        data.qpos,
        data.qvel,
        data.ctrl,
        data.qfrc_applied,
        data.warning.number,
        data.solver_fwdinv,
        data.solver_niter,
        np.zeros(6),
    )
