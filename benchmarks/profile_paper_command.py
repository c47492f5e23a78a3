"""Where the wall time of ``hybridctl paper`` goes, in the main process.

Run: ``python benchmarks/profile_paper_command.py [--out DIR]`` (after one run, so that the
kernels are compiled). Runs ``hybridctl paper`` in this process and prints the time [s] since
the start of this script at: the imports done, ``run_scenario`` entered, the simulation loop
entered and left, ``run_scenario`` left. What comes before ``run_scenario`` is the imports and
the command line; between it and the loop the scenario's set-up, numba's start-up and the
loading of the cached step; after the loop the saving, the claims and the wait for the figure
and replay workers. The interpreter's own start and exit are outside (compare with
``/usr/bin/time python -m hybridctl paper``).
"""

from __future__ import annotations

import argparse
import time

START = time.perf_counter()

import hybridctl.cli as cli  # noqa: E402
import hybridctl.outputs as outputs  # noqa: E402
import hybridctl.simulation.loop as loop  # noqa: E402


def _mark(label: str) -> None:
    print(f"[{time.perf_counter() - START:6.3f} s] {label}", flush=True)


def _marked(function, before: str, after: str):  # type: ignore[no-untyped-def]
    def wrapper(*args, **kwargs):  # type: ignore[no-untyped-def]
        _mark(before)
        try:
            return function(*args, **kwargs)
        finally:
            _mark(after)

    return wrapper


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/profile-paper", help="the run's output folder")
    out = parser.parse_args().out
    _mark("imports done")
    outputs.run_scenario = _marked(
        outputs.run_scenario, "run_scenario entered", "run_scenario left"
    )
    loop._loop = _marked(loop._loop, "loop entered", "loop left")
    cli.main(["paper", "--out", out])
    _mark("command returned")


if __name__ == "__main__":
    main()
