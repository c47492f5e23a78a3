r"""Gain tuning: Optuna's TPE sampler over key paths, each candidate judged on sampled worlds.

A tuning file is a study file (its ``[study]`` table: the base scenario, the fixed settings,
and the axes and ``samples`` that make the *worlds*, the conditions every candidate is run in)
with a ``[tune]`` table::

    [tune]
    trials = 40                  # candidates evaluated (in all, over every resumed run)
    seed = 0                     # TPE's seed
    aggregate = "worst"          # "mean" or "worst" (max) of the worlds' values
    penalty = 1000.0             # a world's value when its trial diverged or failed
    parallel = 2                 # candidates in flight at once (default: the workers)

    [tune.objective]             # weights of the metrics (hybridctl.studies.metrics.METRICS)
    force_error_rms = 1.0        # per N
    tool_error_rms = 1000.0      # per m

    [tune.parameters]            # the search space, by key path
    "controller.k1" = { low = 5.0, high = 50.0, log = true }
    "controller.k_d" = { low = 0.5, high = 2.0, log = true, scale = true }
    "controller.switching" = { choices = ["sign", "boundary-layer"] }

A world's value is Σ weight · metric; a candidate's objective is their mean or their worst
case, minimised. The worlds are the same for every candidate (common random numbers). The
state lives in an Optuna storage (SQLite file ``OUT/tune.db`` by default): running the same
tuning again continues it. A candidate's rows (one per world, with columns ``tune_trial`` and
``objective``) go into ``OUT``'s results table (:mod:`hybridctl.studies.results`), one part
written atomically, *before* the candidate is told; so a run killed at any point leaves every
told candidate with all its rows, and the next run reconciles the rest
(:meth:`_TuningRun.reconcile`): a candidate stopped after its rows is told with their value, one
stopped before them is evaluated again with the same parameters, and no row is written twice.
The best candidate is written as ``best-params.toml`` and, for a scenario
described as TOML, as ``best.toml``: the base scenario with the best gains, which
``hybridctl run best.toml`` takes (the tuning's fixed settings are listed in its header, not
applied).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import sys
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal, NamedTuple

from pydantic import AliasChoices, Field, model_validator
from tqdm import tqdm

from hybridctl.results.atomic_files import replacing
from hybridctl.studies.exceptions import AxisError, StudyError
from hybridctl.studies.keys import Assignment, BaseScenario, plain
from hybridctl.studies.metrics import METRICS
from hybridctl.studies.results import ResultStore
from hybridctl.studies.sampling import TrialSpec, expand
from hybridctl.studies.spec import (
    CHECK_T_END,
    Axis,
    KeyPath,
    Study,
    _integer,
    log_uniform,
    read_study_file,
    study_error,
    study_from_mapping,
    uniform,
    validate,
)
from hybridctl.studies.trial import TrialTask, run_trial
from hybridctl.toml_file import UnwritableToml, toml_text
from hybridctl.validation import FLAG, Expect, Fault, Record, Refused, integer, number

if TYPE_CHECKING:
    from distributed import Client

    from hybridctl.scenarios.base import Scenario
    from hybridctl.studies.runner import Execution

__all__ = ["AGGREGATES", "Parameter", "Tuning", "TuningOutcome", "load_tuning", "run_tuning"]

logger = logging.getLogger(__name__)

AGGREGATES = ("mean", "worst")
"""How the worlds' values make a candidate's objective."""

_PARAMETER_KEYS = {"low", "high", "log", "int", "choices", "scale"}
"""The keys of a tuned parameter's table."""

_Choice = Annotated[
    str | bool | Annotated[float, Field(allow_inf_nan=False)],
    Field(union_mode="left_to_right"),
]


