"""Running a study on Dask: a LocalCluster of processes by default, or any scheduler.

Each trial is one task (:func:`hybridctl.studies.trial.run_trial`), submitted with
``retries=`` so that an exception of the task itself is tried again; a worker that dies
mid-trial loses nothing either, since the scheduler gives its trials to another worker (after
``distributed.scheduler.allowed-failures`` deaths a trial is recorded as ``error``). Rows come
back through Dask (no shared disk) and are written as they finish
(:class:`~hybridctl.studies.results.ResultStore`).
"""

from __future__ import annotations

import logging
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import pandas as pd
from tqdm import tqdm

from hybridctl.studies.exceptions import StudyError
from hybridctl.studies.keys import BaseScenario
from hybridctl.studies.results import ResultStore
from hybridctl.studies.sampling import expand
from hybridctl.studies.spec import Study, _integer, validate
from hybridctl.studies.trial import TrialOutcome, TrialTask, failed_row, run_trial
from hybridctl.validation import is_integer

if TYPE_CHECKING:
    from distributed import Client

    from hybridctl.scenarios.base import Scenario

__all__ = [
    "Execution",
    "StudyOutcome",
    "StudyPlan",
    "collect",
    "connected",
    "dask_client",
    "plan",
    "run_study",
    "worker_count",
]

logger = logging.getLogger(__name__)

CONNECT_TIMEOUT = 10.0
"""Seconds to wait for a scheduler given by address."""


@dataclass(frozen=True)
class Execution:
    """Where a study's trials run on Dask, and how often a trial that raised is tried again.

    Attributes:
        scheduler: address of a running Dask scheduler (``tcp://HOST:8786``); None: a new
            LocalCluster (unless ``client`` is given).
        workers: processes of the LocalCluster (one per core by default); a scheduler's
            cluster has its own.
        client: an existing Dask client, left open (then ``scheduler`` and ``workers`` are not
            used).
        retries: Dask retries of a task that raised.

    Raises:
        StudyError: ``workers`` not an integer ≥ 1, or ``retries`` not an integer ≥ 0.
    """

    scheduler: str | None = None
    workers: int | None = None
    client: Client | None = None
    retries: int = 2

    def __post_init__(self) -> None:
        if self.workers is not None:
            object.__setattr__(self, "workers", _integer(self.workers, "the number of workers", 1))
        object.__setattr__(self, "retries", _integer(self.retries, "retries", 0))


class StudyPlan(NamedTuple):
    """A validated study and its tasks."""

    study: Study
    base: BaseScenario
    t_from: float
    """Start of the metrics' window [s]."""
    tasks: list[TrialTask]


class StudyOutcome(NamedTuple):
    """What :func:`run_study` did."""

    out: Path
    """The output folder."""
    table: pd.DataFrame
    """Every row of the study so far (this run's and earlier runs')."""
    ran: int
    """Trials run now."""
    skipped: int
    """Trials found finished in the folder (resume)."""
    elapsed: float
    """Wall time of this run [s]."""

    def counts(self) -> dict[str, int]:
        """Trials per status in the table."""
        if not len(self.table):
            return {}
        return {str(k): int(v) for k, v in self.table["status"].value_counts().items()}


def plan(study: Study, trials: int | None = None, keep_logs: bool = False) -> StudyPlan:
    """Validate the study against its scenario and list its tasks (the first ``trials``).

    Raises:
        AxisError, StudyError: see :func:`hybridctl.studies.spec.validate`.
    """
    if trials is not None and (not is_integer(trials) or trials < 1):
        raise StudyError(f"the number of trials must be an integer ≥ 1; got {trials!r}")
    base, t_from = validate(study)
    fixed = study.fixed_assignments()
    tasks = [
        TrialTask(study.name, base, fixed, spec, t_from, study.claims, keep_logs)
        for spec in expand(study, base, trials)
    ]
    return StudyPlan(study, base, t_from, tasks)


