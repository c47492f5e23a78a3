"""Every shipped scenario in every shipped world, with its default controller (issue 22).

Run: ``python benchmarks/bench_worlds.py [--t-end 3] [--plant mujoco]`` (about 10 minutes on 2
cores with a cold cache). Prints one row per scenario and world preset: the controller that ran,
the tool-point RMS error on the true surface [mm] and the normal-force RMS error [N] over
t ≥ 1 s (t ≥ 0.2 s for the paper's cases), the time out of contact [s] (one-sided contacts) or
the time the surface pulled (two-sided ones), or why the run could not be made or stopped. A
world a scenario cannot take is refused with its reason before the run, never silently.
"""

from __future__ import annotations

import argparse
import logging

from hybridctl.exceptions import SimulationDiverged
from hybridctl.results.comparison import compare
from hybridctl.scenarios import SCENARIOS, get_scenario
from hybridctl.world.components import world_from_option
from hybridctl.world.presets import PRESETS
from robots import HybridControlError


def row(scenario: str, world_name: str, t_end: float, plant: str | None) -> list[str]:
    """One line of the table (the module docstring)."""
    try:
        world = world_from_option(world_name, scenario)
        first = get_scenario(scenario, t_end=t_end, plant=plant, world=world)
    except HybridControlError as error:
        return [scenario, world_name, "—", f"refused: {error}", "", ""]
    t_from = min(0.2 if scenario.startswith("paper") else 1.0, 0.5 * t_end)
    name = first.controller.name
    try:
        (result,) = compare(
            lambda law: get_scenario(
                scenario, controller=law, t_end=t_end, plant=plant, world=world
            ),
            [name],
            t_from=t_from,
            world=world,
        )
    except (HybridControlError, SimulationDiverged) as error:
        return [scenario, world_name, name, f"refused: {error}", "", ""]
    if result.stopped is not None:
        return [scenario, world_name, name, f"stopped: {result.stopped}", "", ""]
    m, run = result.metrics, result.result
    pulled = 0.0 if run is None else run.time_pulling(t_from)
    lost = f"out {m['out_of_contact']:.3g} s" if not pulled else f"pulled {pulled:.3g} s"
    return [
        scenario,
        world_name,
        name,
        f"{m['tool_error_rms']:.3g}",
        f"{m['force_error_rms']:.3g}",
        lost,
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--t-end", type=float, default=3.0, help="duration of each run [s] (3)")
    parser.add_argument("--plant", default=None, help="a plant for every run (e.g. mujoco)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    headings = ["scenario", "world", "controller", "tool RMS [mm]", "force RMS [N]", "contact"]
    print("| " + " | ".join(headings) + " |\n|" + "---|" * len(headings))
    for scenario in SCENARIOS:
        for world in PRESETS:
            print(
                "| " + " | ".join(row(scenario, world, args.t_end, args.plant)) + " |", flush=True
            )


if __name__ == "__main__":
    main()