class Parameter(Record):
    """One tuned key: a range (optionally logarithmic, or of integers) or a list of choices.

    The range is drawn like a study's uniform or log-uniform axis (:meth:`as_axis`), and
    follows its rules: low < high, and 0 < low for ``log``.

    Attributes:
        path: dotted key path into the scenario.
        low, high: the range.
        log: sample log x uniformly (0 < low).
        integer: integers only (``int`` in a tuning file).
        choices: the values to choose from (numbers, strings or booleans) instead of a range.
        scale: the value multiplies the scenario's own (a number or each entry of a list).
    """

    path: KeyPath
    low: Annotated[float, number("", "a finite number")] | None = None
    high: Annotated[float, number("", "a finite number")] | None = None
    log: Annotated[bool, FLAG] = False
    integer: Annotated[bool, FLAG] = Field(False, validation_alias=AliasChoices("integer", "int"))
    choices: (
        Annotated[
            tuple[_Choice, ...],
            Field(strict=False, min_length=1),
            Expect("a non-empty list of numbers, strings or booleans"),
        ]
        | None
    ) = None
    scale: Annotated[bool, FLAG] = False

    @model_validator(mode="after")
    def _range_or_choices(self) -> Parameter:
        if self.choices is not None:
            if self.low is not None or self.high is not None:
                raise Refused("a parameter has either choices or low and high")
        elif self.low is None or self.high is None:
            raise Refused("a parameter needs low and high (or choices)")
        else:
            self.as_axis()  # the distribution's rules
        return self

    @classmethod
    def refusal(cls, fault: Fault, data: Mapping[str, Any]) -> Exception:
        """An :class:`AxisError` naming the parameter's path."""
        if fault.kind == "unknown":
            fault = fault._replace(expected=", ".join(sorted(_PARAMETER_KEYS)))
        return study_error(fault, "", str(data.get("path")))

    @property
    def column(self) -> str:
        """The parameter's name in Optuna and in the results table."""
        return f"{self.path}:scale" if self.scale else self.path

    def suggest(self, trial: Any) -> Any:
        """The candidate's value, from an Optuna trial."""
        if self.choices is not None:
            return trial.suggest_categorical(self.column, list(self.choices))
        if self.integer:
            return trial.suggest_int(self.column, int(self.low), int(self.high), log=self.log)  # type: ignore[arg-type]
        return trial.suggest_float(self.column, self.low, self.high, log=self.log)

    def representatives(self) -> tuple[Any, ...]:
        """Values that validation builds the scenario with."""
        if self.choices is not None:
            return self.choices
        if self.integer:
            return (int(self.low), int(self.high))  # type: ignore[arg-type]
        return (self.low, self.high)

    def as_axis(self) -> Axis:
        """The parameter as a study axis (for the results' summary)."""
        if self.choices is not None:
            return Axis(path=self.path, values=self.choices, scale=self.scale)
        make = log_uniform if self.log else uniform
        distribution = make(self.low, self.high)  # type: ignore[arg-type]
        return Axis(path=self.path, distribution=distribution, scale=self.scale)


