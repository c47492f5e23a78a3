"""What a run leaves behind: result files, ``metrics.json``, figures, the HTML replay, a summary.

The output folder is held by one run at a time (:class:`OutputFolder`):

* it is checked before the simulation starts (:func:`check_output_folder`): an existing file, a
  path under a file or a folder that cannot be written raises :class:`OutputError`;
* it is locked (``filelock``'s ``flock`` on ``.hybridctl.lock``) until the run ends: a second
  run into the same folder refuses and names the first one's pid (from the claim file, below).
  The lock goes with the process that holds it, so the lock of a killed run never blocks a new
  one, and forked workers do not hold it (filelock closes their copies); the file is removed
  as the run lets go;
* the previous run's outputs stay untouched until the simulation has succeeded; then an
  ``INCOMPLETE`` marker is written, the previous outputs (:data:`OUTPUT_FILES`) are removed,
  and the new ones are written, each to a temporary name renamed into place
  (:func:`hybridctl.results.atomic_files.replacing`). The marker is removed once the last one is in
  place: a folder that keeps it holds the partial outputs of an interrupted run;
* the run has an identity, its run id, made as it claims the folder (the claim file
  ``.hybridctl.claim`` names it while the run holds the folder) and kept in ``metadata.json``
  as ``run_id``. Every output carries it (:func:`hybridctl.results.atomic_files.stamp_identity`),
  and each is renamed into place only while the claim still names the run: a process that outlived
  its run (a worker of a run killed outright, although workers die with their run) is refused,
  with an :class:`OutputError`, instead of writing into the folder of the next run. When the run
  completes, an output of another identity found in the folder is removed; loading a folder
  (:meth:`SimulationResult.load`, ``hybridctl replay``) refuses one (:func:`check_identities`).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import multiprocessing
import os
import queue
import shutil
import signal
import sys
import tempfile
import textwrap
import threading
import time
from collections.abc import Callable, Iterator
from datetime import datetime, timezone
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, NamedTuple

import filelock
import numpy as np

from constraints.linalg import assign
from hybridctl.children import die_with_parent
from hybridctl.exceptions import OutputError
from hybridctl.results import report
from hybridctl.results.advice import after_run
from hybridctl.results.atomic_files import (
    RUN_ID_FIELD,
    TEMPORARY_PATTERN,
    new_run_id,
    read_identity,
    replacing,
    writing_for,
)
from hybridctl.results.result import SimulationResult
from hybridctl.scenarios.base import Claim, Scenario

if TYPE_CHECKING:
    from hybridctl.world.spec import World

__all__ = [
    "CLAIM_FILE",
    "INCOMPLETE_MARKER",
    "LOCK_FILE",
    "OUTPUT_FILES",
    "FigureDrawers",
    "OutputFolder",
    "RunInterrupted",
    "RunOutcome",
    "check_identities",
    "check_interrupt",
    "check_output_file",
    "check_output_folder",
    "foreign_outputs",
    "interrupt_guard",
    "interrupt_pending",
    "replay_until_interrupted",
    "run_scenario",
    "saved_run_writer",
    "show_live",
    "summary",
    "write_figures",
    "write_outputs",
]

logger = logging.getLogger(__name__)

OUTPUT_FILES = (
    "result.npz",
    "metadata.json",
    "metrics.json",
    *report.FIGURE_FILES,
    "replay.html",
    "plant.urdf",
    "plant.xml",
)
"""Names (glob patterns) of the files a run writes; a new run removes those of the previous one."""

LOCK_FILE = ".hybridctl.lock"
"""Lock file of an output folder (its content: the pid of the run holding it)."""

CLAIM_FILE = ".hybridctl.claim"
"""Claim of an output folder, written once its lock is taken: the run id and pid of the run
holding the folder (``<run id> <pid>``), checked before each output is renamed into place."""

INCOMPLETE_MARKER = "INCOMPLETE"
"""File present while a run replaces the outputs in its folder, and after it if interrupted."""


_OUTPUT_TIMEOUT = 600.0
"""Longest wait for a figure or replay worker [s] (a UR5 replay takes a few seconds)."""

_PARENT_POLL_PERIOD = 0.5
"""Period [s] at which a worker checks its parent is alive, and the parent its workers."""

_WORKER_NICENESS = 10
"""How much lower the workers' scheduling priority is than the run's: their imports and warm-up
take the cores the simulation leaves, not the simulation's."""

DRAWERS = 2
"""How many processes draw a run's figures: one per core, beside the replay's worker too (the
second is forked warm from the first and costs nothing until it draws). After its last step
a run checks its claims while its workers write, and what they all do then is bound by the
two cores (``hybridctl paper``: 0.4–0.5 s of claims beside 0.45 s of replay and 0.7 s of
figures, ``benchmarks/profile_command.py``)."""
_WORKER_END_TIMEOUT = 5.0
"""How long a worker is given to end before it is killed [s]."""


class RunOutcome(NamedTuple):
    """A finished run."""

    result: SimulationResult
    claims: list[Claim]
    files: list[Path]
    seconds: float
    """Wall time of the whole run, outputs included [s]."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_scenario`, raised once its worker processes have ended.

    ``str(error)`` is the line to show, e.g. ``interrupted at t = 1.2 s; nothing written to
    runs/paper``.

    Attributes:
        folder: the output folder.
        written: the outputs of this run in place when it was interrupted; empty when nothing
            was written (the folder then holds what it held before the run).
        time: simulated time reached [s], or None when the simulation did not say.
    """

    def __init__(self, folder: Path, written: list[Path], time: float | None) -> None:
        self.folder = folder
        self.written = written
        self.time = time
        when = "interrupted" if time is None else f"interrupted at t = {time:g} s"
        if not written:
            message = f"{when}; nothing written to {folder}"
        else:
            names = ", ".join(path.name for path in written)
            message = (
                f"{when}; written to {folder}: {names} only (the folder keeps its "
                f"{INCOMPLETE_MARKER} marker)"
            )
        super().__init__(message)


