"""Studies: parameter sweeps, Monte Carlo robustness and gain tuning of scenarios, on Dask.

* :class:`Study`, :class:`Axis`, :class:`Distribution` (:func:`uniform`, :func:`normal`,
  :func:`log_uniform`), :func:`load_study`: what varies (:mod:`~hybridctl.studies.spec`); the
  key paths into a scenario (:mod:`~hybridctl.studies.keys`).
* :func:`run_study`: the trials on a Dask cluster (:class:`Execution`), rows into a Parquet
  table as they finish, ``resume`` (:mod:`~hybridctl.studies.runner`,
  :mod:`~hybridctl.studies.results`); :func:`load_results` reads it back.
* :func:`summarize`: figures of each metric against each axis and ``report.md``
  (:mod:`~hybridctl.studies.summary`).
* :func:`load_tuning`, :func:`run_tuning`: Optuna TPE over gains, resumable from its SQLite
  file, the best gains written as a scenario TOML (:mod:`~hybridctl.studies.tuning`).

The names are loaded on first use (PEP 562): Dask, pandas and Optuna take a second to import,
and the command line lists the sub-commands without them.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "METRICS": "metrics",
    "SHIPPED_STUDIES": "spec",
    "Axis": "spec",
    "AxisError": "exceptions",
    "Distribution": "spec",
    "Execution": "runner",
    "Study": "spec",
    "StudyError": "exceptions",
    "StudyOutcome": "runner",
    "Tuning": "tuning",
    "TuningOutcome": "tuning",
    "dask_client": "runner",
    "load_results": "results",
    "load_study": "spec",
    "load_tuning": "tuning",
    "log_uniform": "spec",
    "normal": "spec",
    "run_study": "runner",
    "run_tuning": "tuning",
    "summarize": "summary",
    "uniform": "spec",
    "validate": "spec",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'hybridctl.studies' has no attribute {name!r}")
    return getattr(importlib.import_module(f"hybridctl.studies.{_EXPORTS[name]}"), name)


def __dir__() -> list[str]:
    return __all__