class Tuning(Record):
    """A tuning: the worlds (a study), the search space, the objective, the budget.

    Attributes:
        worlds: the study whose trials are the worlds each candidate runs in.
        parameters: the search space.
        objective: metric → weight (:data:`~hybridctl.studies.metrics.METRICS`).
        aggregate: ``"mean"`` or ``"worst"`` of the worlds' values.
        trials: candidates in all (over every resumed run).
        seed: TPE's seed.
        penalty: a world's value when its trial did not finish ``ok`` or a metric is NaN.
        parallel: candidates in flight at once (None: one per worker).
    """

    worlds: Study
    parameters: Annotated[tuple[Parameter, ...], Field(strict=False, min_length=1)]
    objective: Annotated[
        dict[str, Annotated[float, number("-", ge=0.0)]],
        Field(strict=False, min_length=1),
        Expect(f"a table of metric weights ≥ 0; metrics: {', '.join(METRICS)}"),
    ] = Field(default_factory=dict)
    aggregate: Literal["mean", "worst"] = "mean"
    trials: Annotated[int, integer("-", ge=1)] = 20
    seed: Annotated[int, integer("-", ge=0)] = 0
    penalty: Annotated[float, number("-")] = 1e3
    parallel: Annotated[int, integer("-", ge=1)] | None = None

    KEYS: ClassVar[tuple[str, ...]] = (
        "aggregate", "objective", "parallel", "parameters", "penalty", "seed", "trials",
    )  # fmt: skip
    """The keys of a tuning file's ``[tune]`` table."""

    @model_validator(mode="after")
    def _consistent(self) -> Tuning:
        paths = [p.path for p in self.parameters]
        for path in paths:
            if paths.count(path) > 1:
                raise AxisError(path, "is tuned twice")
            if path in self.worlds.fixed or any(a.path == path for a in self.worlds.axes):
                raise AxisError(path, "is both tuned and set by [study] (an axis or [study.set])")
        for metric in self.objective:
            if metric not in METRICS:
                raise Refused(
                    f"[tune.objective] {metric!r} is not a metric; metrics: {', '.join(METRICS)}"
                )
        if not any(self.objective.values()):
            raise Refused("[tune.objective] needs a weight > 0")
        return self

    @classmethod
    def refusal(cls, fault: Fault, data: Mapping[str, Any]) -> Exception:
        """A :class:`StudyError` (an :class:`AxisError` for a parameter) naming the key."""
        if fault.kind == "unknown":
            fault = fault._replace(expected=", ".join(cls.KEYS))
        where = {"objective": "[tune.objective]", "parameters": "[tune.parameters]"}
        section = where.get(str(fault.keys[0]), "[tune]") if fault.keys else "[tune]"
        if section != "[tune]":
            fault = fault._replace(keys=fault.keys[1:])
        return study_error(fault, section)

    @property
    def name(self) -> str:
        """The tuning's name (its Optuna study's)."""
        return self.worlds.name

    def summary_study(self) -> Study:
        """The worlds' study with the parameters as axes (what ``study.json`` describes)."""
        return Study(
            name=self.worlds.name,
            scenario=self.worlds.scenario,
            axes=(*self.worlds.axes, *(p.as_axis() for p in self.parameters)),
            samples=self.worlds.samples,
            repeats=self.worlds.repeats,
            seed=self.worlds.seed,
            fixed=self.worlds.fixed,
            t_from=self.worlds.t_from,
            claims=False,
            description=self.worlds.description,
            source=self.worlds.source,
        )

    def world_value(self, row: Mapping[str, Any]) -> float:
        """Σ weight · metric of one world's row (the penalty when it failed)."""
        if row.get("status") != "ok":
            return self.penalty
        total = 0.0
        for metric, weight in self.objective.items():
            value = float(row.get(metric, float("nan")))
            if not math.isfinite(value):
                return self.penalty
            total += weight * value
        return total

    def value(self, rows: Sequence[Mapping[str, Any]]) -> float:
        """The candidate's objective: mean or worst of its worlds' values."""
        values = [self.world_value(row) for row in rows]
        return max(values) if self.aggregate == "worst" else sum(values) / len(values)


def _parameter(path: str, entry: Any) -> Parameter:
    if not isinstance(entry, Mapping):
        raise AxisError(
            path,
            f"a tuned parameter is a table (low, high, log, int, choices, scale); got {entry!r}",
        )
    if "integer" in entry or "path" in entry:  # fields a file writes otherwise, or not at all
        unknown = sorted({"integer", "path"} & set(entry))
        allowed = ", ".join(sorted(_PARAMETER_KEYS))
        raise AxisError(path, f"unknown key {', '.join(unknown)}; allowed: {allowed}")
    return Parameter(path=path, **entry)


def _flatten_parameters(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping) and not (_PARAMETER_KEYS & set(value)):
            flat.update(_flatten_parameters(value, path))
        else:
            flat[path] = value
    return flat


