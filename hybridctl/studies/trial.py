"""One trial, as a worker runs it: build the scenario, simulate, measure; never raise.

:func:`run_trial` is what a Dask worker executes (and what a serial run calls): it returns one
row of the results table whatever happens, with the status ``ok``, ``diverged`` (the message of
:class:`~hybridctl.exceptions.SimulationDiverged`: when and why) or ``error`` (the exception's
type and message), and, when asked, the run's full log.
"""

from __future__ import annotations

import io
import json
import logging
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, NamedTuple

import numpy as np

from hybridctl.exceptions import SimulationDiverged
from hybridctl.results.result import ARRAYS
from hybridctl.studies.keys import Assignment, BaseScenario
from hybridctl.studies.metrics import (
    METRICS,
    claim_columns,
    claim_descriptions,
    comparison_metrics,
)
from hybridctl.studies.sampling import TrialSpec

__all__ = ["STATUSES", "TrialOutcome", "TrialTask", "failed_row", "run_trial"]

STATUSES = ("ok", "diverged", "error")
"""A trial's status: it ran to the end, the simulation diverged, or something raised."""

_CAPTURED_LOGGERS = ("hybridctl", "constraints", "robots")
_MESSAGE_LENGTH = 2000


class TrialTask(NamedTuple):
    """Everything a worker needs for one trial (no file is read on the worker)."""

    study: str
    """The study's name."""
    base: BaseScenario
    """The base scenario (its description travels with the task)."""
    fixed: tuple[Assignment, ...]
    """The study's fixed settings."""
    trial: TrialSpec
    """The trial."""
    t_from: float
    """Start of the metrics' window [s]."""
    claims: bool
    """Compute the scenario's claims table."""
    keep_log: bool
    """Send the run's full log back."""


class TrialOutcome(NamedTuple):
    """What a trial sends back."""

    row: dict[str, Any]
    """The results table's row."""
    log: bytes | None = None
    """``result.npz`` of the run (:data:`hybridctl.results.result.ARRAYS`), when asked and it
    ran."""
    metadata: str | None = None
    """``metadata.json`` of the run, with the log."""
    claims: dict[str, dict[str, str]] | None = None
    """The claims' columns → their names, what they claim and their units."""


def _row(task: TrialTask) -> dict[str, Any]:
    trial = task.trial
    controller = trial.params.get("controller.name", task.base.value("controller.name"))
    for assignment in task.fixed:
        if assignment.path == "controller.name":
            controller = assignment.value
    return {
        "study": task.study,
        "trial_id": trial.trial_id,
        "position": trial.position,
        "sample": trial.sample,
        "repeat": trial.repeat,
        "seed": trial.seed,
        **trial.params,
        "controller": controller if isinstance(controller, str) else "fnn-smc",
        "status": "error",
        "message": "",
        "diverged_at_s": float("nan"),
        **dict.fromkeys(METRICS, float("nan")),
        "steps": 0,
        "build_s": float("nan"),
        "sim_time_s": float("nan"),
        "metrics_s": float("nan"),
        "claims_s": float("nan"),
        "wall_time_s": float("nan"),
        "warnings": "",
        "worker": "",
    }


def failed_row(task: TrialTask, message: str) -> dict[str, Any]:
    """The row of a trial that did not come back from its worker (e.g. a worker that died
    every time it ran it)."""
    row = _row(task)
    row["message"] = message[:_MESSAGE_LENGTH]
    return row


@contextmanager
def _captured() -> Iterator[list[str]]:
    """The library's log records of WARNING and above, and Python warnings, kept instead of
    printed (a worker's stderr is no place for them)."""
    messages: list[str] = []

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            messages.append(record.getMessage())

    handler = Collect(logging.WARNING)
    loggers = [logging.getLogger(name) for name in _CAPTURED_LOGGERS]
    saved = [logger.propagate for logger in loggers]
    for logger in loggers:
        logger.addHandler(handler)
        logger.propagate = False
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield messages
        messages.extend(f"{w.category.__name__}: {w.message}" for w in caught)
    finally:
        for logger, propagate in zip(loggers, saved, strict=True):
            logger.removeHandler(handler)
            logger.propagate = propagate


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


def _one_line(error: BaseException) -> str:
    return f"{type(error).__name__}: {' '.join(str(error).split())}"[:_MESSAGE_LENGTH]


def run_trial(task: TrialTask) -> TrialOutcome:
    """Run one trial and return its row (and its log when ``task.keep_log``); never raises
    for what the trial does (a diverging run, a scenario that does not build, an error in the
    metrics)."""
    start = time.perf_counter()
    row = _row(task)
    row["worker"] = _worker_address()
    log: bytes | None = None
    metadata: str | None = None
    described: dict[str, dict[str, str]] | None = None
    with _captured() as messages:
        try:
            begin = time.perf_counter()
            scenario = task.base.build((*task.fixed, *task.trial.assignments))
            row["build_s"] = time.perf_counter() - begin
            row["controller"] = str(scenario.settings.get("controller", row["controller"]))
            if hasattr(scenario.sensor, "seed"):
                scenario.sensor.seed = task.trial.seed
            result = scenario.run(progress=False)
        except SimulationDiverged as error:
            row["status"] = "diverged"
            row["message"] = " ".join(str(error).split())[:_MESSAGE_LENGTH]
            row["diverged_at_s"] = float(error.time)
        except Exception as error:  # a failing trial never stops the study
            row["message"] = _one_line(error)
        else:
            row["status"] = "ok"
            row["steps"] = len(result)
            row["sim_time_s"] = float(result.metadata.get("wall_time_s", float("nan")))
            notes = []
            begin = time.perf_counter()
            try:
                row.update(comparison_metrics(scenario, result, task.t_from))
            except Exception as error:
                notes.append(f"metrics not computed: {_one_line(error)}")
            row["metrics_s"] = time.perf_counter() - begin
            if task.claims:
                begin = time.perf_counter()
                try:
                    claims = scenario.claims(result)
                    row.update(claim_columns(claims))
                    described = claim_descriptions(claims)
                except Exception as error:
                    notes.append(f"claims not computed: {_one_line(error)}")
                row["claims_s"] = time.perf_counter() - begin
            row["message"] = "; ".join(notes)[:_MESSAGE_LENGTH]
            if task.keep_log:
                stream = io.BytesIO()
                np.savez(stream, **{name: getattr(result, name) for name in ARRAYS})
                log = stream.getvalue()
                metadata = json.dumps(result.metadata, indent=2, default=str)
    row["warnings"] = "; ".join(dict.fromkeys(messages))[:_MESSAGE_LENGTH]
    row["wall_time_s"] = time.perf_counter() - start
    return TrialOutcome(row, log, metadata, described)