# ------------------------------------------------------------------------------ the folder
def _not_writable(folder: Path) -> str | None:
    """Why no file can be created in ``folder``, or None: a file is created and removed (root
    writes through permission bits, so they are not read)."""
    try:
        descriptor, name = tempfile.mkstemp(prefix=".hybridctl-probe-", dir=folder)
    except OSError as error:
        return error.strerror or str(error)
    os.close(descriptor)
    os.unlink(name)
    return None


def check_output_folder(path: str | Path) -> Path:
    """Check, creating nothing, that a run can write into the folder ``path``.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OutputError: ``path`` is an existing file, or is under a file, or the folder (or the
            nearest existing folder above it, in which it would be created) cannot be written.
    """
    path = Path(path)
    try:
        existing = path
        while not existing.exists() and existing != existing.parent:
            existing = existing.parent
        is_folder = existing.is_dir()
    except OSError as error:  # a folder on the way that cannot be searched
        raise OutputError(f"cannot reach the output folder {path}: {error}") from None
    if not is_folder:
        if existing == path:
            raise OutputError(f"the output folder {path} is an existing file, not a folder")
        raise OutputError(
            f"the output folder {path} cannot be created: {existing} is a file, not a folder"
        )
    reason = _not_writable(existing)
    if reason is not None:
        if existing == path:
            raise OutputError(f"cannot write in the output folder {path} ({reason})")
        raise OutputError(
            f"cannot create the output folder {path}: {existing} is not writable ({reason})"
        )
    return path


def check_output_file(path: str | Path) -> Path:
    """Check, creating nothing, that a command can write the file ``path`` (``replay
    --output``): it must be a regular file or not exist yet, in an existing folder that can be
    written. The file is then written beside itself and renamed onto ``path``, so a device, a
    folder or a link to one would be replaced: they are refused.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OutputError: ``path`` exists and is not a regular file (a folder, a device, a pipe, a
            link), or its folder does not exist or cannot be written.
    """
    path = Path(path)
    try:
        exists = path.is_symlink() or path.exists()
        regular = path.is_file() and not path.is_symlink()
        folder_exists = path.parent.is_dir()
    except OSError as error:
        raise OutputError(f"cannot reach the output file {path}: {error}") from None
    if exists and not regular:
        kind = "a link" if path.is_symlink() else "a folder" if path.is_dir() else "a special file"
        raise OutputError(
            f"the output {path} is {kind}, not a file: name a file to write (e.g. replay.html)"
        )
    if not folder_exists:
        raise OutputError(
            f"the output file's folder {path.parent} does not exist: create it first (a command "
            "creates no folder for a file it is asked to write)"
        )
    reason = _not_writable(path.parent)
    if reason is not None:
        raise OutputError(f"cannot write in {path.parent} ({reason})")
    return path


class _Holder(NamedTuple):
    """The run a folder's claim file names."""

    run_id: str
    pid: str


def _read_claim(folder: Path) -> _Holder | None:
    """The run the claim file of ``folder`` names, or None when there is no claim file."""
    try:
        words = (folder / CLAIM_FILE).read_text(encoding="ascii", errors="replace").split()
    except FileNotFoundError:
        return None
    except OSError as error:
        return _Holder(f"unknown (the claim cannot be read: {error.strerror or error})", "unknown")
    return _Holder(words[0] if words else "unknown", words[1] if len(words) > 1 else "unknown")


def claim_refusal(folder: Path, run_id: str) -> str | None:
    """Why ``folder`` no longer belongs to the run ``run_id``, or None while its claim names it
    (the ``refusal`` of :func:`~hybridctl.results.atomic_files.writing_for` for a run's folder)."""
    holder = _read_claim(folder)
    if holder is None:
        return f"no run holds {folder} any more (its {CLAIM_FILE} is gone)"
    if holder.run_id != run_id:
        return f"{folder} is held by run {holder.run_id} (pid {holder.pid}) now"
    return None


