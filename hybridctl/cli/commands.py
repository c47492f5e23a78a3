"""The ``hybridctl`` command line: ``robots``, ``paper``, ``scenarios``, ``worlds``, ``run``,
``replay``."""

from __future__ import annotations

import argparse
import atexit
import logging
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import robots
from hybridctl.cli.startup import end_of_the_start
from hybridctl.exceptions import InvalidParameterError, SimulationDiverged

__all__ = ["NOTICE", "build_parser", "main", "run"]

logger = logging.getLogger("hybridctl")

NOTICE = {"notice": True}
"""``extra=`` of an INFO record that a person running a command should see though it asks
nothing of them (numba compiling a part of the step, the live viewer's address): the command
line prints it as ``hybridctl: …``; warnings are for what the user should act on."""


class _Shown(logging.Filter):
    """The records the command line prints: warnings and errors, notices (:data:`NOTICE`), and
    every record of the library's loggers with ``-v``."""

    def __init__(self, verbose: bool) -> None:
        super().__init__()
        self._verbose = verbose

    def filter(self, record: logging.LogRecord) -> bool:
        return (
            record.levelno >= logging.WARNING or self._verbose or getattr(record, "notice", False)
        )


class _Format(logging.Formatter):
    """``LEVEL logger: message``, and a notice as ``hybridctl: message``."""

    def format(self, record: logging.LogRecord) -> str:
        if getattr(record, "notice", False) and record.levelno < logging.WARNING:
            return f"hybridctl: {record.getMessage()}"
        return f"{record.levelname} {record.name}: {record.getMessage()}"


def _cmd_robots(args: argparse.Namespace) -> int:
    models = robots.available_models()
    width = max(len(name) for name in models)
    print(f"{'name'.ljust(width)}  {'source':<18}  {'ee frame':<20}  description")
    for name, entry in models.items():
        frame = entry.ee_frame or "(tip of the longest chain)"
        print(f"{name.ljust(width)}  {entry.source:<18}  {frame:<20}  {entry.description}")
    print(f"\n{len(models)} models; any URDF file path is accepted as well.")
    left_out = robots.left_out_models()
    if left_out:
        loaders = sum(entry.source == "example-robot-data" for entry in models.values())
        print(f"\nLeft out of example-robot-data's {loaders + len(left_out)} loaders:")
        for name, reason in left_out.items():
            print(f"  {name.ljust(width)}  {reason}")
    return 0


def _locked_run(out: str, build: Callable[[], Any], args: argparse.Namespace, world: Any) -> int:
    """Hold the output folder, start the figures' drawers, then build the scenario and run it:
    of two runs into one folder, the one started first keeps it, and the drawers warm up while
    the scenario is built."""
    from hybridctl.results.outputs import DRAWERS, FigureDrawers, OutputFolder

    with OutputFolder(out) as folder, FigureDrawers.started(DRAWERS) as started:
        return _run_and_report(build(), args, world, folder, started)


def _run_and_report(
    scenario, args: argparse.Namespace, world: Any, folder: Any, drawers: Any
) -> int:
    from hybridctl.results.outputs import (
        check_interrupt,
        replay_until_interrupted,
        run_scenario,
        summary,
    )

    replay, progress = not args.no_replay, (False if args.quiet else None)
    log_every = _log_every(args.log_every)
    try:
        if not args.view:
            outcome = run_scenario(
                scenario,
                folder,
                replay=replay,
                progress=progress,
                world=world,
                log_every=log_every,
                drawers=drawers,
            )
            print(summary(scenario, outcome))
            return 0
        from hybridctl.viewer import LiveViewer

        with LiveViewer() as viewer:
            viewer.show_scenario(scenario)  # framed and drawn as the run's replay will be
            print(
                f"live viewer at {viewer.url}: the run is shown as it happens (Ctrl-C to stop)",
                flush=True,
            )
            viewer.open_browser()
            outcome = run_scenario(
                scenario,
                folder,
                replay=replay,
                progress=progress,
                observer=viewer.follow(),
                world=world,
                log_every=log_every,
                drawers=drawers,
            )
            try:  # every output is written: from here on, Ctrl-C ends the live replay
                print(summary(scenario, outcome), flush=True)
                check_interrupt()  # one that compiled code swallowed (see main)
                replay_until_interrupted(viewer, outcome.result, realtime_factor=1.0)
            except KeyboardInterrupt:
                pass
    except SimulationDiverged as error:
        print(f"hybridctl: the run stopped: {error}", file=sys.stderr)
        return 3
    return 0


def _world(option: str | None, scenario: str) -> Any:
    """The world ``--world`` names for ``scenario``; None without the option (hybridctl.world,
    slow to import, is then not imported)."""
    if option is None:
        return None
    from hybridctl.world.components import world_from_option

    return world_from_option(option, scenario)


