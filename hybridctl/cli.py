"""The ``hybridctl`` command line."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

import robots

__all__ = ["main"]


def _cmd_robots(args: argparse.Namespace) -> int:
    models = robots.available_models()
    width = max(len(name) for name in models)
    print(f"{'name'.ljust(width)}  {'source':<18}  {'ee frame':<20}  description")
    for name, entry in models.items():
        frame = entry.ee_frame or "(last body frame)"
        print(f"{name.ljust(width)}  {entry.source:<18}  {frame:<20}  {entry.description}")
    print(f"\n{len(models)} models; any URDF file path is accepted as well.")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(
        prog="hybridctl",
        description="Hybrid force/position control of constrained robot arms.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    listing = commands.add_parser("robots", help="list the loadable robot models")
    listing.set_defaults(handler=_cmd_robots)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hybridctl`` script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    try:
        return int(args.handler(args))
    except robots.HybridControlError as error:
        print(f"hybridctl: error: {error}", file=sys.stderr)
        return 2