class OutputFolder:
    """The folder a run writes into, held by that run from before it simulates to its end.

    >>> with OutputFolder("runs/paper") as folder:    # doctest: +SKIP
    ...     result = scenario.run()                    # checked and locked meanwhile
    ...     folder.begin()                             # marker; previous outputs removed
    ...     result.save(folder.path)
    ...     folder.complete()                          # marker removed

    Entering checks the folder (:func:`check_output_folder`), creates it, locks it and claims
    it for a new run id (:attr:`run_id`, named by the claim file): from then on every file
    written into it through :func:`hybridctl.results.atomic_files.replacing`, by this process or one
    it forks, carries that id and is renamed into place only while the claim names it. Leaving
    removes temporary files, the claim and the lock file, and the folders it created if nothing
    was written into them.

    Raises:
        OutputError: on entering, the folder cannot be written, or another run holds it (the
            message names the folder and that run's pid).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        """The folder."""
        self._lock_file: filelock.FileLock | None = None
        self._owner_pid = os.getpid()
        self._created: list[Path] = []
        self._begun = False
        self._run_id: str | None = None
        self._writing: contextlib.ExitStack | None = None

    @property
    def run_id(self) -> str:
        """The identity of the run holding the folder (32 hexadecimal digits), made as it was
        claimed.

        Raises:
            OutputError: the folder is not held (:meth:`acquire` first).
        """
        if self._run_id is None:
            raise OutputError(f"the output folder {self.path} is not held: acquire it first")
        return self._run_id

    # ------------------------------------------------------------------------------ holding
    def acquire(self) -> None:
        """Check, create and lock the folder (see the class docstring)."""
        check_output_folder(self.path)
        missing = []
        folder = self.path
        while not folder.exists() and folder != folder.parent:
            missing.append(folder)
            folder = folder.parent
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise OutputError(
                f"cannot create the output folder {self.path}: {error.strerror or error}"
            ) from None
        self._created = missing
        try:
            self._lock()
        except BaseException:
            self._remove_created()
            raise
        try:
            self._claim()
        except BaseException:
            self.release()  # the folder is held: what it holds of a dead run may go
            raise

    def _lock(self) -> None:
        lock = filelock.FileLock(self.path / LOCK_FILE, blocking=False)
        try:
            lock.acquire()
        except filelock.Timeout:
            holder = _read_claim(self.path)
            pid = "not yet recorded" if holder is None else holder.pid
            raise OutputError(
                f"the output folder {self.path} is in use by another run (pid {pid}); wait for "
                "it to end, or choose another folder"
            ) from None
        except OSError as error:
            raise OutputError(f"cannot lock the output folder {self.path}: {error}") from None
        self._lock_file = lock

    def _claim(self) -> None:
        """Name a new run in the claim file (the lock is held), and write for it from now on."""
        run_id = new_run_id()
        try:
            with replacing(self.path / CLAIM_FILE) as temporary:
                temporary.write_text(f"{run_id} {os.getpid()}\n", encoding="ascii")
        except OSError as error:
            raise OutputError(
                f"cannot claim the output folder {self.path}: {error.strerror or error}"
            ) from None
        self._run_id = run_id
        self._writing = contextlib.ExitStack()
        self._writing.enter_context(writing_for(self.path, run_id, self._refusal))

    def _refusal(self) -> str | None:
        """Why the folder no longer belongs to this run, or None while its claim names it."""
        return claim_refusal(self.path, self.run_id)

    def begin(self) -> None:
        """Mark the folder incomplete, then remove the previous run's outputs from it."""
        started = datetime.now(timezone.utc).isoformat(timespec="seconds")
        (self.path / INCOMPLETE_MARKER).write_text(
            f"The outputs of run {self._run_id} (pid {os.getpid()}, started writing {started}) "
            "are being written here.\nThis file is removed once they all are: if it stays, that "
            "run was interrupted and the outputs here are partial.\n",
            encoding="utf-8",
        )
        self._begun = True
        for pattern in (*OUTPUT_FILES, TEMPORARY_PATTERN):
            for stale in self.path.glob(pattern):
                stale.unlink(missing_ok=True)

    def complete(self) -> None:
        """Every output is in place: remove those of another run found in the folder (each with
        a warning; :func:`foreign_outputs`), then the marker."""
        for path, message in foreign_outputs(self.path, self.run_id).items():
            logger.warning("removed from the run's folder: %s", message)
            path.unlink(missing_ok=True)
        (self.path / INCOMPLETE_MARKER).unlink(missing_ok=True)

    def written(self) -> list[Path]:
        """The outputs of this run in place so far (none before :meth:`begin`)."""
        if not self._begun:
            return []
        return [path for pattern in OUTPUT_FILES for path in sorted(self.path.glob(pattern))]

    def release(self) -> None:
        """Remove temporary files, the claim and the lock file, then let go of the lock;
        idempotent."""
        if os.getpid() != self._owner_pid:
            return  # a forked copy: the lock is the parent's
        for temporary in self.path.glob(TEMPORARY_PATTERN):
            temporary.unlink(missing_ok=True)
        writing, self._writing = self._writing, None
        if writing is not None:
            writing.close()
            holder = _read_claim(self.path)
            if holder is not None and holder.run_id == self._run_id:
                (self.path / CLAIM_FILE).unlink(missing_ok=True)
        lock, self._lock_file = self._lock_file, None
        if lock is not None:
            # Removed while still held: a peer waiting on this file finds it unlinked once it
            # gets the lock and takes a new one (filelock ≥ 4 checks), so no two runs hold it.
            (self.path / LOCK_FILE).unlink(missing_ok=True)
            lock.release()
        if not self._begun:
            self._remove_created()

    def _remove_created(self) -> None:
        for folder in self._created:  # deepest first; only the empty ones
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._created = []

    def __enter__(self) -> OutputFolder:
        self.acquire()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.release()


# -------------------------------------------------------------------------- the identities
def foreign_outputs(folder: str | Path, run_id: str | None) -> dict[Path, str]:
    """The outputs (:data:`OUTPUT_FILES`) in ``folder`` that are not of the run ``run_id``, each
    with a one-line message that starts with its path and says whose it is.

    Args:
        folder: a run's output folder.
        run_id: the folder's run (``metadata.json``'s ``run_id``); None for a result saved
            outside a run (:meth:`SimulationResult.save`), whose files carry no run id.
    """
    folder = Path(folder)
    found: dict[Path, str] = {}
    for pattern in OUTPUT_FILES:
        for path in sorted(folder.glob(pattern)):
            try:
                carried = read_identity(path)
            except OutputError as error:  # its message names the file and what is wrong
                found[path] = f"{error}, so its run is unknown"
                continue
            if carried == run_id:
                continue
            if run_id is None:
                found[path] = (
                    f"{path} is of run {carried}, and the folder's metadata.json names none"
                )
            elif carried is None:
                found[path] = f"{path} carries no run id, and the folder's run is {run_id}"
            else:
                found[path] = f"{path} is of run {carried}, not of the folder's run {run_id}"
    return found


