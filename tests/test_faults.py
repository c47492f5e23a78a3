"""Studies and tunings killed outright (SIGKILL) at chosen moments, then resumed.

Each test runs the real command line in a subprocess (on a LocalCluster of one worker), watches
its output folder (and the Optuna database) to pick the moment, kills it with SIGKILL and runs it
again (``study --resume``; ``tune`` continues by itself). At the end no trial and no candidate is
lost or written twice, and no process of a killed run (its Dask worker included) is left behind.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import optuna
import pandas as pd
import psutil
import pytest

from hybridctl.studies import load_study
from hybridctl.studies.runner import plan

CANDIDATES = 8
WORLDS = 2
PARAMETERS = 2

TUNE_TOML = f"""
[study]
name = "faults-tune"
scenario = "ur5-plane"
samples = {WORLDS}
[study.set]
"simulation.t_end" = 0.05
"claims.t_from" = 0.02
[study.axes]
"reference.force" = {{ distribution = "uniform", low = 5.0, high = 15.0 }}
[tune]
trials = {CANDIDATES}
aggregate = "worst"
[tune.objective]
force_error_rms = 1.0
tool_error_rms = 1000.0
[tune.parameters]
"controller.omega" = {{ low = 20.0, high = 60.0, log = true }}
"controller.gamma" = {{ low = 100.0, high = 2000.0, log = true }}
"""
"""The candidates of ``tests/test_studies_dask.py``'s tiny tuning: 0.05 s of ur5-plane per world
(about 50 ms with the scenario's build), one candidate in flight on one worker."""

STUDY_TOML = """
[study]
name = "faults-study"
scenario = "ur5-plane"
samples = 60
[study.set]
"simulation.t_end" = 0.05
"claims.t_from" = 0.02
[study.axes]
"reference.force" = { distribution = "uniform", low = 5.0, high = 15.0 }
"""
"""60 trials of about 50 ms on one worker: the study still runs when its first part is flushed
(2 s after it starts)."""

TIMEOUT = 300.0
"""[s] for a run to reach a moment or to end (a first run may compile the inner loop)."""


class Snapshot(NamedTuple):
    """What a tuning's output folder and database show at one moment."""

    complete: int
    """Candidates told."""
    asked: int
    """Candidates running with all their parameters suggested."""
    parts: int
    """Parts of the results table."""


def _hybridctl(tmp_path: Path, log: str, *args: str) -> subprocess.Popen[bytes]:
    """``python -m hybridctl ARGS`` on one worker, its output in ``tmp_path / log`` and its
    temporary files (Dask's scratch space) under ``tmp_path``."""
    scratch = tmp_path / "tmp"
    scratch.mkdir(exist_ok=True)
    with open(tmp_path / log, "wb") as output:
        return subprocess.Popen(
            [sys.executable, "-m", "hybridctl", *args, "--workers", "1", "-q", "--no-summary"],
            stdout=output,
            stderr=subprocess.STDOUT,
            cwd=tmp_path,
            env=dict(os.environ, TMPDIR=str(scratch)),
        )


def _parts(out: Path) -> int:
    return len(list((out / "parts").glob("part-*.parquet")))


def _snapshot(out: Path) -> Snapshot | None:
    """The tuning's state now; None before its database has its tables."""
    database = out / "tune.db"
    if not database.is_file():
        return None
    try:
        connection = sqlite3.connect(f"file:{database}?mode=ro", uri=True, timeout=5.0)
        try:
            complete, asked = connection.execute(
                "SELECT SUM(state = 'COMPLETE'), SUM(state = 'RUNNING' AND (SELECT COUNT(*) "
                "FROM trial_params p WHERE p.trial_id = t.trial_id) = ?) FROM trials t",
                (PARAMETERS,),
            ).fetchone()
        finally:
            connection.close()
    except sqlite3.Error:  # the tables are being created
        return None
    return Snapshot(complete or 0, asked or 0, _parts(out))


class Child(NamedTuple):
    """A process a run started, and its command line."""

    process: psutil.Process
    command: str


def _kill_when(
    process: subprocess.Popen[bytes], moment: Callable[[], Any], log: Path
) -> tuple[Any, list[Child]]:
    """SIGKILL ``process`` as soon as ``moment()`` is true (polled every millisecond); what
    it returned, and the processes the run had started (listed every 50 ms until then: its
    Dask worker among them)."""
    parent = psutil.Process(process.pid)
    children: dict[int, Child] = {}
    deadline = time.monotonic() + TIMEOUT
    listed = 0.0
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"the run ended before the moment to kill it:\n{log.read_text()[-3000:]}")
        seen = moment()
        if seen:
            os.kill(process.pid, signal.SIGKILL)
            process.wait(timeout=30)
            return seen, list(children.values())
        if time.monotonic() - listed > 0.05:
            for child in _children(parent):
                if child.pid not in children:
                    children[child.pid] = Child(child, _command(child))
            listed = time.monotonic()
        time.sleep(0.001)
    process.kill()
    pytest.fail(f"the moment to kill the run did not come in {TIMEOUT} s")


