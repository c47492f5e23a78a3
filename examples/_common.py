"""Command-line options and the run/report/view ending shared by the example scripts."""

from __future__ import annotations

import argparse
import logging

from hybridctl.outputs import run_scenario, show_live, summary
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