def check_identities(folder: str | Path, run_id: str | None) -> None:
    """Refuse a folder holding an output of another run than ``run_id`` (see
    :func:`foreign_outputs`).

    Raises:
        OutputError: naming the first such file and the two runs, in one line.
    """
    found = foreign_outputs(folder, run_id)
    if found:
        message = next(iter(found.values()))
        raise OutputError(
            f"{message}: it is not an output of the run saved there; remove it, or run again "
            f"into {Path(folder)}"
        )


def saved_run_writer(folder: str | Path, run_id: str | None) -> contextlib.AbstractContextManager:
    """Write into a saved run's folder as that run (``hybridctl replay DIR``): within the block
    the files written into ``folder`` carry ``run_id``
    (:func:`hybridctl.results.atomic_files.writing_for`), and each is renamed into place only while
    no other run claims the folder and its ``metadata.json`` still names ``run_id``. Nothing is
    stamped for a result saved outside a run (``run_id`` None)."""
    if run_id is None:
        return contextlib.nullcontext()
    folder = Path(folder)

    def refusal() -> str | None:
        holder = _read_claim(folder)
        if holder is not None:
            if holder.run_id == run_id:
                return None
            return f"{folder} is held by run {holder.run_id} (pid {holder.pid}) now"
        try:
            named = read_identity(folder / "metadata.json")
        except OutputError as error:
            return str(error)
        return None if named == run_id else f"{folder}/metadata.json names run {named} now"

    return writing_for(folder, run_id, refusal)


# ----------------------------------------------------------------------------- the outputs
def write_figures(scenario: Scenario, result: SimulationResult, out: Path) -> list[Path]:
    """The run's figures (:func:`hybridctl.results.report.scenario_figures`: the paper's Fig. 2 and
    3, or a task-space scenario's tool path and normal push), each via a temporary file."""
    return [_draw(figure, out) for figure in report.scenario_figures(scenario, result)]


def _write_metrics(result: SimulationResult, claims: list[Claim], out: Path) -> Path:
    path = out / "metrics.json"
    with replacing(path) as temporary:
        report.write_metrics(result, claims, temporary)
    return path


def _write_all(
    scenario: Scenario, result: SimulationResult, claims: list[Claim], out: Path, replay: bool
) -> list[Path]:
    result.save(out)
    written = [out / "result.npz", out / "metadata.json", _write_metrics(result, claims, out)]
    written += write_figures(scenario, result, out)
    if replay:
        from hybridctl.viewer import write_replay

        written.append(write_replay(result, scenario.constraint, out / "replay.html"))
    return written


def write_outputs(
    scenario: Scenario,
    result: SimulationResult,
    claims: list[Claim],
    out: Path,
    *,
    replay: bool = True,
) -> list[Path]:
    """Write result.npz, metadata.json, metrics.json, the two figures and optionally the replay.

    The folder is held as by :func:`run_scenario` (:class:`OutputFolder`): the previous run's
    outputs are replaced, and each file is written under a temporary name, then renamed. The
    result's metadata gets the folder's new ``run_id``.

    Raises:
        OutputError: the folder cannot be written, or another run holds it.
    """
    with OutputFolder(out) as folder:
        result.metadata[RUN_ID_FIELD] = folder.run_id
        folder.begin()
        written = _write_all(scenario, result, claims, folder.path, replay)
        folder.complete()
    return written


# ------------------------------------------------------------------------------ the workers
_helpers: list[int] = []
"""In a lead drawer, the helper drawers it forked (:func:`_drawer`)."""


def _end_on_sigterm(signum: int, frame: Any) -> None:
    """An output worker's end when its run ends it: at once, unwinding nothing. A worker told
    to end may be anywhere, in an import for one (a drawer imports pyplot while the run is set
    up), where unwinding runs half-built objects' finalizers that print tracebacks; what it
    leaves (a temporary file) is the parent's to remove, as it releases the folder. A lead
    drawer first ends and collects its helpers, so that none outlives it: its run waits for the
    lead only."""
    for pid in _helpers:
        with contextlib.suppress(ProcessLookupError, ChildProcessError):
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
    os._exit(128 + signum)


def _start_worker(parent: int) -> None:
    """What an output worker forked by ``parent`` (its pid) does first: it dies with its parent
    (SIGKILL of the run ends its workers too), leaves Ctrl-C to the parent (which ends it with
    SIGTERM, :func:`_end_on_sigterm`), and takes the cores the run leaves
    (:data:`_WORKER_NICENESS`)."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(_WORKER_NICENESS)
    signal.signal(signal.SIGTERM, _end_on_sigterm)


def _parent_gone(parent: int) -> bool:
    """Whether a worker's parent has gone (without ending it)."""
    return os.getppid() != parent


