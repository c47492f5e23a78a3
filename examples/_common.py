"""Command-line options and the run/report/view ending shared by the example scripts."""

from __future__ import annotations

import argparse
import logging

import numpy as np

import robots
from hybridctl.results.outputs import run_scenario, show_live, summary
from hybridctl.scenarios import Scenario


def parser(description: str, duration: float) -> argparse.ArgumentParser:
    """--duration [s], --no-viewer, --out for an example."""
    options = argparse.ArgumentParser(description=description)
    options.add_argument("--duration", type=float, default=duration, help="simulated time [s]")
    options.add_argument("--no-viewer", action="store_true", help="do not open the live viewer")
    options.add_argument("--out", default=None, help="output folder (runs/<scenario>)")
    return options


def finish(scenario: Scenario, args: argparse.Namespace) -> None:
    """Run, print the claims table, write the outputs, and show the motion unless --no-viewer."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    outcome = run_scenario(scenario, args.out or f"runs/{scenario.name}", replay=not args.no_viewer)
    print(summary(scenario, outcome))
    if not args.no_viewer:
        show_live(scenario, outcome.result)


def posture(arm: robots.Robot, step: float = 0.5) -> np.ndarray:
    """A configuration (nq,) away from the straight, singular one, built with ``arm.integrate``.

    Every joint coordinate moves by ``step`` [rad or m] from the neutral configuration, within
    the joint limits: at most 40 % of the way to the limit ahead (backwards when the neutral
    value sits on its upper limit), from the middle of the range when the neutral value lies
    outside it (Kinova's second joint). q itself is never offset: a continuous joint's
    (cos θ, sin θ) stays a unit vector.
    """
    neutral = arm.neutral()
    start = arm.coordinates(neutral)
    lower, upper = arm.joint_limits
    outside = np.isfinite(lower) & np.isfinite(upper) & ((start < lower) | (start > upper))
    middle = start.copy()
    middle[outside] = 0.5 * (lower[outside] + upper[outside])
    ahead, behind = upper - middle, middle - lower
    move = np.where(ahead > 1e-9, np.minimum(step, 0.4 * ahead), -np.minimum(step, 0.4 * behind))
    return arm.integrate(neutral, middle + move - start)
