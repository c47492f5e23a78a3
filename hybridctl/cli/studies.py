"""The ``study``, ``studies`` and ``tune`` sub-commands of the ``hybridctl`` command line.

:func:`add_commands` adds them to an argparse sub-parsers object. Each handler returns 0 when
done; its typed errors and its Ctrl-C (a KeyboardInterrupt whose message says what was written
and how to resume) reach :func:`hybridctl.cli.commands.main`, which prints them in one line as for
every command.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from robots.exceptions import HybridControlError

if TYPE_CHECKING:
    from hybridctl.studies.runner import Execution

__all__ = ["add_commands"]


def _progress(args: argparse.Namespace) -> bool | None:
    return False if args.quiet else None


def _execution(args: argparse.Namespace) -> Execution:
    """The Dask cluster of ``--scheduler`` and ``--workers``."""
    from hybridctl.studies.runner import Execution

    return Execution(scheduler=args.scheduler, workers=args.workers)


def _cmd_study(args: argparse.Namespace) -> int:
    from hybridctl.studies.results import ResultStore
    from hybridctl.studies.runner import run_study
    from hybridctl.studies.spec import load_study
    from hybridctl.studies.summary import summarize

    out = None
    try:
        study = load_study(args.file)
        out = args.out or f"studies/{study.name}"
        outcome = run_study(
            study,
            out,
            trials=args.trials,
            resume=args.resume,
            execution=_execution(args),
            keep_logs=args.keep_logs,
            progress=_progress(args),
        )
        report = None if args.no_summary else summarize(outcome.out, outcome.table).report
    except KeyboardInterrupt:
        rows = 0
        if out is not None:
            try:
                rows = len(ResultStore(out).table())
            except HybridControlError:
                pass
        raise KeyboardInterrupt(
            f"study interrupted; {rows} trials are in {out}: continue with --resume"
        ) from None
    counts = outcome.counts()
    statuses = ", ".join(f"{counts.get(s, 0)} {s}" for s in ("ok", "diverged", "error"))
    print(
        f"study {study.name}: {outcome.ran} trials run, {outcome.skipped} already done "
        f"({statuses}) in {outcome.elapsed:.1f} s; table {outcome.out / 'trials.parquet'}"
        + (f", report {report}" if report else "")
    )
    return 0


def _describe(path: Any) -> tuple[str, str, str, str]:
    """(kind, scenario, trials, description) of a shipped study file, or why it cannot run."""
    from hybridctl.studies.spec import read_study_file, study_from_mapping

    mapping, _ = read_study_file(path)
    study = study_from_mapping(mapping, path)
    kind = "tune" if "tune" in mapping else "study"
    trials = str(study.trial_count())
    if kind == "tune":
        trials = f"{mapping['tune'].get('trials', 20)}×{trials}"
    description = study.description
    if any(axis.path.startswith("world.") for axis in study.axes) or any(
        path.startswith("world.") for path in study.fixed
    ):
        if not study.base_scenario().supports_world:
            description += " [needs the world model: its scenario has no [world] table yet]"
    return kind, study.scenario, trials, description


def _cmd_studies(args: argparse.Namespace) -> int:
    from hybridctl.studies.spec import SHIPPED_STUDIES

    rows = [(name, *_describe(path)) for name, path in SHIPPED_STUDIES.items()]
    width = max((len(r[0]) for r in rows), default=4)
    print(f"{'name'.ljust(width)}  kind   {'scenario':<12}  {'trials':>7}  description")
    for name, kind, scenario, trials, description in rows:
        print(f"{name.ljust(width)}  {kind:<5}  {scenario:<12}  {trials:>7}  {description}")
    print(
        "\nRun one with `hybridctl study NAME` (or `hybridctl tune NAME`), or a file of your own "
        "with `hybridctl study FILE.toml`."
    )
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from hybridctl.studies.summary import summarize
    from hybridctl.studies.tuning import load_tuning, run_tuning

    out = None
    try:
        tuning = load_tuning(args.file)
        out = args.out or f"studies/{tuning.name}"
        outcome = run_tuning(
            tuning,
            out,
            trials=args.trials,
            storage=args.storage,
            execution=_execution(args),
            progress=_progress(args),
        )
        if not args.no_summary:
            metrics = ["objective", *tuning.objective]
            summarize(outcome.out, metrics=metrics)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(
            f"tune interrupted; the candidates told so far are in the storage (in {out}): run "
            "the same command again to continue"
        ) from None
    params = ", ".join(
        f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
        for k, v in outcome.best_params.items()
    )
    where = (
        f"scenario {outcome.best_scenario} (hybridctl run {outcome.best_scenario})"
        if outcome.best_scenario
        else f"{outcome.best_params_path} (the scenario is built in Python: no scenario file)"
    )
    print(
        f"tune {tuning.name}: {outcome.complete} candidates ({outcome.ran} now), best "
        f"#{outcome.best_trial} objective {outcome.best_value:.4g} with {params}; {where}"
    )
    return 0


def _cluster_options(parser: argparse.ArgumentParser, trials: str) -> None:
    parser.add_argument("--trials", type=int, help=trials)
    parser.add_argument("--out", help="output folder (studies/NAME)")
    parser.add_argument(
        "--scheduler", metavar="URL", help="a running Dask scheduler, e.g. tcp://HOST:8786"
    )
    parser.add_argument(
        "--workers", type=int, help="worker processes of the local cluster (one per core)"
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def add_commands(subparsers: Any) -> None:
    """Add ``study``, ``studies`` and ``tune`` to an argparse sub-parsers object (the one
    returned by ``ArgumentParser.add_subparsers``); each sets ``handler``."""
    study = subparsers.add_parser(
        "study",
        help="run a study: a sweep or Monte Carlo of a scenario on Dask",
        description="Run a study file (or a shipped study by name, see `hybridctl studies`): "
        "its trials on a Dask cluster, one row per trial in OUT/trials.parquet, figures and "
        "OUT/report.md.",
    )
    study.add_argument("file", help="study .toml file, or a shipped study's name")
    _cluster_options(study, "run only the first N trials of the study's list")
    study.add_argument(
        "--resume", action="store_true", help="continue the study in --out (finished trials kept)"
    )
    study.add_argument(
        "--keep-logs", action="store_true", help="write each trial's full log in OUT/logs/"
    )
    study.add_argument("--no-summary", action="store_true", help="no figures and report.md")
    study.set_defaults(handler=_cmd_study)

    listing = subparsers.add_parser("studies", help="list the shipped studies and tunings")
    listing.set_defaults(handler=_cmd_studies)

    tune = subparsers.add_parser(
        "tune",
        help="tune gains with Optuna (TPE) on Dask; resumes from its database",
        description="Tune the parameters of a tuning file ([study] and [tune]) with Optuna's "
        "TPE sampler, each candidate run on the sampled worlds in parallel; the state is kept "
        "in OUT/tune.db (or --storage), so running the command again continues; the best gains "
        "are written as OUT/best.toml, a scenario `hybridctl run` takes.",
    )
    tune.add_argument("file", help="tuning .toml file, or a shipped one's name")
    _cluster_options(tune, "candidates in all, over every run of this tuning ([tune] trials)")
    tune.add_argument("--storage", metavar="URL", help="Optuna storage (sqlite:///OUT/tune.db)")
    tune.add_argument("--no-summary", action="store_true", help="no figures and report.md")
    tune.set_defaults(handler=_cmd_tune)