def _replay_worker(
    scenario: Scenario, out: Path, go: Any, results: Any, parent: int
) -> None:  # forked with the simulation, when the run's folder is held
    """A forked process that loads the replay's compiled kernels while the simulation runs,
    then waits for the saved result and writes ``replay.html`` from it.

    It writes for its parent's run (forked while the parent holds ``out``,
    :func:`hybridctl.results.atomic_files.writing_for`): the file carries the run id, and is
    not renamed into place once the folder is claimed by another run (OutputError, reported).
    """
    _start_worker(parent)
    try:
        from hybridctl.viewer import write_replay
        from hybridctl.viewer.framing import working_area
        from hybridctl.viewer.meshes import read_ahead

        # framing the start loads the compiled surface kernels the replay evaluates (about
        # 0.4 s in a fresh process), and the arm's meshes are read, while the simulation runs
        working_area(scenario.constraint, scenario.q0)
        read_ahead(scenario.constraint.robot)
        while not go.wait(timeout=_PARENT_POLL_PERIOD):
            if _parent_gone(parent):
                return  # ended, or the parent has gone without saving a result
        result = SimulationResult.load(out)
        paths = [write_replay(result, scenario.constraint, out / "replay.html")]
        results.put(("replay", [str(path) for path in paths], None))
    except Exception as error:  # reported by the parent, which raises OutputError
        results.put(("replay", None, f"{type(error).__name__}: {error}"))


class _FigureJob(NamedTuple):
    """One figure for a drawer to draw into a run's folder."""

    figure: report.Figure
    out: Path
    run_id: str


def _drawer(jobs: Any, results: Any, parent: int, helpers: int) -> None:
    """The figures' lead drawer, a forked process: it imports pyplot and draws a throw-away
    figure (fonts, mathtext, text layout: :func:`~hybridctl.results.report.warm_up_drawing`),
    then forks ``helpers`` more drawers, which inherit what it loaded instead of loading it
    beside it on the core the run leaves. Each draws the figures it takes from ``jobs``, one
    at a time, until it takes None or its parent goes (:func:`_draw_jobs`); the lead ends after
    its helpers, and says if one ended otherwise."""
    _start_worker(parent)
    try:
        report.load_pyplot()
        report.warm_up_drawing()
        unusable = None
    except Exception as error:  # said for each figure it is then given
        unusable = f"{type(error).__name__}: {error}"
    lead = os.getpid()
    for _ in range(helpers):
        pid = os.fork()
        if pid:
            _helpers.append(pid)  # removed once collected (a pid is reused once collected)
        else:
            _helpers.clear()  # a helper forks none
            try:
                die_with_parent(lead)
                _draw_jobs(jobs, results, lead, unusable, [])
                results.close()  # what it put is written to the pipe before it ends
                results.join_thread()
            except BaseException:
                os._exit(1)
            os._exit(0)
    _draw_jobs(jobs, results, parent, unusable, _helpers)
    while _helpers:
        status = os.waitpid(_helpers[0], 0)[1]
        _check_helper(_helpers.pop(0), status, results)


def _draw_jobs(
    jobs: Any, results: Any, parent: int, unusable: str | None, helpers: list[int]
) -> None:
    """A drawer's loop: each figure taken from ``jobs`` written for its job's run (stamped with
    the run id, and renamed into place only while the folder's claim names the run), its path
    or its error put on ``results``; until it takes None or ``parent`` has gone. While it waits,
    it collects the ``helpers`` it forked that have ended (:func:`_check_helper`)."""
    while True:
        try:
            job = jobs.get(timeout=_PARENT_POLL_PERIOD)
        except queue.Empty:
            if _parent_gone(parent):
                return
            for pid in list(helpers):
                ended, status = os.waitpid(pid, os.WNOHANG)
                if ended:
                    helpers.remove(pid)
                    _check_helper(pid, status, results)
            continue
        if job is None:
            return
        name = job.figure.name
        try:
            if unusable is not None:
                raise OutputError(f"matplotlib cannot draw here ({unusable})")
            refusal = functools.partial(claim_refusal, job.out, job.run_id)
            with writing_for(job.out, job.run_id, refusal):
                written = _draw(job.figure, job.out)
            results.put((name, [str(written)], None))
        except Exception as error:  # reported by the parent, which raises OutputError
            results.put((name, None, f"{type(error).__name__}: {error}"))


def _check_helper(pid: int, status: int, results: Any) -> None:
    """Say on ``results`` that the helper drawer ``pid`` ended with ``status`` (os.waitpid's)
    other than 0: a figure it held is lost, and the run stops waiting for it (OutputError)."""
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        message = f"its drawer process {pid} ended with exit code {code}"
        results.put(("figures", None, message))


def _draw(figure: report.Figure, out: Path) -> Path:
    """Draw one figure into ``out`` through a temporary file."""
    with replacing(out / figure.name) as temporary:
        figure.draw(temporary)
    return out / figure.name


