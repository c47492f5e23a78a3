"""Wall time of building each shipped scenario (its reference's inverse kinematics, the sizing,
the checks), in this process.

Run: ``python benchmarks/bench_build.py [scenario …] [--repeat N]`` (after one run, so that the
kernels are compiled; by default every shipped scenario at its own duration). Builds each one
once to load its kernels, then ``--repeat`` times, and prints the best wall time [s]: what a
run of it waits for before its first step, beyond the imports and numba's start-up. Compare two
checkouts by running it in each (``PYTHONPATH=<checkout>``), alternately.
"""

from __future__ import annotations

import argparse
import logging
import time

from hybridctl.scenarios import SCENARIOS, get_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    logging.getLogger("constraints").setLevel(logging.ERROR)  # the paper's rank-loss notices
    for name in args.scenarios:
        get_scenario(name)
        walls = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            get_scenario(name)
            walls.append(time.perf_counter() - start)
        print(f"{name:>14}: built in {min(walls):.3f} s (best of {args.repeat})", flush=True)


if __name__ == "__main__":
    main()
