"""The defaults on arms the repository does not use: a table 2 cm below a well-conditioned
posture's tool point, a circle of 3 cm in 4 s on it at 10 N, no [controller] table.

Run: ``python benchmarks/defaults_on_arms.py [--world WORLD] [--t-end T] [ARM ...]``. Prints per
arm the tool-point RMS error on the surface [mm] and the normal-force RMS error [N] from 1 s on,
against the goals 2 mm and 0.5 N, or the one-line reason the run was refused before it started.
The scenario is :func:`tests/test_defaults_on_arms.table_scenario`.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_defaults_on_arms import FORCE_RMS_N, TOOL_RMS_M, table_scenario

import robots
from hybridctl.world import World

ARMS = (
    ("ur3", {}),
    ("ur10", {}),
    ("ur10_limited", {}),
    ("kinova", {}),
    ("xarm7", {}),
    ("talos_arm", {}),
    ("tiago_no_hand", {}),
    ("anymal_kinova", {}),
    ("baxter", {"chain": "left_gripper"}),
    ("bravo7_no_ee", {}),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="*", help="example-robot-data names (the ten by default)")
    parser.add_argument("--world", default="nominal", help="the world the plant simulates")
    parser.add_argument("--t-end", type=float, default=4.0, help="duration [s]")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    arms = [(name, {}) for name in args.arms] or ARMS
    world = World.preset(args.world)
    print(f"{'arm':<16} {'nv':>3} {'tool RMS mm':>12} {'force RMS N':>12}  holds  wall s")
    for name, options in arms:
        start = time.perf_counter()
        try:
            scenario = table_scenario(name, args.t_end, **options)
            result = scenario.run(world=world)
        except robots.HybridControlError as error:
            print(f"{name:<16} refused: {' '.join(str(error).split())}")
            continue
        window = result.window(1.0)
        tool = float((result.tool_point_errors(window) ** 2).mean() ** 0.5)
        force = result.force_rms_error(1.0)
        holds = "yes" if tool <= TOOL_RMS_M and force <= FORCE_RMS_N else "NO"
        nv = scenario.constraint.robot.nv
        print(
            f"{name:<16} {nv:>3} {tool * 1e3:>12.4f} {force:>12.4f}  {holds:<5}  "
            f"{time.perf_counter() - start:6.1f}"
        )


if __name__ == "__main__":
    main()