class FigureDrawers:
    """Processes that draw a run's figures, forked before the run is set up.

    The first (:attr:`processes`) imports pyplot and draws a throw-away figure while the run
    builds its scenario and simulates (about 0.9 s of a warm run's set-up, on the core the run
    leaves), then forks the others, which inherit it: two drawers that each loaded pyplot
    beside the run shared that core, and were still loading when the run's figures were ready.
    Then each draws the figures the run gives it (:meth:`draw`:
    :class:`~hybridctl.results.report.Figure` records, what each shows computed by the run,
    pickled), each as soon as it is free: the figures of a run differ in cost (a learned-torque
    figure of six panels costs twice a two-panel one), so no fixed split balances the drawers.
    They end with the block, or with their parent.

    >>> with FigureDrawers.started(2) as drawers:          # doctest: +SKIP
    ...     scenario = get_scenario("ur5-plane")            # while they warm up
    ...     run_scenario(scenario, "runs/x", replay=False, drawers=drawers)

    :meth:`started` gives None where processes cannot be forked; the run then draws its
    figures itself.
    """

    def __init__(self, context: Any, count: int) -> None:
        self._jobs, self.results = context.Queue(), context.Queue()
        self.count = count
        """How many drawers draw: the lead and the helpers it forks."""
        self.processes = [
            context.Process(
                target=_drawer,
                args=(self._jobs, self.results, os.getpid(), count - 1),
                daemon=True,
                name="hybridctl-figures",
            )
        ]
        """The lead drawer, this process's child (its helpers are its own children)."""
        self.processes[0].start()

    @classmethod
    @contextlib.contextmanager
    def started(cls, count: int) -> Iterator[FigureDrawers | None]:
        """``count`` drawers for the block (None where processes cannot be forked), ended
        when it ends: at once (SIGTERM) if it raised, else once they have drawn what they were
        given."""
        if "fork" not in multiprocessing.get_all_start_methods():
            yield None
            return
        drawers = cls(multiprocessing.get_context("fork"), count)
        finished = False
        try:
            yield drawers
            finished = True
        finally:
            drawers._end(finished)

    def draw(
        self, figures: list[report.Figure], out: Path, run_id: str
    ) -> dict[str, tuple[Any, list[str]]]:
        """Hand ``figures`` to the drawers, to be written into ``out`` for the run ``run_id``
        (their paths come on :attr:`results`); each drawer by name with its process and the
        figures it may draw, for :func:`_collect`."""
        for figure in sorted(figures, key=lambda figure: -figure.panels):  # the costliest first
            self._jobs.put(_FigureJob(figure, out, run_id))
        names = [figure.name for figure in figures]
        return {process.name: (process, names) for process in self.processes}

    def _end(self, finished: bool) -> None:
        if finished:
            for _ in range(self.count):
                self._jobs.put(None)
        # The queue's thread writes what was put as the drawers read it, and ends then: a
        # process with a thread left running forks no compilation helper
        # (hybridctl.children.fork_helper). Drawers that died (or are ended) leave it blocked:
        # it is waited for a bounded time, and never at the process's exit.
        self._jobs.cancel_join_thread()
        self._jobs.close()
        _end_workers({process.name: process for process in self.processes}, finished=finished)
        feeder = getattr(self._jobs, "_thread", None)  # multiprocessing's own, where it has one
        if finished and feeder is not None:
            feeder.join(timeout=_WORKER_END_TIMEOUT)


def _collect(workers: dict[str, tuple[Any, list[str]]], results: Any) -> dict[str, list[Path]]:
    """What the workers wrote, by output (a figure's name, ``"replay"``): ``workers`` maps each
    worker's name to its process and the outputs it may write. OutputError when one failed, a
    worker ended with one of its outputs still to come, or they took too long."""
    expected = list(dict.fromkeys(name for _, names in workers.values() for name in names))
    written: dict[str, list[Path]] = {}
    deadline = time.monotonic() + _OUTPUT_TIMEOUT
    while len(written) < len(expected):
        try:
            name, paths, error = results.get(timeout=_PARENT_POLL_PERIOD)
        except queue.Empty:
            for kind, (worker, names) in workers.items():
                owed = [name for name in names if name not in written]
                if owed and worker.exitcode is not None and results.empty():
                    time.sleep(_PARENT_POLL_PERIOD)  # its last message may be on the way
                    if results.empty():
                        raise OutputError(
                            f"drawing the {', '.join(owed)} of the run failed: its worker "
                            f"process {worker.pid} ({kind}) ended with exit code "
                            f"{worker.exitcode}"
                        ) from None
            if time.monotonic() > deadline:
                late = ", ".join(name for name in expected if name not in written)
                raise OutputError(
                    f"drawing the {late} of the run took longer than {_OUTPUT_TIMEOUT:g} s"
                ) from None
            continue
        if error is not None:
            raise OutputError(f"drawing the {name} of the run failed: {error}")
        written[name] = [Path(path) for path in paths]
    return written


def _end_workers(workers: dict[str, Any], *, finished: bool) -> None:
    """Wait for the workers; end them first (SIGTERM, then SIGKILL) unless the run finished."""
    started = {kind: worker for kind, worker in workers.items() if worker.pid is not None}
    if not finished:
        for worker in started.values():
            if worker.is_alive():
                worker.terminate()
    for kind, worker in started.items():
        worker.join(timeout=_WORKER_END_TIMEOUT)
        if worker.is_alive():
            logger.warning("the %s worker %d did not end; killing it", kind, worker.pid)
            worker.kill()
            worker.join()


class _Clock:
    """The simulated time a run reached [s], as its observer last saw it or once it has ended
    (to say where a run was interrupted)."""

    def __init__(self, observer: Any) -> None:
        self.time: float | None = None
        self.observer: Callable[..., None] | None = None
        if observer is not None:

            def observe(t: float, *state: Any) -> None:
                self.time = float(t)
                observer(t, *state)

            self.observer = observe


