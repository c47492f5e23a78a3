"""What numba compiles for a first run, and how long each function takes.

Run: ``python benchmarks/profile_compilation.py [scenario] [--top N] [--stepper object] [--then
CONTROLLER …] [--then-world WORLD …]`` (a minute or so). With an empty numba cache (a temporary
``NUMBA_CACHE_DIR``, set before numba is imported) it runs the scenario (``paper`` by default)
for 0.01 s on the chosen stepper (``auto``: the compiled one) and times every
``Dispatcher.compile``, all in this process (serially, without the first run's compilation on
both cores): it prints the whole time, the number of compilations (of numba's own overloads
too), and the functions that took longest, each with its own time (its callees' compilations
taken out) and its total [s], and how much of the whole was LLVM's (optimising each module with
its callees linked in, and generating its machine code). ``--then`` runs the same case with
another controller after it and profiles that run on its own: what a new law costs once the
rest is compiled (e.g. ``ur5-plane --then computed-torque --then hybrid-rc``); ``--then-world``
runs the scenario's own controller in a world (a preset name: ``realistic``) after those, and
profiles what the world adds (its plant, encoders, the controller's own model).
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import threading
import time
from collections import defaultdict


def _run(scenario_name: str, controller: str | None, stepper: str, world: str | None) -> None:
    from hybridctl import Hardware, SimulationOptions, simulate
    from hybridctl.scenarios import get_scenario
    from hybridctl.world import World

    scenario = get_scenario(scenario_name, t_end=0.01, controller=controller)
    if world is not None:
        scenario.run(progress=False, world=World.preset(world))
        return
    simulate(
        scenario.plant,
        scenario.controller,
        scenario.q0,
        scenario.v0,
        t_end=scenario.t_end,
        dt=scenario.dt,
        hardware=Hardware(sensor=scenario.sensor),
        progress=False,
        options=SimulationOptions(integrator=scenario.integrator, stepper=stepper),
    )


def _report(title: str, seconds: float, calls: int, totals: dict, llvm: float, top: int) -> None:
    print(
        f"{title}: {seconds:.1f} s, {calls} compilations of {len(totals)} functions; "
        f"{llvm:.1f} s of it in LLVM (optimising and generating machine code)"
    )
    print(f"{'own [s]':>8} {'total [s]':>9}  function")
    for name, (own, total) in sorted(totals.items(), key=lambda item: -item[1][0])[:top]:
        print(f"{own:8.2f} {total:9.2f}  {name}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="paper")
    parser.add_argument("--top", type=int, default=20)
    parser.add_argument("--stepper", choices=["auto", "object"], default="auto")
    parser.add_argument(
        "--then",
        metavar="CONTROLLER",
        action="append",
        default=[],
        help="after the first run, the same case with this controller, profiled on its own "
        "(what a new law compiles once the rest is compiled); may be repeated",
    )
    parser.add_argument(
        "--then-world",
        metavar="WORLD",
        action="append",
        default=[],
        help="after those runs, the scenario in this world preset, profiled on its own; may be "
        "repeated",
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        os.environ["NUMBA_CACHE_DIR"] = cache
        # a second thread keeps every compilation in this process, where it is timed: the
        # compilation ahead forks nothing where other threads run (simulation/compile_ahead.py)
        keep_in_process = threading.Event()
        threading.Thread(target=keep_in_process.wait, daemon=True).start()
        from numba.core import dispatcher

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
        from numba.core import codegen

        llvm = [0.0]

        def in_llvm(method):  # type: ignore[no-untyped-def]
            def wrapper(self, *arguments):  # type: ignore[no-untyped-def]
                start = time.perf_counter()
                try:
                    return method(self, *arguments)
                finally:
                    llvm[0] += time.perf_counter() - start

            return wrapper

        # a function's own optimisation as numba adds it, then its module's with its callees
        # linked in, and the machine code of the whole
        for name in ("_optimize_functions", "finalize"):
            setattr(codegen.CPUCodeLibrary, name, in_llvm(getattr(codegen.CPUCodeLibrary, name)))
        logging.disable(logging.WARNING)
        runs = (
            [(None, None)] + [(c, None) for c in args.then] + [(None, w) for w in args.then_world]
        )
        for controller, world in runs:
            totals.clear()
            calls[0] = 0
            llvm[0] = 0.0
            start = time.perf_counter()
            _run(args.scenario, controller, args.stepper, world)
            title = (
                f"then the world {world}"
                if world is not None
                else (args.scenario if controller is None else f"then {controller}")
            )
            _report(title, time.perf_counter() - start, calls[0], totals, llvm[0], args.top)


if __name__ == "__main__":
    main()
