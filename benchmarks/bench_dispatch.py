"""What numba's per-call type dispatch costs with a StructRef argument, against a call of the
compiled entry point (what :class:`hybridctl.simulation.steppers._DirectCall` does once per
run).

Run: ``python benchmarks/bench_dispatch.py``. Prints ns per call of a compiled function that
takes (StructRef, int, bool, bool) and returns at once, like the compiled step's three calls
(``settle``, ``command``, ``respond``): through the dispatcher, and through its entry point; best
of 5 × 200 000.
"""

from __future__ import annotations

import time

import numba
import numpy as np
from numba import njit, types
from numba.experimental import structref


@structref.register
class _BoxType(types.StructRef):
    def preprocess_fields(self, fields):  # type: ignore[no-untyped-def]
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class _Box(structref.StructRefProxy):
    pass


structref.define_proxy(_Box, _BoxType, ["state"])


@njit
def _step(box, k, check, last):  # type: ignore[no-untyped-def]
    return k


def _per_call(function, box) -> float:  # type: ignore[no-untyped-def]
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for k in range(200_000):
            function(box, k, True, False)
        best = min(best, time.perf_counter() - start)
    return best / 200_000 * 1e9


def main() -> None:
    box = _Box(np.zeros(3))
    _step(box, 0, True, False)
    entry = _step.compile(tuple(numba.typeof(a) for a in (box, 0, True, False)))
    print(f"dispatcher   {_per_call(_step, box):6.0f} ns per call")
    print(f"entry point  {_per_call(entry, box):6.0f} ns per call")


if __name__ == "__main__":
    main()