def load_tuning(name_or_path: str | Path) -> Tuning:
    """Read a tuning file (a study file with a ``[tune]`` table), or a shipped one by name."""
    mapping, path = read_study_file(name_or_path)
    unknown = set(mapping) - {"study", "tune"}
    if unknown:
        raise StudyError(
            f"unknown table {', '.join(sorted(unknown))} in '{path}'; allowed: study, tune"
        )
    table = mapping.get("tune")
    if not isinstance(table, Mapping):
        raise StudyError(
            f"'{path}' has no [tune] table: it is a study (run it with `hybridctl study`)"
        )
    data = dict(table)
    parameters = data.pop("parameters", {})
    if "worlds" in data:  # the field that the [study] table makes
        raise StudyError(f"unknown key worlds in [tune]; allowed: {', '.join(Tuning.KEYS)}")
    if not isinstance(parameters, Mapping):
        raise StudyError(f"[tune.parameters] must be a table; got {parameters!r}")
    return Tuning(
        worlds=study_from_mapping(mapping, path),
        parameters=tuple(_parameter(p, e) for p, e in _flatten_parameters(parameters).items()),
        **data,
    )


def validate_tuning(tuning: Tuning) -> tuple[BaseScenario, float, list[TrialSpec]]:
    """Check the worlds (:func:`~hybridctl.studies.spec.validate`) and every parameter's key
    and range against the scenario; the base scenario, t_from and the worlds."""
    base, t_from = validate(tuning.worlds)
    fixed = tuning.worlds.fixed_assignments()
    for parameter in tuning.parameters:
        for value in parameter.representatives():
            base.check(parameter.path, value, parameter.scale)
            try:
                base.build(
                    (*fixed, Assignment(parameter.path, value, parameter.scale)),
                    t_end=None if parameter.path == "simulation.t_end" else CHECK_T_END,
                )
            except AxisError:
                raise
            except Exception as error:  # any failure to build names the parameter
                raise AxisError.not_built(parameter.path, value, error) from None
    return base, t_from, expand(tuning.worlds, base)


class TuningOutcome(NamedTuple):
    """What :func:`run_tuning` did and found."""

    out: Path
    """The output folder."""
    storage: str
    """The Optuna storage URL."""
    complete: int
    """Candidates told (over every run)."""
    ran: int
    """Candidates evaluated in this run."""
    best_trial: int
    """Number of the best candidate."""
    best_value: float
    """Its objective."""
    best_params: dict[str, Any]
    """Its parameters (by column)."""
    best_params_path: Path
    """``best-params.toml``."""
    best_scenario: Path | None
    """``best.toml``, the tuned scenario (None for a scenario built in Python)."""