def _log_every(value: int) -> int:
    if value < 1:
        raise InvalidParameterError(f"--log-every must be an integer ≥ 1 step; got {value}")
    return value


def _cmd_paper(args: argparse.Namespace) -> int:
    from hybridctl import registry
    from hybridctl.scenarios.paper import paper_scenario

    world = _world(args.world, "paper")
    options = {"plant": args.plant, "sensor": args.sensor, "t_end": args.t_end, "dt": args.dt}
    if not args.compare:
        return _locked_run(
            args.out,
            lambda: paper_scenario(controller=args.controller, world=world, **options),
            args,
            world,
        )
    return _compare(
        lambda name: paper_scenario(controller=name, world=world, **options),
        list(registry.CONTROLLERS),
        Path(args.out),
        world,
        _comparison_settings(args, "paper"),
        keep_runs=True,
    )


def _compare(
    build: Callable[[str], Any],
    controllers: Sequence[str],
    out: Path,
    world: Any,
    settings: dict[str, Any],
    keep_runs: bool,
) -> int:
    """Every named controller on the case ``build(name)`` makes, in ``world``
    (:func:`hybridctl.results.comparison.compare`): one table printed, ``comparison.json``, ``.md``
    and the force figure in ``out``; with ``keep_runs`` each controller's run folder as well
    (``out/<controller>/``, as ``run`` writes it). Exit code 3 when every run stopped."""
    from hybridctl.results.comparison import compare, table, write_comparison

    first = build(controllers[0])
    t_from = min(0.2 if first.name.startswith("paper") else 1.0, 0.5 * first.t_end)
    rows = compare(
        build,
        controllers,
        t_from=t_from,
        world=world,
        announce=lambda line: print(f"compare: {line}", file=sys.stderr, flush=True),
        runs_into=out if keep_runs else None,
    )
    settings = {**settings, "t_end": first.t_end, "dt": first.dt, "t_from": t_from}
    files = write_comparison(rows, out, settings)
    print(table(rows))
    print(f"\nmetrics over t ≥ {t_from:g} s; written: {', '.join(str(f) for f in files)}")
    if keep_runs:
        print(f"per-controller results in {out}/<controller>/")
    return 0 if any(row.stopped is None for row in rows) else 3


def _cmd_compare(args: argparse.Namespace) -> int:
    from hybridctl import registry
    from hybridctl.scenarios import get_scenario, scenario_name
    from hybridctl.world.components import world_from_option

    controllers = (
        list(registry.CONTROLLERS)
        if args.controllers is None
        else [name.strip() for name in args.controllers.split(",") if name.strip()]
    )
    if not controllers:
        raise InvalidParameterError(
            f"--controllers names no controller ({args.controllers!r}); give a comma-separated "
            f"list of: {', '.join(registry.CONTROLLERS)}"
        )
    unknown = [name for name in controllers if name not in registry.CONTROLLERS]
    if unknown:
        raise InvalidParameterError(
            f"unknown controller {', '.join(unknown)}; known: {', '.join(registry.CONTROLLERS)}"
        )
    world = world_from_option(args.world, args.scenario)
    options = {"t_end": args.t_end, "dt": args.dt, "plant": args.plant, "world": world}
    out = Path(args.out or f"runs/{scenario_name(args.scenario)}-compare")
    return _compare(
        lambda name: get_scenario(args.scenario, controller=name, **options),
        controllers,
        out,
        world,
        _comparison_settings(args, args.scenario),
        keep_runs=False,
    )


def _comparison_settings(args: argparse.Namespace, scenario: str) -> dict[str, Any]:
    return {
        "scenario": scenario,
        "world": args.world or "scenario's own",
        "plant": args.plant or "scenario's own",
    }


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from hybridctl.scenarios import SCENARIO_FILES, SCENARIOS

    for name in SCENARIOS:
        where = f"{SCENARIO_FILES[name]}" if name in SCENARIO_FILES else "Python"
        print(f"{name:<16} {where}")
    print(
        "\nRun one with `hybridctl run NAME`, or a file of your own with `hybridctl run FILE.toml`."
    )
    return 0


