"""Compiled code called through its address: a function compiled on its own, called from
another by an indirect call in numba's own calling convention.

numba links a callee's code into each caller's module and optimises and generates it again
there. A caller that takes the callee's address instead holds one indirect call: the callee is
compiled (and cached on disk) once, and each caller compiles only its own code
(``docs/design.md``, "A kernel called through its address"). The compiled step calls each
law's and plant's kernel, and each law's entry, this way (:mod:`hybridctl.hooks`,
:mod:`hybridctl.simulation.compiled_step`).

The caller's side is :func:`call_through_address`, the code of an intrinsic whose first
argument is the address; the callee's side is a :class:`KernelLink`, which compiles the callee
for the argument types the caller passes, checks the type it returns against the one the
caller reads, and writes its address where the caller finds it at run time. Both sides must
agree on the argument types: each intrinsic checks its own at compile time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba import types
from numba.core import cgutils

__all__ = ["KernelLink", "call_through_address"]


def call_through_address(
    result: Any, name: str, arguments: tuple[Any, ...] | None = None
) -> Callable[..., Any]:
    """The code of an intrinsic ``f(address, *values) -> result`` that calls the compiled
    function at ``address`` with ``values`` in numba's calling convention: its exception, if it
    raises one, propagates to the caller, and its result is a new reference, as a direct call's.
    An address of 0 (never linked) raises RuntimeError naming the callee (``name``) instead.
    ``arguments``: the numba types of the callee's arguments, where they are not the values'
    own: ``types.voidptr`` for a StructRef erased to its meminfo's address (an integer value),
    the one argument a StructRef passes."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        address, *values = args
        argument_types = signature.args[1:] if arguments is None else arguments
        for i, (given, passed) in enumerate(zip(argument_types, signature.args[1:], strict=True)):
            if given == types.voidptr and isinstance(passed, types.Integer):  # an address
                values[i] = builder.inttoptr(values[i], context.get_value_type(given))
        call_conv = context.call_conv
        with cgutils.if_unlikely(builder, cgutils.is_null(builder, address)):
            message = f"the compiled step called {name} before its address was linked"
            call_conv.return_user_exc(builder, RuntimeError, (message,))
        function_type = call_conv.get_function_type(result, argument_types)
        callee = builder.inttoptr(address, function_type.as_pointer())
        status, value = call_conv.call_function(builder, callee, result, argument_types, values)
        with cgutils.if_unlikely(builder, status.is_error):
            call_conv.return_status_propagate(builder, status)
        return value

    return codegen


class KernelLink:
    """A compiled function called through its address: compiled (or loaded from the disk
    cache) for ``arguments``, its native address written into ``slot[index]`` (an int64 array
    the caller reads at run time), once.

    Args:
        kernel: the function's dispatcher (``cache=True`` for its compilation to be kept).
        arguments: the numba types of its arguments, those the caller passes.
        result: the numba type the caller reads its result as.
        slot, index: where its address goes.
    """

    def __init__(
        self, kernel: Any, arguments: tuple[Any, ...], result: Any, slot: np.ndarray, index: int
    ) -> None:
        self.kernel, self.arguments, self._result = kernel, arguments, result
        self._slot, self._index = slot, index

    def resolve(self) -> None:
        """Compile or load the function and write its address into the slot (once).

        Raises:
            TypeError: it returns another type than the caller reads (the message names the
                function and both types).
        """
        if self._slot[self._index]:
            return
        self.kernel.compile(self.arguments)
        compiled = self.kernel.overloads[self.arguments]
        returned = compiled.signature.return_type
        if types.unliteral(returned) != self._result:  # a literal has its type's layout
            raise TypeError(
                f"{self.kernel.py_func.__qualname__} returns {returned}; a function of its "
                f"kind must return {self._result} (C-contiguous float64 arrays)"
            )
        address = compiled.library.get_pointer_to_function(compiled.fndesc.llvm_func_name)
        self._slot[self._index] = address