@dataclass
class _TuningRun:
    """One run of a tuning: its candidates asked, evaluated on the worlds, told."""

    tuning: Tuning
    optuna_study: Any
    base: BaseScenario
    t_from: float
    worlds: list[TrialSpec]
    store: ResultStore

    def first_world(self) -> Scenario:
        """The base scenario in the first world, the tuned keys at the scenario's own values:
        a candidate's types, for :func:`~hybridctl.studies.runner.connected`'s warm-up."""
        fixed = self.tuning.worlds.fixed_assignments()
        return self.base.build((*fixed, *self.worlds[0].assignments))

    def tasks(self, number: int, values: dict[str, Any]) -> list[TrialTask]:
        """Candidate ``number``'s trials: its values in each world."""
        tuning = self.tuning
        fixed = tuning.worlds.fixed_assignments()
        assignments = tuple(
            Assignment(p.path, values[p.column], p.scale) for p in tuning.parameters
        )
        tasks = []
        for world in self.worlds:
            params = {**{p.column: values[p.column] for p in tuning.parameters}, **world.params}
            text = json.dumps(
                [number, self.base.identity(), plain(params), world.trial_id], sort_keys=True
            )
            spec = TrialSpec(
                hashlib.sha256(text.encode()).hexdigest()[:16],
                world.position,
                world.sample,
                world.repeat,
                world.seed,
                params,
                (*assignments, *world.assignments),
            )
            tasks.append(TrialTask(tuning.name, self.base, fixed, spec, self.t_from, False, False))
        return tasks

    def values_of(self, trial: Any) -> dict[str, Any] | None:
        """A stored candidate's values by column; None when it lacks one (it was stopped
        while they were being suggested, or it is another tuning's)."""
        if not all(p.column in trial.params for p in self.tuning.parameters):
            return None
        return {p.column: plain(trial.params[p.column]) for p in self.tuning.parameters}

    def reconcile(self) -> list[_Repair]:
        """Make the storage and the results table agree again after a run that was stopped
        (killed at any point), before anything else is evaluated; the candidates to repair.

        * A candidate told (COMPLETE) keeps its rows; the worlds it has no row of are returned
          to be run again (the candidate keeps the value it was told with).
        * A candidate RUNNING whose rows are all written (stopped between its rows and its
          tell) is told, with the value of those rows.
        * Any other candidate RUNNING fails, and its values are enqueued to be evaluated
          again, once (the new candidate carries the user attribute ``rerun_of``).
        * The rows of every other candidate (failed, or unknown to the storage) are removed.

        Each step may be interrupted as well: the next run finds what is left to do.
        """
        import optuna

        state = optuna.trial.TrialState
        table = self.store.table()
        rows = {row["trial_id"]: row for row in table.to_dict("records")} if len(table) else {}
        trials = self.optuna_study.get_trials(deepcopy=False)
        enqueued = {t.user_attrs.get("rerun_of") for t in trials}
        keep: set[str] = set()
        repairs = []
        for trial in trials:
            if trial.state not in (state.COMPLETE, state.RUNNING):
                continue
            values = self.values_of(trial)
            tasks = [] if values is None else self.tasks(trial.number, values)
            ids = [task.trial.trial_id for task in tasks]
            if trial.state == state.COMPLETE:
                keep.update(ids)
                missing = [task for task in tasks if task.trial.trial_id not in rows]
                if values is None:
                    logger.warning(
                        "candidate #%d is not one of this tuning's (its parameters are %s)",
                        trial.number,
                        ", ".join(sorted(trial.params)),
                    )
                elif missing:
                    logger.warning(
                        "candidate #%d was told without %d of its %d rows: they are run again",
                        trial.number,
                        len(missing),
                        len(tasks),
                    )
                    repairs.append(_Repair(trial.number, float(trial.value), missing))
                continue
            if ids and all(trial_id in rows for trial_id in ids):
                self.optuna_study.tell(trial.number, self.tuning.value([rows[i] for i in ids]))
                keep.update(ids)
                logger.info(
                    "candidate #%d was stopped once its rows were written: told", trial.number
                )
                continue
            if values is not None and trial.number not in enqueued:
                self.optuna_study.enqueue_trial(values, user_attrs={"rerun_of": trial.number})
            self.optuna_study.tell(trial.number, state=state.FAIL)
            logger.info("candidate #%d was interrupted: evaluated again", trial.number)
        stale = set(rows) - keep
        if stale:
            logger.warning(
                "%d rows of candidates that were not told were removed from %s",
                self.store.discard(stale),
                self.store.out,
            )
        return repairs

    def evaluate(
        self,
        client: Client,
        done: int,
        target: int,
        progress: bool | None,
        retries: int,
        repairs: list[_Repair],
    ) -> int:
        """Run the ``repairs``' worlds, then ask, evaluate and tell candidates until ``target``
        are told; the number told now.

        Up to ``tuning.parallel`` candidates (one per worker by default) are in flight. When
        all of a candidate's worlds are back, its rows are written (one part), and then it is
        told: a candidate told is one whose rows are in the table (a process stopped in
        between leaves a RUNNING candidate with its rows, which :meth:`reconcile` tells)."""
        from distributed import as_completed

        from hybridctl.studies.runner import collect, worker_count

        tuning, optuna_study = self.tuning, self.optuna_study
        parallel = tuning.parallel or worker_count(client)
        token = uuid.uuid4().hex[:8]
        in_flight: dict[int, _InFlight] = {}
        owner: dict[Any, tuple[int, TrialTask]] = {}
        completed = as_completed()
        show = sys.stderr.isatty() if progress is None else progress
        bar = tqdm(total=target, initial=done, unit="candidate", desc=tuning.name, disable=not show)
        ran = 0

        def submit(number: int, tasks: list[TrialTask], entry: _InFlight) -> None:
            in_flight[number] = entry
            for task in tasks:
                future = client.submit(
                    run_trial,
                    task,
                    key=f"tune-{number}-{task.trial.trial_id}-{token}",
                    retries=retries,
                    pure=False,
                )
                owner[future] = (number, task)
                completed.add(future)

        def asked() -> int:
            return sum(entry.trial is not None for entry in in_flight.values())

        def launch() -> None:
            while done + asked() < target and asked() < parallel:
                trial = optuna_study.ask()
                values = {p.column: plain(p.suggest(trial)) for p in tuning.parameters}
                tasks = self.tasks(trial.number, values)
                submit(trial.number, tasks, _InFlight(len(tasks), trial=trial))

        try:
            for repair in repairs:
                submit(
                    repair.number, repair.tasks, _InFlight(len(repair.tasks), value=repair.value)
                )
            launch()
            for future in completed:
                number, task = owner.pop(future)
                entry = in_flight[number]
                entry.rows.append(collect(future, task, self.store))
                if len(entry.rows) < entry.expected:
                    continue
                del in_flight[number]
                rows = entry.rows
                if entry.trial is None:  # a repair: the candidate was told already
                    self.store.append(
                        [{**r, "tune_trial": number, "objective": entry.value} for r in rows]
                    )
                    continue
                value = tuning.value(rows)
                entry.trial.set_user_attr("worlds_failed", sum(r["status"] != "ok" for r in rows))
                self.store.append([{**r, "tune_trial": number, "objective": value} for r in rows])
                optuna_study.tell(entry.trial, value)
                done += 1
                ran += 1
                bar.update(1)
                bar.set_postfix(best=f"{optuna_study.best_value:.4g}", refresh=False)
                launch()
        finally:
            bar.close()
            if owner:
                client.cancel(list(owner))
        return ran