def _interruption(error: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C behind an error: itself, or the cause of a SystemError (numba turns a
    KeyboardInterrupt raised while it loads or compiles a kernel into one)."""
    chain: list[BaseException] = []
    link: BaseException | None = error
    while link is not None and link not in chain:
        if isinstance(link, KeyboardInterrupt):
            return link
        chain.append(link)
        link = link.__cause__ or link.__context__
    return None


_pending_interrupts = 0
"""Ctrl-C received under :func:`interrupt_guard` that no code here has seen raised yet."""

_previous_sigint_handler: Any = None
_previous_unraisable_hook: Any = None


def _count_interrupt(signum: int, frame: Any) -> None:
    global _pending_interrupts
    _pending_interrupts += 1
    _previous_sigint_handler(signum, frame)  # Python's own: raises KeyboardInterrupt


def _unraisable(unraisable: Any) -> None:
    if _pending_interrupts and issubclass(unraisable.exc_type, KeyboardInterrupt):
        return  # raised again by check_interrupt()
    _previous_unraisable_hook(unraisable)


@contextlib.contextmanager
def interrupt_guard() -> Iterator[None]:
    """Notice a Ctrl-C that compiled code swallows, so that :func:`check_interrupt` raises it.

    numba swallows a KeyboardInterrupt raised while it compiles a kernel: llvmlite's ctypes
    callback reports it ("Exception ignored …", with its traceback) and the compilation, then
    the run, goes on. Inside this block SIGINT is counted before Python's handler raises
    KeyboardInterrupt, and such reports are not printed. Nested blocks share the count. Only in
    the main thread, and only where Python's handler is in place (not where SIGINT is ignored).
    """
    global _pending_interrupts, _previous_sigint_handler, _previous_unraisable_hook
    current = signal.getsignal(signal.SIGINT)
    install = (
        threading.current_thread() is threading.main_thread()
        and callable(current)
        and current is not _count_interrupt
    )
    if install:
        _pending_interrupts = 0
        _previous_sigint_handler, _previous_unraisable_hook = current, sys.unraisablehook
        signal.signal(signal.SIGINT, _count_interrupt)
        sys.unraisablehook = _unraisable
    try:
        yield
    finally:
        if install:
            signal.signal(signal.SIGINT, _previous_sigint_handler)
            sys.unraisablehook = _previous_unraisable_hook


def check_interrupt() -> None:
    """Raise KeyboardInterrupt for a Ctrl-C received under :func:`interrupt_guard` that was
    swallowed on its way (see there)."""
    if _pending_interrupts:
        raise KeyboardInterrupt


def interrupt_pending() -> bool:
    """Whether a Ctrl-C was received under :func:`interrupt_guard` and not yet handled."""
    return _pending_interrupts > 0


def _interrupt_seen() -> None:
    global _pending_interrupts
    _pending_interrupts = 0


# ----------------------------------------------------------------------------------- a run
def run_scenario(
    scenario: Scenario,
    out: str | Path | OutputFolder,
    *,
    replay: bool = True,
    progress: bool | None = None,
    observer: Any = None,
    world: World | None = None,
    log_every: int = 1,
    drawers: FigureDrawers | None = None,
) -> RunOutcome:
    """Simulate a scenario, check its claims and write every output into ``out``.

    The folder is checked and locked before the simulation starts, and its previous outputs are
    replaced only once the simulation has succeeded (see the module docstring).

    Where processes can be forked (Linux), worker processes do their slow imports while the
    run simulates, then write the outputs while this process checks the claims: the figures
    are drawn by :class:`FigureDrawers` (:data:`DRAWERS`), the replay by a worker of its own
    from the saved result. Elsewhere the same steps run one after another.

    Args:
        scenario: what to run.
        out: output folder, or an :class:`OutputFolder` the caller holds already (taken before
            it built the scenario, so that of two runs into one folder the first keeps it).
        replay: write ``replay.html``.
        progress: progress bar (see :func:`hybridctl.simulate`).
        observer: ``observer(t, q, v, λ)`` after every step, e.g. a live viewer's ``follow()``.
        world: the world the plant simulates (see :meth:`Scenario.run`); its true arm is
            written as ``plant.urdf`` (a MuJoCo plant's model as ``plant.xml``).
        log_every: ``result.npz`` keeps the samples k and k + 1 of every ``log_every`` steps
            (:meth:`SimulationResult.decimated`); the claims are measured on every step.
        drawers: processes the caller started to draw the figures (:meth:`FigureDrawers.
            started`, before it built the scenario, so that they warm up meanwhile); None:
            started here, with the simulation.

    Raises:
        OutputError: before simulating, ``out`` cannot be written or another run holds it;
            after, a figure or the replay could not be drawn (the message says why).
        SimulationDiverged: the run blew up (the folder is left as it was).
        RunInterrupted: Ctrl-C; the workers have ended, and the error says what was written.
    """
    started = time.perf_counter()
    clock = _Clock(observer)
    held: Any = contextlib.nullcontext(out) if isinstance(out, OutputFolder) else OutputFolder(out)
    with interrupt_guard(), held as folder:
        try:
            check_interrupt()  # one that was swallowed before the run, under an outer guard
            run = _Run(scenario, replay, progress, clock, world, log_every, drawers)
            result, claims, files = _run_into(folder, run)
        except (KeyboardInterrupt, SystemError) as error:
            interrupt = _interruption(error)
            if interrupt is None:
                raise
            _interrupt_seen()
            reached = getattr(interrupt, "time", None)
            if reached is None:
                reached = clock.time
            raise RunInterrupted(folder.path, folder.written(), reached) from None
    return RunOutcome(result, claims, files, time.perf_counter() - started)


class _Run(NamedTuple):
    """What :func:`run_scenario` runs, and how."""

    scenario: Scenario
    replay: bool
    progress: bool | None
    clock: _Clock
    world: World | None
    log_every: int
    drawers: FigureDrawers | None


def _simulate(run: _Run) -> SimulationResult:
    result = run.scenario.run(progress=run.progress, observer=run.clock.observer, world=run.world)
    run.clock.time = float(result.t[-1])
    check_interrupt()
    return result


def _write_plant_models(scenario: Scenario, result: SimulationResult, out: Path) -> list[Path]:
    """``plant.urdf`` (the true arm of a world) and ``plant.xml`` (the model of the MuJoCo plant
    that was simulated: a world's true arm, not the scenario's); the metadata then names the run
    folder's copy, so that the run rebuilds from its folder."""
    written = []
    world = result.metadata.get("world")
    if world is not None:
        target = out / "plant.urdf"
        with replacing(target) as temporary:
            shutil.copyfile(world["urdf"], temporary)
        world["urdf"] = str(target)
        result.metadata["robot"]["source"] = str(target)
        written.append(target)
    simulated = scenario.plant if result.plant is None else result.plant
    write_model = getattr(simulated, "write_model", None)
    if write_model is not None:
        model = Path(write_model(out))  # written in place: copied once more, to carry the run id
        with replacing(model) as temporary:
            shutil.copyfile(model, temporary)
        written.append(model)
    return written


def _run_into(folder: OutputFolder, run: _Run) -> tuple[SimulationResult, list[Claim], list[Path]]:
    if "fork" not in multiprocessing.get_all_start_methods():
        result = _simulate(run)
        result.metadata[RUN_ID_FIELD] = folder.run_id
        claims = report.run_claims(run.scenario, result)
        folder.begin()
        files = _write_plant_models(run.scenario, result, folder.path)
        saved = result.decimated(run.log_every)
        files += _write_all(run.scenario, saved, claims, folder.path, run.replay)
        folder.complete()
        return result, claims, files
    if run.drawers is not None:
        return _run_with_workers(folder, run, run.drawers)
    with FigureDrawers.started(DRAWERS) as drawers:
        return _run_with_workers(folder, run, drawers)


def _run_with_workers(
    folder: OutputFolder, run: _Run, drawers: FigureDrawers
) -> tuple[SimulationResult, list[Claim], list[Path]]:
    """The run, its figures drawn by ``drawers`` and its replay by a worker forked as it
    starts; its claims are checked while they draw."""
    out, scenario = folder.path, run.scenario
    # numba's start-up (its compilation target, scipy's BLAS) is done once here, by one small
    # cached kernel, so that the forked replay worker inherits it instead of doing it again
    assign(np.zeros(1), np.zeros(1))
    context = multiprocessing.get_context("fork")
    go = context.Event()
    workers: dict[str, Any] = {}
    if run.replay:
        workers["replay"] = context.Process(
            target=_replay_worker,
            args=(scenario, out, go, drawers.results, os.getpid()),
            daemon=True,
            name="hybridctl-replay",
        )
    finished = False
    try:
        for worker in workers.values():
            worker.start()
        result = _simulate(run)
        result.metadata[RUN_ID_FIELD] = folder.run_id
        folder.begin()
        files = _write_plant_models(scenario, result, out)
        saved = result.decimated(run.log_every)
        saved.save(out)
        go.set()
        figures = report.scenario_figures(scenario, saved)
        owed = drawers.draw(figures, out, folder.run_id)
        owed |= {kind: (worker, [kind]) for kind, worker in workers.items()}
        claims = report.run_claims(scenario, result)
        files += [out / "result.npz", out / "metadata.json", _write_metrics(result, claims, out)]
        written = _collect(owed, drawers.results)
        files += [path for figure in figures for path in written[figure.name]]
        files += written.get("replay", [])
        folder.complete()
        finished = True
    finally:
        _end_workers(workers, finished=finished)
    return result, claims, files


def summary(scenario: Scenario, outcome: RunOutcome) -> str:
    """The text a person reads after a run: settings, claims table, what to change where a claim
    fails (:func:`hybridctl.results.advice.after_run`), files written; every line within
    :data:`~hybridctl.results.report.TABLE_WIDTH` columns but a file name longer than that."""
    result = outcome.result
    meta = result.metadata
    out = outcome.files[0].parent
    changes = after_run(outcome.claims, meta)
    width = report.TABLE_WIDTH
    written = (
        f"written to {out}/: "
        + ", ".join(p.name for p in outcome.files)
        + f"  (total {outcome.seconds:.2f} s)"
    )
    settings = (
        f"controller {meta['controller']['name']}, plant {meta['plant']['kind']}, sensor "
        f"{meta['sensor']['kind']}, dt = {result.dt:g} s, {result.t[-1]:g} s simulated in "
        f"{meta['wall_time_s']:.2f} s"
    )
    return "\n".join(
        [
            *textwrap.wrap(scenario.description, width),
            *textwrap.wrap(settings, width),
            "",
            report.claims_table(outcome.claims),
            "",
            *(
                ["what to change:"]
                + [
                    line
                    for change in changes
                    for line in textwrap.wrap(
                        change, width, initial_indent="- ", subsequent_indent="  "
                    )
                ]
                + [""]
                if changes
                else []
            ),
            *textwrap.wrap(written, width, subsequent_indent="  ", break_long_words=False),
        ]
    )


def show_live(scenario: Scenario, result: SimulationResult, realtime_factor: float = 1.0) -> None:
    """Play the run in the live Meshcat viewer, over and over, until Ctrl-C."""
    from hybridctl.viewer import LiveViewer

    with LiveViewer() as viewer:
        viewer.show_scenario(scenario)  # framed and drawn as the run's replay
        logger.info("live viewer at %s (Ctrl-C to stop)", viewer.url, extra={"notice": True})
        viewer.open_browser()
        replay_until_interrupted(viewer, result, realtime_factor)


def replay_until_interrupted(viewer: Any, result: SimulationResult, realtime_factor: float) -> None:
    """Play a run in a live viewer over and over until Ctrl-C."""
    try:
        while True:
            check_interrupt()
            viewer.play(result, realtime_factor=realtime_factor)
    except KeyboardInterrupt:
        _interrupt_seen()