def _cmd_worlds(args: argparse.Namespace) -> int:
    from hybridctl.world.presets import DESCRIPTIONS, SCENARIO_WORLDS

    width = max(len(name) for name in DESCRIPTIONS)
    for name, description in DESCRIPTIONS.items():
        print(f"{name.ljust(width)}  {description}")
    for scenario, aliases in SCENARIO_WORLDS.items():
        for option, preset in aliases.items():
            print(f"\n--world {option} means {preset} for the scenario {scenario}", end="")
    print(
        "\n\nUse one with `--world NAME`, or a world TOML file of your own (`--world FILE.toml`; "
        "`preset = NAME` in it starts from a preset). Sources: hybridctl/world/presets.py."
    )
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from hybridctl import registry
    from hybridctl.scenarios import get_scenario, scenario_name

    world = _world(args.world, args.scenario)
    options = {
        "t_end": args.t_end,
        "dt": args.dt,
        "plant": args.plant,
        "sensor": args.sensor,
        "world": world,
    }
    if args.out is None:
        args.out = f"runs/{scenario_name(args.scenario)}"
    if args.compare:
        return _compare(
            lambda name: get_scenario(args.scenario, controller=name, **options),
            list(registry.CONTROLLERS),
            Path(args.out),
            world,
            _comparison_settings(args, args.scenario),
            keep_runs=True,
        )
    return _locked_run(
        args.out,
        lambda: get_scenario(args.scenario, controller=args.controller, **options),
        args,
        world,
    )


def _cmd_replay(args: argparse.Namespace) -> int:
    from hybridctl.results.outputs import check_output_file, check_output_folder
    from hybridctl.viewer import replay_directory

    directory = Path(args.directory)
    output = Path(args.output) if args.output else None
    # Saved-run errors (a missing folder, a truncated or corrupt file, a log of NaN) are raised
    # by replay_directory as OutputError, and printed by main() on one line.
    if output is None:
        check_output_folder(directory)
    else:
        check_output_file(output)
    path = replay_directory(directory, output)
    print(f"replay written to {path} ({path.stat().st_size / 1e6:.1f} MB)")
    if args.open:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())
    return 0


def _case_flags(registry: Any) -> argparse.ArgumentParser:
    """The flags of every command that simulates a case: its duration, step, plant and world."""
    flags = argparse.ArgumentParser(add_help=False)
    flags.add_argument("--t-end", type=float, help="duration [s]")
    flags.add_argument("--dt", type=float, help="step [s]")
    flags.add_argument("--plant", choices=list(registry.PLANTS))
    flags.add_argument(
        "--world",
        help="the world the plant simulates: nominal (the controller's own model, the "
        "default), realistic (for the paper's case, its groove), a preset of `hybridctl "
        "worlds` with +SENSOR, +CONTROL and +TOOL presets, or a world TOML file",
    )
    return flags


