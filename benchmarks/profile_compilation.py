"""What numba compiles for a first run, and how long each function takes.

Run: ``python benchmarks/profile_compilation.py [scenario] [--top N] [--stepper object]`` (a
minute or so). With an empty numba cache (a temporary ``NUMBA_CACHE_DIR``, set before numba is
imported) it runs the scenario (``paper`` by default) for 0.01 s on the chosen stepper (``auto``:
the compiled one) and times every ``Dispatcher.compile``: it prints the whole time, the number
of compilations (of numba's own overloads too), and the functions that took longest, each with
its own time (its callees' compilations taken out) and its total [s].
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time
from collections import defaultdict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="paper")
    parser.add_argument("--top", type=int, default=20)
    parser.add_argument("--stepper", choices=["auto", "object"], default="auto")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        os.environ["NUMBA_CACHE_DIR"] = cache
        from numba.core import dispatcher

        from hybridctl import Hardware, SimulationOptions, simulate
        from hybridctl.scenarios import get_scenario

        compile_one = dispatcher.Dispatcher.compile
        totals: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])
        callees: list[float] = []
        calls = [0]

        def timed(self, signature):  # type: ignore[no-untyped-def]
            start = time.perf_counter()
            calls[0] += 1
            callees.append(0.0)
            try:
                return compile_one(self, signature)
            finally:
                elapsed = time.perf_counter() - start
                inner = callees.pop()
                if callees:
                    callees[-1] += elapsed
                name = f"{self.py_func.__module__}.{self.py_func.__qualname__}"
                totals[name][0] += elapsed - inner
                totals[name][1] += elapsed

        dispatcher.Dispatcher.compile = timed
        logging.disable(logging.WARNING)
        start = time.perf_counter()
        scenario = get_scenario(args.scenario, t_end=0.01)
        simulate(
            scenario.plant,
            scenario.controller,
            scenario.q0,
            scenario.v0,
            t_end=scenario.t_end,
            dt=scenario.dt,
            hardware=Hardware(sensor=scenario.sensor),
            progress=False,
            options=SimulationOptions(integrator=scenario.integrator, stepper=args.stepper),
        )
        whole = time.perf_counter() - start
    print(f"{args.scenario}: {whole:.1f} s, {calls[0]} compilations of {len(totals)} functions")
    print(f"{'own [s]':>8} {'total [s]':>9}  function")
    for name, (own, total) in sorted(totals.items(), key=lambda item: -item[1][0])[: args.top]:
        print(f"{own:8.2f} {total:9.2f}  {name}")


if __name__ == "__main__":
    main()
