"""Cost of a run in the ``realistic`` world against the ``nominal`` one (issue #11: ≤ 1.3×).

Run: ``python benchmarks/bench_worlds.py`` (a few minutes; nothing else heavy at the same time).
For ``ur5-plane`` and the paper case (:data:`hybridctl.scenarios.SCENARIOS`), with the
``fnn-smc`` and ``computed-torque`` controllers, it times ``scenario.run(progress=False,
world=World.preset(name))`` over the scenario's own duration in each world: one warm-up run
(compilation, the true arm's model), then the median of 3 runs. The time is the wall time of
``scenario.run`` (the world's set-up — drawing it, building the true arm — and the simulation).

A third world, the realistic one with control and the force sensor at every simulation step
(:data:`EVERY_STEP_REALISTIC`), shows what its plant, contact, encoders and sensor cost without
the saving of the realistic preset's lower control rate.

It prints a markdown table: wall time per simulated second [s/s], µs per step, and the ratio
to nominal. A realistic run that diverges is reported with its message, and a world
with the same arm, sensors, control and actuators but rigid bilateral contact (no contact
friction: bilateral friction is refused) is timed in its place, its row saying so.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time
from typing import Any

from hybridctl.exceptions import SimulationDiverged
from hybridctl.scenarios import SCENARIOS
from hybridctl.world import World

CASES = ("ur5-plane", "paper")
CONTROLLERS = ("fnn-smc", "computed-torque")

BILATERAL_REALISTIC = {"preset": "realistic", "contact": {"model": "bilateral", "friction": 0.0}}
"""The realistic world with rigid bilateral contact instead of the compliant one-sided one."""

EVERY_STEP_REALISTIC = {
    "preset": "realistic",
    "control": {"rate": "every-step"},
    "sensors": {"force": {"rate": "control"}},
}
"""The realistic world with control (and the force sensor) at every simulation step, as the
nominal world has it: what its plant, contact, friction, encoders and sensor cost alone, without
the saving of a lower control rate."""

WORLDS = {
    "nominal": {"preset": "nominal"},
    "realistic": {"preset": "realistic"},
    "realistic, control every step": EVERY_STEP_REALISTIC,
}
"""The worlds timed, by label."""


def timed_runs(scenario: Any, world: World, runs: int) -> tuple[float, int]:
    """Median wall time [s] of ``runs`` runs of ``scenario`` in ``world`` after one warm-up
    run, and the number of steps of a run."""
    result = scenario.run(progress=False, world=world)  # warm-up: compilation
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        scenario.run(progress=False, world=world)
        times.append(time.perf_counter() - start)
    return statistics.median(times), len(result)


def measure(name: str, controller: str, runs: int) -> list[dict[str, Any]]:
    """The rows of one scenario and controller: nominal, then realistic (or its stand-in)."""
    scenario = SCENARIOS[name](controller=controller)
    rows = []
    nominal_wall = None
    for world_name, world_table in WORLDS.items():
        world, note = World.from_table(world_table), ""
        try:
            wall, steps = timed_runs(scenario, world, runs)
        except SimulationDiverged as error:
            if world_name == "nominal":
                print(f"{name} / {controller}: the nominal run diverges: {error}")
                return []
            print(f"{name} / {controller}: the realistic run diverges: {error}")
            world = World.from_table(BILATERAL_REALISTIC)
            note = "realistic diverged; timed with bilateral rigid contact instead"
            try:
                wall, steps = timed_runs(scenario, world, runs)
            except SimulationDiverged as again:
                print(f"{name} / {controller}: the bilateral stand-in diverges too: {again}")
                rows.append({"case": name, "controller": controller, "world": world_name,
                             "note": "diverged (and so did the bilateral stand-in)"})  # fmt: skip
                continue
        if world_name == "nominal":
            nominal_wall = wall
        rows.append(
            {
                "case": name,
                "controller": controller,
                "world": world_name,
                "t_end": scenario.t_end,
                "dt": scenario.dt,
                "steps": steps,
                "per_second": wall / scenario.t_end,
                "us_per_step": wall / steps * 1e6,
                "ratio": None if nominal_wall is None else wall / nominal_wall,
                "note": note,
            }
        )
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| scenario | controller | world | t_end [s] | dt [s] | steps | wall / simulated s "
        "[s/s] | µs / step | ÷ nominal | note |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for row in rows:
        if "steps" not in row:
            lines.append(
                f"| {row['case']} | {row['controller']} | {row['world']} | | | | | | | "
                f"{row['note']} |"
            )
            continue
        ratio = "" if row["world"] == "nominal" or row["ratio"] is None else f"{row['ratio']:.2f}×"
        if ratio and row["ratio"] > 1.3:
            ratio += " (> 1.3)"
        lines.append(
            f"| {row['case']} | {row['controller']} | {row['world']} | {row['t_end']:g} | "
            f"{row['dt']:g} | {row['steps']} | {row['per_second']:.3f} | "
            f"{row['us_per_step']:.2f} | {ratio} | {row['note']} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=sorted(SCENARIOS))
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    parser.add_argument("--runs", type=int, default=3, help="timed runs after the warm-up")
    arguments = parser.parse_args()
    logging.disable(logging.WARNING)  # the paper's start logs its rank loss on every run
    rows = []
    for name in arguments.cases:
        for controller in arguments.controllers:
            rows.extend(measure(name, controller, arguments.runs))
            print(f"  measured {name} / {controller}", flush=True)
    print()
    print(table(rows))


if __name__ == "__main__":
    main()