def _assert_none_left(children: list[Child]) -> None:
    """Every process of a killed run ends with it, its Dask worker among them (a process of
    ``multiprocessing.spawn``, started by the LocalCluster's nanny)."""
    assert any("spawn_main" in c.command for c in children), f"no Dask worker in {children}"
    _, alive = psutil.wait_procs([c.process for c in children], timeout=15)
    for survivor in alive:
        survivor.kill()
    assert not alive, f"processes of the killed run survived it: {alive}"


def _children(parent: psutil.Process) -> list[psutil.Process]:
    try:
        return parent.children(recursive=True)
    except psutil.Error:  # ended meanwhile
        return []


def _command(process: psutil.Process) -> str:
    try:
        return " ".join(process.cmdline())
    except psutil.Error:  # ended meanwhile
        return ""


def _finish(process: subprocess.Popen[bytes], log: Path) -> None:
    try:
        code = process.wait(timeout=TIMEOUT)
    finally:
        process.kill()
    assert code == 0, log.read_text()[-3000:]


def _part_frames(out: Path) -> list[tuple[Path, pd.DataFrame]]:
    return [
        (path, pd.read_parquet(path)) for path in sorted((out / "parts").glob("part-*.parquet"))
    ]


def _raw_rows(out: Path) -> pd.DataFrame:
    """Every row of every part, duplicates included (the table leaves them out)."""
    return pd.concat([frame for _, frame in _part_frames(out)], ignore_index=True)


def _candidates(out: Path) -> list[optuna.trial.FrozenTrial]:
    """The tuning's candidates in its storage."""
    storage = f"sqlite:///{out / 'tune.db'}"
    return optuna.load_study(study_name="faults-tune", storage=storage).trials


def _told(out: Path) -> dict[int, optuna.trial.FrozenTrial]:
    """The candidates told, by number."""
    complete = optuna.trial.TrialState.COMPLETE
    return {t.number: t for t in _candidates(out) if t.state == complete}


def _assert_told_with_their_rows(out: Path, context: Any) -> None:
    """Every candidate told has all its rows in the parts, whenever the run was killed."""
    rows = _raw_rows(out)["tune_trial"].value_counts() if _parts(out) else pd.Series()
    missing = {n: int(rows.get(n, 0)) for n in _told(out) if rows.get(n, 0) != WORLDS}
    assert not missing, f"candidates told without their {WORLDS} rows (rows): {missing}; {context}"