_WORKER_CONFIG = {"distributed.worker.profile.enabled": False}
"""The LocalCluster's workers run without Dask's statistical profiler: it takes the GIL every
10 ms to walk the task thread's stack, which slows a trial (a Python loop around short compiled
calls) by about 40 % (``python benchmarks/bench_studies.py``: 235 against 334 ms of simulation
per 3 s trial of the paper's case, parallel efficiency 0.93 against 0.66)."""


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Client]:
    """A Dask client: of an existing scheduler (``tcp://HOST:8786``), or of a new
    ``LocalCluster`` of ``workers`` processes (one per core by default) with one thread each.

    Raises:
        StudyError: the scheduler cannot be reached, or ``workers`` is not a positive integer.
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        if workers is not None:
            logger.warning("--workers is ignored with --scheduler (the cluster has its own)")
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as error:
            raise StudyError(
                f"cannot reach the Dask scheduler at {scheduler} ({type(error).__name__}: "
                f"{' '.join(str(error).split())}); start one with `dask scheduler` and workers "
                "with `dask worker ADDRESS`"
            ) from None
        try:
            yield client
        finally:
            client.close()
        return
    count = _integer(
        (os.cpu_count() or 1) if workers is None else workers, "the number of workers", 1
    )
    quiet = logging.getLogger("distributed")  # the scheduler and nannies log here, at INFO
    level = quiet.level
    quiet.setLevel(logging.WARNING if level < logging.WARNING else level)
    # while the cluster lives: its nannies read the configuration at each (re)start of a worker
    with dask.config.set(_WORKER_CONFIG):
        try:
            try:
                cluster = LocalCluster(
                    n_workers=count,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # any free port (the HTTP routes start regardless)
                    silence_logs=logging.ERROR,
                )
            except (RuntimeError, OSError, TimeoutError) as error:
                raise StudyError(
                    f"the local Dask cluster of {count} workers did not start "
                    f"({type(error).__name__}: {' '.join(str(error).split())}); a script that "
                    "starts one must guard its top level with `if __name__ == '__main__':` "
                    "(its workers are spawned and import it)"
                ) from None
            client = Client(cluster)
            try:
                yield client
            finally:
                client.close()
                cluster.close()
        finally:
            quiet.setLevel(level)


def run_study(
    study: Study,
    out: str | Path | None = None,
    *,
    trials: int | None = None,
    resume: bool = False,
    execution: Execution | None = None,
    keep_logs: bool = False,
    progress: bool | None = None,
    flush_seconds: float = 2.0,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> StudyOutcome:
    """Validate and run a study, writing its rows to ``out`` as trials finish.

    Args:
        study: the study.
        out: output folder (``studies/<name>`` by default).
        trials: run only the first ``trials`` trials of the study's list.
        resume: continue the study in ``out``: its finished trials are not run again.
        execution: the Dask scheduler, LocalCluster workers or client, and the retries
            (:class:`Execution`); a LocalCluster of one worker per core when None.
        keep_logs: write each trial's full log into ``out/logs/<trial_id>/``.
        progress: a progress bar (trials done, failed, ETA); by default when stderr is a
            terminal.
        flush_seconds: rows are written at most this often, as one part each (and at the end,
            and when the run is interrupted).
        on_row: called with each row as it comes back.

    Raises:
        AxisError, StudyError: the study is invalid (before anything runs), its folder holds
            another study, or the scheduler cannot be reached.
    """
    start = time.perf_counter()
    execution = Execution() if execution is None else execution
    prepared = plan(study, trials, keep_logs)
    store = ResultStore(Path("studies") / study.name if out is None else out)
    store.open(study, prepared.base, resume, prepared.t_from)
    finished = store.finished()
    pending = [task for task in prepared.tasks if task.trial.trial_id not in finished]
    skipped = len(prepared.tasks) - len(pending)
    if skipped:
        logger.info("%s: %d trials already finished in %s", study.name, skipped, store.out)
    ran = 0
    if pending:
        settings = _Settings(
            len(prepared.tasks), skipped, progress, execution.retries, flush_seconds, on_row
        )
        with connected(execution, _first_trial(pending[0])) as active:
            ran = _run_on(active, study.name, pending, store, settings)
    store.consolidate()
    return StudyOutcome(store.out, store.table(), ran, skipped, time.perf_counter() - start)


class _Settings(NamedTuple):
    """How :func:`_run_on` runs and reports."""

    total: int
    skipped: int
    progress: bool | None
    retries: int
    flush_seconds: float
    on_row: Callable[[dict[str, Any]], None] | None


@contextmanager
def connected(
    execution: Execution, first_scenario: Callable[[], Scenario] | None = None
) -> Iterator[Client]:
    """The execution's client when it has one (left open), else a new one of
    :func:`dask_client`.

    Before a LocalCluster starts, the scenario ``first_scenario()`` builds (a first trial's)
    takes two steps in this process (:meth:`~hybridctl.scenarios.base.Scenario.warm_up`): on a
    machine whose numba cache lacks its step, this process compiles it on both cores, where each
    Dask worker (a process with threads, :func:`hybridctl.children.fork_helper`) would compile
    it on one while the others waited for its file locks. Its workers then load it. A warm-up that
    fails is the first trial's to report."""
    if execution.client is not None:
        yield execution.client
        return
    if execution.scheduler is None and first_scenario is not None:
        try:
            first_scenario().warm_up()
        except Exception as error:  # the trial that builds it says what is wrong
            logger.debug("no warm-up before the cluster: %s", error)
    with dask_client(execution.scheduler, execution.workers) as own:
        yield own


def _first_trial(task: TrialTask) -> Callable[[], Scenario]:
    """The scenario of ``task`` as its worker builds it, for :func:`connected`'s warm-up."""
    return lambda: task.base.build((*task.fixed, *task.trial.assignments))


def worker_count(client: Client) -> int:
    """Workers of the cluster now (at least 1)."""
    try:
        return max(1, len(client.scheduler_info()["workers"]))
    except Exception:  # only sizes what runs at once
        return 1


def _run_on(
    client: Client, name: str, pending: list[TrialTask], store: ResultStore, settings: _Settings
) -> int:
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    futures = {
        client.submit(
            run_trial,
            task,
            key=f"trial-{task.trial.trial_id}-{token}",
            retries=settings.retries,
            pure=False,
        ): task
        for task in pending
    }
    show = sys.stderr.isatty() if settings.progress is None else settings.progress
    bar = tqdm(
        total=settings.total, initial=settings.skipped, unit="trial", desc=name, disable=not show
    )
    buffer: list[dict[str, Any]] = []
    failed = ran = 0
    last_flush = time.monotonic()

    def flush() -> None:
        nonlocal last_flush
        store.append(buffer)
        buffer.clear()
        last_flush = time.monotonic()

    try:
        for future in as_completed(list(futures)):
            task = futures.pop(future)
            row = collect(future, task, store)
            buffer.append(row)
            ran += 1
            failed += row["status"] != "ok"
            bar.update(1)
            bar.set_postfix(failed=failed, refresh=False)
            if settings.on_row is not None:
                settings.on_row(row)
            if time.monotonic() - last_flush >= settings.flush_seconds:
                flush()
    finally:
        bar.close()
        if futures:
            client.cancel(list(futures))
        flush()
        if futures:
            store.consolidate()
    return ran


def collect(future: Any, task: TrialTask, store: ResultStore) -> dict[str, Any]:
    """The row of a finished future (its log written when it carries one)."""
    if future.status != "finished":
        try:
            error = future.exception()
        except Exception as reason:  # a cancelled future raises here
            error = reason
        return failed_row(
            task,
            f"the trial did not come back from its worker ({type(error).__name__}: {error})",
        )
    outcome: TrialOutcome = future.result()
    if outcome.claims:
        store.describe_claims(outcome.claims)
    if outcome.log is not None and outcome.metadata is not None:
        store.write_log(task.trial.trial_id, outcome.log, outcome.metadata)
    return outcome.row