def _run_flags(registry: Any) -> argparse.ArgumentParser:
    """The flags of a command that runs one case and writes its outputs (paper, run)."""
    flags = argparse.ArgumentParser(add_help=False)
    flags.add_argument("--controller", choices=list(registry.CONTROLLERS))
    flags.add_argument(
        "--sensor",
        choices=list(registry.SENSORS),
        help="ideal: force loop solved jointly; sampled: previous step's force",
    )
    flags.add_argument(
        "--log-every",
        type=int,
        default=1,
        metavar="N",
        help="keep the samples k and k + 1 of every N steps in result.npz (long runs)",
    )
    flags.add_argument(
        "--view",
        action="store_true",
        help="follow the run in the live Meshcat viewer, then replay it",
    )
    flags.add_argument(
        "--compare", action="store_true", help="run every named controller and print one table"
    )
    flags.add_argument("--no-replay", action="store_true", help="skip the HTML replay")
    flags.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return flags


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    from hybridctl import registry
    from hybridctl.cli.studies import add_commands as add_study_commands

    parser = argparse.ArgumentParser(
        prog="hybridctl",
        description="Hybrid force/position control of constrained robot arms.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_study_commands(commands)

    listing = commands.add_parser("robots", help="list the loadable robot models")
    listing.set_defaults(handler=_cmd_robots)

    # each command gets its own copies of the shared flags: argparse shares a parent's actions,
    # so that paper's defaults set on shared ones would become run's and compare's too
    paper = commands.add_parser(
        "paper",
        parents=[_case_flags(registry), _run_flags(registry)],
        help="run the paper's case: metrics, figures, replay",
        description="Run the canonical case of Wang & Sun (planar 2-link arm on the wall x = 0) "
        "and write result files, metrics.json, the paper's figures and an HTML replay. "
        "Defaults: --t-end 10, --dt 1e-4, --plant rigid, --sensor ideal, and the paper's law "
        "fnn-smc in the idealised world (fnn-smc-sampled in any other).",
    )
    paper.add_argument("--out", default="runs/paper", help="output folder (runs/paper)")
    paper.set_defaults(handler=_cmd_paper, t_end=10.0, dt=1e-4, plant="rigid", sensor="ideal")

    comparing = commands.add_parser(
        "compare",
        parents=[_case_flags(registry)],
        help="every controller on one case and world: one table, comparison.json/.md, a figure",
    )
    comparing.add_argument("scenario", help="scenario name or path of a .toml file")
    comparing.add_argument("--controllers", help="comma-separated names (all by default)")
    comparing.add_argument(
        "--out",
        help="output folder (runs/NAME-compare); the metrics are taken from t = 0.2 s (paper) "
        "or 1 s on (at most half the run)",
    )
    comparing.set_defaults(handler=_cmd_compare)

    listing = commands.add_parser("scenarios", help="list the shipped scenarios")
    listing.set_defaults(handler=_cmd_scenarios)

    worlds = commands.add_parser("worlds", help="list the world presets")
    worlds.set_defaults(handler=_cmd_worlds)

    run = commands.add_parser(
        "run",
        parents=[_case_flags(registry), _run_flags(registry)],
        help="run a shipped scenario or a scenario TOML file",
        description="Run a scenario by name (see `hybridctl scenarios`) or from a TOML file; "
        "options override the scenario's own settings.",
    )
    run.add_argument("scenario", help="scenario name or path of a .toml file")
    run.add_argument("--out", help="output folder (runs/NAME)")
    run.set_defaults(handler=_cmd_run)

    replay = commands.add_parser("replay", help="write (and open) the HTML replay of a saved run")
    replay.add_argument("directory", help="folder with result.npz and metadata.json")
    replay.add_argument("--output", help="HTML file (DIR/replay.html)")
    replay.add_argument("--open", action="store_true", help="open it in the browser")
    replay.set_defaults(handler=_cmd_replay)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hybridctl`` script; returns the process exit code.

    Exit codes: 0 done, 2 an error of the library or one the system raised (one line on
    stderr), 3 the run diverged, 130 interrupted by Ctrl-C (one line saying where the run was
    and what it wrote). Every command, the studies' included, ends through here.
    """
    try:
        end_of_the_start()
        from hybridctl.results.outputs import interrupt_guard

        # Ctrl-C that numba swallows while it compiles is counted, and raised again by the run
        # (hybridctl.results.outputs.check_interrupt) instead of being lost.
        with interrupt_guard():
            parser = build_parser()
            args = parser.parse_args(argv)
            handler = logging.StreamHandler(sys.stderr)
            handler.setFormatter(_Format())
            handler.addFilter(_Shown(args.verbose))
            logging.basicConfig(level=logging.WARNING, handlers=[handler])
            # the library's notices, and its debug lines with -v (not numba's compiler passes)
            for package in ("hybridctl", "robots", "constraints"):
                logging.getLogger(package).setLevel(logging.DEBUG if args.verbose else logging.INFO)
            for option in ("out", "output"):
                if getattr(args, option, None) == "":
                    raise InvalidParameterError(
                        f"--{option} is empty: name the folder or file to write (an empty "
                        "name would write into the current folder)"
                    )
            return int(args.handler(args))
    except robots.HybridControlError as error:
        print(f"hybridctl: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    except OSError as error:  # what the system refused (a full disk, a file it cannot write)
        if isinstance(error, BrokenPipeError):  # the output was piped into a reader that
            sys.stderr.close()  # stopped (`| head`): nothing to say
            return 0
        print(f"hybridctl: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as interrupt:
        # hybridctl.results.outputs.RunInterrupted says where the run was and what it wrote; a bare
        # Ctrl-C (outside a run) may carry the simulated time it stopped at.
        message = str(interrupt)
        if not message:
            reached = getattr(interrupt, "time", None)
            message = "interrupted" if reached is None else f"interrupted at t = {reached:g} s"
        print(f"hybridctl: {message}", file=sys.stderr)
        # A KeyboardInterrupt that went through exec() of a string (as scipy's imports run
        # one) is marked unhandled by CPython, which then ends the process with SIGINT, not
        # with the code returned here; exec() of a string that succeeds clears that mark.
        exec("")
        return 130
    except Exception:
        # A library that caught the KeyboardInterrupt of a Ctrl-C (trimesh's optional imports
        # keep it as a placeholder) fails afterwards with an error of its own: that failure is
        # the interrupt's, not a fault to report with a traceback.
        from hybridctl.results.outputs import interrupt_pending

        if not interrupt_pending():
            raise
        print("hybridctl: interrupted", file=sys.stderr)
        return 130


def run() -> NoReturn:
    """The ``hybridctl`` script and ``python -m hybridctl``: :func:`main`, then the end of the
    process with its exit code, without the interpreter's teardown of every loaded module.

    That teardown frees every module and object one by one, which after a simulation is a
    noticeable part of a short command's wall time, and a finished command has no use for it.
    The exit handlers (``atexit``: temporary folders, multiprocessing's and logging's clean-up)
    still run, and both output streams are flushed, first.
    """
    code = main()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed, or a pipe whose reader has gone: nothing to say
            pass
    os._exit(code)
