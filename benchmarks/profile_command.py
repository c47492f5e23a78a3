"""Where the wall time of a ``hybridctl`` command goes, in the main process.

Run: ``python benchmarks/profile_command.py [ARGUMENTS…]`` (after one run, so that the kernels
are compiled; by default ``paper --out runs/profile-paper``, e.g. ``run ur5-plane --t-end 1
--no-replay -q --out runs/profile-ur5``). Runs the command in this process and prints the time
[s] since the start of this script at: the imports done, ``run_scenario`` entered, the
simulation loop entered and left, ``run_scenario`` left. Up to the loop is the run's set-up:
the imports, the command line and the scenario (its reference's inverse kinematics, the
sizing), numba's start-up and the loading of the cached step; after the loop the saving, the
claims and the wait for the figure and replay workers. The interpreter's own start and exit are
outside (compare with ``/usr/bin/time python -m hybridctl …``).
"""

from __future__ import annotations

import sys
import time

START = time.perf_counter()

import hybridctl.cli.commands as cli  # noqa: E402
import hybridctl.results.outputs as outputs  # noqa: E402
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
    arguments = sys.argv[1:] or ["paper", "--out", "runs/profile-paper"]
    _mark("imports done")
    outputs.run_scenario = _marked(
        outputs.run_scenario, "run_scenario entered", "run_scenario left"
    )
    loop._loop = _marked(loop._loop, "loop entered", "loop left")
    cli.main(arguments)
    _mark("command returned")


if __name__ == "__main__":
    main()