def test_a_tuning_killed_at_any_moment_resumes_without_losing_or_repeating_a_candidate(
    tmp_path: Path,
) -> None:
    tuning = tmp_path / "tune.toml"
    tuning.write_text(TUNE_TOML)
    out = tmp_path / "out"
    args = ("tune", str(tuning), "--out", str(out))
    last: dict[str, Snapshot] = {}

    def first_rows() -> Snapshot | None:
        # the first candidate's rows or its tell, whichever comes first: in between, the
        # storage and the folder disagree
        now = _snapshot(out)
        return now if now and (now.complete or now.parts) else None

    def in_flight_after(told: int) -> Callable[[], Snapshot | None]:
        # a candidate asked, its worlds running, after ``told`` were: not written, not told
        def moment() -> Snapshot | None:
            now = _snapshot(out)
            ready = now and now.complete >= told and now.asked and now.parts <= now.complete
            return now if ready else None

        return moment

    kills = [("first rows", first_rows), ("in flight", in_flight_after(3))]
    for run, (name, moment) in enumerate(kills):
        log = tmp_path / f"run{run}.log"
        process = _hybridctl(tmp_path, log.name, *args)
        seen, children = _kill_when(process, moment, log)
        last[name] = seen
        _assert_none_left(children)
        _assert_told_with_their_rows(out, last)
    before = _snapshot(out)
    assert before is not None and before.complete < CANDIDATES, before

    # Before the last run, a candidate told without its rows (as the version before the fix
    # left one, issue 24) and the rows of a candidate the storage does not know: the first is
    # run again, the second removed.
    told = _told(out)
    parts = [(path, frame) for path, frame in _part_frames(out) if frame["tune_trial"][0] in told]
    (path, lost), (_, other) = parts[1:3]
    path.unlink()
    stray = other.assign(trial_id=other["trial_id"] + "-stray", tune_trial=99)
    stray.to_parquet(out / "parts" / "part-99999999999999999999-stray.parquet", index=False)
    log = tmp_path / "run2.log"
    _finish(_hybridctl(tmp_path, log.name, *args), log)

    told = _told(out)
    states = [t.state.name for t in _candidates(out)]
    assert len(told) == CANDIDATES and "RUNNING" not in states, (states, last)
    table = pd.read_parquet(out / "trials.parquet")
    raw = _raw_rows(out)
    assert table["trial_id"].is_unique and raw["trial_id"].is_unique, last
    assert len(table) == len(raw) == CANDIDATES * WORLDS, (len(table), len(raw), last)
    assert table["tune_trial"].value_counts().to_dict() == dict.fromkeys(told, WORLDS), last
    for number, rows in table.groupby("tune_trial"):
        candidate = told[int(number)]
        assert (rows["objective"] == candidate.value).all(), (number, last)
        for column, value in candidate.params.items():
            assert (rows[column] == value).all(), (number, column, last)
    again = table[table["tune_trial"] == lost["tune_trial"][0]]
    assert set(again["trial_id"]) == set(lost["trial_id"])


def test_a_study_killed_mid_way_resumes_without_losing_or_repeating_a_trial(
    tmp_path: Path,
) -> None:
    path = tmp_path / "study.toml"
    path.write_text(STUDY_TOML)
    out = tmp_path / "out"
    args = ("study", str(path), "--out", str(out))
    log = tmp_path / "run0.log"
    process = _hybridctl(tmp_path, log.name, *args)
    _, children = _kill_when(process, lambda: _parts(out) > 0, log)
    _assert_none_left(children)
    written = len(_raw_rows(out))
    expected = {task.trial.trial_id for task in plan(load_study(path)).tasks}
    assert 0 < written < len(expected), "the kill did not land mid-study"
    log = tmp_path / "run1.log"
    _finish(_hybridctl(tmp_path, log.name, *args, "--resume"), log)

    table = pd.read_parquet(out / "trials.parquet")
    raw = _raw_rows(out)
    assert len(table) == len(raw) == len(expected)
    assert raw["trial_id"].is_unique and set(table["trial_id"]) == expected
    assert f"{len(expected) - written} trials run, {written} already done" in log.read_text()