class _Repair(NamedTuple):
    """A candidate told without some of its rows (told by an earlier version, which wrote its
    rows after telling it, or whose rows were removed from the folder)."""

    number: int
    """The candidate's number."""
    value: float
    """The objective it was told with."""
    tasks: list[TrialTask]
    """Its worlds that have no row."""


@dataclass
class _InFlight:
    """A candidate being evaluated: the rows back so far of its ``expected`` worlds."""

    expected: int
    trial: Any = None
    """Its Optuna trial (None for a repair, which is not told)."""
    value: float | None = None
    """A repair's objective."""
    rows: list[dict[str, Any]] = field(default_factory=list)


def run_tuning(
    tuning: Tuning,
    out: str | Path | None = None,
    *,
    trials: int | None = None,
    storage: str | None = None,
    execution: Execution | None = None,
    progress: bool | None = None,
) -> TuningOutcome:
    """Run (or continue) a tuning until ``trials`` candidates (``tuning.trials`` by default)
    have been told, evaluating its candidates in parallel on Dask (ask/tell with futures).

    Args:
        tuning: the tuning.
        out: output folder (``studies/<name>`` by default).
        trials: candidates in all (over every run of this tuning).
        storage: Optuna storage URL (``sqlite:///OUT/tune.db`` by default).
        execution: the Dask cluster and the retries
            (:class:`~hybridctl.studies.runner.Execution`); a LocalCluster of one worker per
            core when None.
        progress: a progress bar; by default when stderr is a terminal.

    Raises:
        AxisError, StudyError: the tuning is invalid (before anything runs), or the scheduler
            cannot be reached.
    """
    import optuna

    from hybridctl.studies.runner import Execution, connected

    execution = Execution() if execution is None else execution
    target = tuning.trials if trials is None else _integer(trials, "the number of trials", 1)
    base, t_from, worlds = validate_tuning(tuning)
    store = ResultStore(Path("studies") / tuning.name if out is None else out)
    store.open(tuning.summary_study(), base, resume=True, t_from=t_from)
    url = storage or f"sqlite:///{(store.out / 'tune.db').resolve()}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        existing = optuna.load_study(study_name=tuning.name, storage=url)
        count = len(existing.trials)
    except KeyError:
        count = 0
    except Exception as error:  # SQLAlchemy's errors for a bad URL or an unreadable file
        raise StudyError(
            f"cannot open the Optuna storage {url}: {' '.join(str(error).split())}"
        ) from None
    sampler = optuna.samplers.TPESampler(seed=tuning.seed + count, constant_liar=True)
    optuna_study = optuna.create_study(
        study_name=tuning.name,
        storage=url,
        load_if_exists=True,
        direction="minimize",
        sampler=sampler,
    )
    complete = (optuna.trial.TrialState.COMPLETE,)

    def told() -> int:
        return len(optuna_study.get_trials(deepcopy=False, states=complete))

    run = _TuningRun(tuning, optuna_study, base, t_from, worlds, store)
    repairs = run.reconcile()
    ran = 0
    done = told()
    if done < target or repairs:
        with connected(execution, run.first_world) as active:
            ran = run.evaluate(active, done, target, progress, execution.retries, repairs)
    store.consolidate()
    return _write_best(tuning, optuna_study, base, store, url, told(), ran)


