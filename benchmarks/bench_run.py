"""Wall and CPU time of a whole simulated run of a shipped scenario, in this process.

Run: ``python benchmarks/bench_run.py [scenario] [--t-end T] [--repeat N]`` (after one run, so
that the kernels are compiled; by default ``paper`` for 10 s, 100 001 steps). Runs
``scenario.run()`` once to load its kernels, then ``--repeat`` times, and prints the best wall
time and the best CPU time (``time.process_time``: the time this process ran, which the other
processes of a loaded machine disturb less) [s], and each over the run's steps [µs]. Compare two
checkouts by running it in each, alternately: a change of a few per cent is within one
machine's drift over minutes, not within a pair.
"""

from __future__ import annotations

import argparse
import logging
import time

from hybridctl.scenarios import get_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scenario", nargs="?", default="paper")
    parser.add_argument("--t-end", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    logging.getLogger("constraints").setLevel(logging.ERROR)  # the paper's rank-loss notices
    scenario = get_scenario(args.scenario, t_end=args.t_end)
    steps = len(scenario.run(progress=False))
    walls, cpus = [], []
    for _ in range(args.repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        scenario.run(progress=False)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    wall, cpu = min(walls), min(cpus)
    print(
        f"{args.scenario}, {args.t_end:g} s ({steps} steps): wall {wall:.3f} s "
        f"({wall / steps * 1e6:.2f} µs a step), CPU {cpu:.3f} s ({cpu / steps * 1e6:.2f} µs a step)"
    )


if __name__ == "__main__":
    main()