def _with_controller(spec: dict[str, Any], name: str) -> dict[str, Any]:
    """The description with the law ``name``: its gains kept if they are that law's (as
    ``build_scenario(controller=...)`` does), else that law's defaults."""
    from hybridctl.scenarios import build_scenario

    kept = {**spec, "controller": {**(spec.get("controller") or {}), "name": name}}
    try:
        build_scenario(kept)
    except Exception:  # the gains belong to another law
        return {**spec, "controller": {"name": name}}
    return kept


def _write_toml(path: Path, table: dict[str, Any], header: str) -> None:
    """``table`` as TOML at ``path``, written whole or not at all."""
    try:
        text = toml_text(table, header)
    except UnwritableToml as error:
        raise StudyError(f"{path.name}: {error}") from None
    with replacing(path) as temporary:
        temporary.write_text(text, encoding="utf-8")


def _write_best(
    tuning: Tuning,
    optuna_study: Any,
    base: BaseScenario,
    store: ResultStore,
    url: str,
    complete: int,
    ran: int,
) -> TuningOutcome:
    try:
        best = optuna_study.best_trial
    except ValueError:
        raise StudyError(f"the tuning '{tuning.name}' has no finished candidate yet") from None
    params = {p.column: plain(best.params[p.column]) for p in tuning.parameters}
    weights = " + ".join(f"{w:g}·{m}" for m, w in tuning.objective.items())
    header = (
        f"Tuned by hybridctl tune ({tuning.name}): candidate #{best.number} of {complete}, "
        f"objective {best.value:.6g}\n"
        f"= {tuning.aggregate} over {len(expand(tuning.worlds, base))} worlds of {weights}\n"
        f"Tuning's fixed settings (not applied here): {json.dumps(tuning.worlds.fixed)}\n"
        f"Written {time.strftime('%Y-%m-%d %H:%M:%S')}"
    )
    summary = {
        "scenario": tuning.worlds.scenario,
        "trial": best.number,
        "objective": float(best.value),
        "parameters": params,
    }
    best_params = store.out / "best-params.toml"
    _write_toml(best_params, {"best": summary}, header)
    scenario_path = None
    if base.described:
        assignments = [Assignment(p.path, params[p.column], p.scale) for p in tuning.parameters]
        spec = base.description(assignments)
        for assignment in assignments:
            if assignment.path == "controller.name":
                spec = _with_controller(spec, base.resolved(assignment))
        spec["name"] = f"{spec.get('name', tuning.name)}-tuned"
        spec["description"] = (
            f"{spec.get('description', '')} (gains tuned by {tuning.name})".strip()
        )
        scenario_path = store.out / "best.toml"
        _write_toml(scenario_path, spec, header)
    return TuningOutcome(
        store.out,
        url,
        complete,
        ran,
        best.number,
        float(best.value),
        params,
        best_params,
        scenario_path,
    )
