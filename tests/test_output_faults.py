"""A run's outputs carry its identity (its run id): a run killed outright while it writes leaves
nothing that mixes into the next run's folder, a file of another run is found, and a folder is
held by one run at a time.

Real processes and real signals: ``python -m hybridctl run ur5-plane --t-end 0.2`` is killed
(SIGKILL) at points of its output phase, each picked by polling its folder.
"""

from __future__ import annotations

import contextlib
import json
import logging
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from hybridctl.exceptions import OutputError
from hybridctl.results import outputs
from hybridctl.results.atomic_files import read_identity, replacing, stamp_identity
from hybridctl.results.result import SimulationResult

ROOT = Path(__file__).resolve().parents[1]

RUN = ("run", "ur5-plane", "--t-end", "0.2", "-q")
"""The run killed and run again: a few seconds, all outputs (figures, replay) included."""

BUILT = "the run is shortened to 0.2 s"
"""What building this scenario logs with ``-v`` (its claims window starts later): a run that logs
it has started working."""


def _hybridctl(*args: str) -> list[str]:
    return [sys.executable, "-m", "hybridctl", *args]


def _run(out: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        _hybridctl(*RUN, "--out", str(out)), capture_output=True, text=True, timeout=600
    )


def _run_id(folder: Path) -> str:
    return json.loads((folder / "metadata.json").read_text(encoding="utf-8"))["run_id"]


def _claimed_by(folder: Path) -> str | None:
    """The run id the folder's claim file names, or None."""
    try:
        words = (folder / outputs.CLAIM_FILE).read_text().split()
    except FileNotFoundError:
        return None
    return words[0] if words else None


def _processes_of(out: Path) -> list:
    """The processes whose command line names ``out`` (a run and the workers it forked)."""
    import psutil

    found = []
    for process in psutil.process_iter():
        try:
            if str(out) in " ".join(process.cmdline()) and process.status() != "zombie":
                found.append(process)
        except psutil.Error:
            pass
    return found


@pytest.fixture(scope="module")
def finished_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two finished runs into two folders (the first fills numba's cache if it is cold)."""
    folders = []
    for name in ("first", "second"):
        folder = tmp_path_factory.mktemp(name)
        completed = _run(folder)
        assert completed.returncode == 0, completed.stderr[-3000:]
        folders.append(folder)
    return folders[0], folders[1]


# ------------------------------------------------------------------ killed while it writes
def _wait_for(out: Path, moment: str, run: subprocess.Popen) -> str:
    """Wait until the run into ``out`` has put ``moment`` (a file name) in place, as its own
    (INCOMPLETE: naming it; an output: carrying its id); return its run id."""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        assert run.poll() is None, f"the run ended (code {run.returncode}) before {moment}"
        run_id = _claimed_by(out)
        if run_id is not None and (out / moment).exists():
            try:
                if moment == outputs.INCOMPLETE_MARKER:
                    if run_id in (out / moment).read_text():
                        return run_id
                elif read_identity(out / moment) == run_id:
                    return run_id
            except (OSError, OutputError):  # replaced while it was read
                pass
        time.sleep(0.002)
    raise AssertionError(f"{moment} did not appear in {out}")


@pytest.mark.parametrize(
    "moment",
    [outputs.INCOMPLETE_MARKER, "result.npz", "fig2_tool_path.png"],
    ids=["old outputs being removed", "result saved", "first figure drawn"],
)
def test_a_rerun_after_a_kill_in_the_output_phase_holds_only_its_own_files(
    moment: str, tmp_path: Path, finished_runs: tuple[Path, Path]
) -> None:
    psutil = pytest.importorskip("psutil")
    previous, _ = finished_runs
    out = tmp_path / "out"
    shutil.copytree(previous, out)  # the outputs of a run before the one killed
    killed = subprocess.Popen(
        _hybridctl(*RUN, "--out", str(out)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        killed_id = _wait_for(out, moment, killed)
        workers = psutil.Process(killed.pid).children(recursive=True)
    finally:
        killed.send_signal(signal.SIGKILL)
        killed.wait(timeout=30)
    assert len(workers) >= 2, workers  # the figures' and the replay's
    _, alive = psutil.wait_procs(workers, timeout=5)
    for process in alive:
        process.kill()
    assert alive == [], "a worker outlived the run killed outright"
    assert _processes_of(out) == []
    assert (out / outputs.INCOMPLETE_MARKER).is_file(), "not killed in the output phase"

    rerun = _run(out)
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    run_id = _run_id(out)
    assert run_id != killed_id and re.fullmatch("[0-9a-f]{32}", run_id)
    names = sorted(path.name for path in out.iterdir())  # hidden files included
    assert names == sorted(path.name for path in previous.iterdir())
    assert {name: read_identity(out / name) for name in names} == dict.fromkeys(names, run_id)
    assert len(SimulationResult.load(out)) > 1


ORPHAN = textwrap.dedent(
    """
    import multiprocessing, os, sys, time
    from pathlib import Path
    from hybridctl.results import outputs
    from hybridctl.results.atomic_files import replacing

    folder, go = Path(sys.argv[1]), Path(sys.argv[2])
    outputs.OutputFolder(folder).acquire()

    def late_writer():  # a worker that does not die with its run (no PR_SET_PDEATHSIG)
        while not go.exists():
            time.sleep(0.01)
        try:
            with replacing(folder / "replay.html") as temporary:
                temporary.write_text("<html><head></head><body>the killed run</body></html>")
        except outputs.OutputError as error:
            print("refused:", error, flush=True)
        else:
            print("written", flush=True)
        os._exit(0)

    child = multiprocessing.get_context("fork").Process(target=late_writer)
    child.start()
    print(child.pid, flush=True)
    time.sleep(120)
    """
)


@pytest.mark.parametrize("when", ["while the next run holds it", "after the next run ended"])
def test_a_process_that_outlived_its_run_cannot_write_into_the_next_run_s_folder(
    tmp_path: Path, when: str
) -> None:
    psutil = pytest.importorskip("psutil")
    out, go = tmp_path / "out", tmp_path / "go"
    holder = subprocess.Popen(
        [sys.executable, "-c", ORPHAN, str(out), str(go)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert holder.stdout is not None
    orphan = psutil.Process(int(holder.stdout.readline()))
    try:
        killed_id = _claimed_by(out)
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
        with outputs.OutputFolder(out) as rerun:
            rerun.begin()
            with replacing(out / "metrics.json") as temporary:
                temporary.write_text('{"the rerun": true}')
            if when.startswith("while"):
                go.touch()
                line = holder.stdout.readline()
            rerun.complete()
        if not when.startswith("while"):
            go.touch()
            line = holder.stdout.readline()
    finally:
        with contextlib.suppress(psutil.NoSuchProcess):
            orphan.kill()
    expected = (
        f"is held by run {rerun.run_id}"
        if when.startswith("while")
        else f"no run holds {out} any more"
    )
    assert line.startswith(f"refused: {out / 'replay.html'} not written by run {killed_id}: ")
    assert expected in line, line
    assert not (out / "replay.html").exists()
    assert [path.name for path in out.iterdir()] == ["metrics.json"]
    assert read_identity(out / "metrics.json") == rerun.run_id
    _, errors = holder.communicate(timeout=30)
    assert f"{out / 'replay.html'} not written by run {killed_id}" in errors, errors  # logged


# ------------------------------------------------------------------- a file of another run
@pytest.mark.parametrize(
    "name", ["fig3_force_tracking.png", "result.npz", "metrics.json", "replay.html"]
)
def test_a_file_of_another_run_is_refused_by_load_naming_it(
    tmp_path: Path, finished_runs: tuple[Path, Path], name: str
) -> None:
    mine, other = finished_runs
    run = Path(shutil.copytree(mine, tmp_path / "run"))
    shutil.copyfile(other / name, run / name)
    expected = (
        re.escape(str(run / name))
        + f" is of run {_run_id(other)}, not of the folder's run {_run_id(mine)}: it is not an "
        "output of the run saved there"
    )
    with pytest.raises(OutputError, match=expected):
        SimulationResult.load(run)
    assert len(SimulationResult.load(mine)) > 1  # the folder it came from is whole


def test_replay_refuses_a_folder_with_an_unstamped_file_in_one_line(
    tmp_path: Path, finished_runs: tuple[Path, Path]
) -> None:
    mine, _ = finished_runs
    run = Path(shutil.copytree(mine, tmp_path / "run"))
    page = "<!DOCTYPE html><html><head></head><body>an older replay</body></html>"
    (run / "replay.html").write_text(page)
    completed = subprocess.run(
        _hybridctl("replay", str(run)), capture_output=True, text=True, timeout=300
    )
    assert completed.returncode == 2, completed.stderr
    assert completed.stderr == (
        f"hybridctl: error: {run / 'replay.html'} carries no run id, and the folder's run is "
        f"{_run_id(mine)}: it is not an output of the run saved there; remove it, or run again "
        f"into {run}\n"
    )
    assert (run / "replay.html").read_text() == page


def test_the_replay_of_a_run_s_folder_carries_its_run_id(
    tmp_path: Path, finished_runs: tuple[Path, Path]
) -> None:
    from hybridctl.viewer import replay_directory

    mine, _ = finished_runs
    run = Path(shutil.copytree(mine, tmp_path / "run"))
    (run / "replay.html").unlink()
    replay_directory(run)
    assert read_identity(run / "replay.html") == _run_id(mine)
    assert len(SimulationResult.load(run)) > 1


def test_a_result_read_from_a_run_s_folder_and_saved_elsewhere_loads_back(
    tmp_path: Path, finished_runs: tuple[Path, Path]
) -> None:
    mine, _ = finished_runs
    SimulationResult.load(mine).save(tmp_path / "copy")
    assert read_identity(tmp_path / "copy" / "result.npz") == _run_id(mine)
    assert SimulationResult.load(tmp_path / "copy").metadata["run_id"] == _run_id(mine)


def test_a_run_removes_on_completion_the_files_of_another_run(
    tmp_path: Path, finished_runs: tuple[Path, Path], caplog: pytest.LogCaptureFixture
) -> None:
    _, other = finished_runs
    out = tmp_path / "out"
    with caplog.at_level(logging.WARNING, logger="hybridctl.results.outputs"):
        with outputs.OutputFolder(out) as folder:
            folder.begin()
            with replacing(out / "metrics.json") as temporary:
                temporary.write_text('{"mine": true}')
            # written meanwhile by something else than this run: a stale writer, a copy
            shutil.copyfile(other / "fig3_force_tracking.png", out / "fig3_force_tracking.png")
            (out / "replay.html").write_text("<html><head></head></html>")
            folder.complete()
    assert sorted(path.name for path in out.iterdir()) == ["metrics.json"]
    assert json.loads((out / "metrics.json").read_text()) == {
        "mine": True,
        "run_id": folder.run_id,
    }
    removed = [record.getMessage() for record in caplog.records]
    assert removed == [
        f"removed from the run's folder: {out / 'fig3_force_tracking.png'} is of run "
        f"{_run_id(other)}, not of the folder's run {folder.run_id}",
        f"removed from the run's folder: {out / 'replay.html'} carries no run id, and the "
        f"folder's run is {folder.run_id}",
    ]


# --------------------------------------------------------------- one run per folder at a time
def test_of_two_concurrent_runs_into_one_folder_the_second_is_refused_before_any_work(
    tmp_path: Path, finished_runs: tuple[Path, Path]
) -> None:
    out = tmp_path / "out"
    first = subprocess.Popen(
        _hybridctl("-v", *RUN, "--out", str(out)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while _claimed_by(out) is None and time.monotonic() < deadline:
        time.sleep(0.005)
    first.send_signal(signal.SIGSTOP)  # holding the folder, and stopped there
    try:
        started = time.monotonic()
        second = subprocess.run(
            _hybridctl("-v", *RUN, "--out", str(out)), capture_output=True, text=True, timeout=120
        )
        seconds = time.monotonic() - started
        assert first.poll() is None
    finally:
        first.send_signal(signal.SIGCONT)
    _, first_errors = first.communicate(timeout=300)
    assert first.returncode == 0, first_errors[-3000:]
    assert BUILT in first_errors  # what the second must not have got to
    assert second.returncode == 2
    assert second.stderr == (
        f"hybridctl: error: the output folder {out} is in use by another run (pid {first.pid}); "
        "wait for it to end, or choose another folder\n"
    )
    assert seconds < 15, f"the second run took {seconds:.1f} s to be refused"
    run_id = _run_id(out)
    assert {path.name: read_identity(path) for path in out.iterdir()} == {
        path.name: run_id for path in finished_runs[0].iterdir()
    }


# ------------------------------------------------------------------------- the stamps
def _sample(suffix: str, path: Path) -> None:
    if suffix == ".png":
        image = pytest.importorskip("PIL.Image")
        image.new("RGB", (4, 3), "white").save(path)
    elif suffix == ".npz":
        np.savez(path, t=np.arange(3.0), q=np.ones((3, 2)))
    else:
        path.write_text(
            {
                ".json": '{"dt": 0.001}',
                ".html": '<!DOCTYPE html>\n<html>\n<head><meta charset="utf-8"></head></html>\n',
                ".urdf": '<?xml version="1.0"?>\n<robot name="arm"><link name="a"/></robot>\n',
                ".xml": '<mujoco model="arm"><worldbody/></mujoco>\n',
                ".md": "| quantity | value |\n| --- | --- |\n| x | 1 |\n",
                ".csv": "name,value\nx,1\n",
            }[suffix]
        )


def _still_of_its_format(path: Path) -> None:
    """The stamped file still reads as what it was."""
    import xml.etree.ElementTree as ElementTree

    suffix = path.suffix
    if suffix == ".png":
        from PIL import Image

        with Image.open(path) as image:
            image.load()
            assert image.size == (4, 3)
    elif suffix == ".npz":
        with np.load(path) as arrays:
            np.testing.assert_array_equal(arrays["t"], np.arange(3.0))
    elif suffix == ".json":
        assert json.loads(path.read_text())["dt"] == 0.001
    elif suffix == ".html":
        text = path.read_text()
        assert text.startswith('<!DOCTYPE html>\n<html>\n<head><meta charset="utf-8"><meta name=')
    elif suffix in (".urdf", ".xml"):
        ElementTree.parse(path)
        if suffix == ".urdf":
            assert path.read_text().startswith('<?xml version="1.0"?>\n<!-- hybridctl-run-id')
    elif suffix == ".md":
        assert path.read_text().splitlines()[1:] == ["| quantity | value |", "| --- | --- |",
                                                     "| x | 1 |"]  # fmt: skip
    else:
        lines = path.read_text().splitlines()
        assert lines[0].startswith("# ") and lines[1:] == ["name,value", "x,1"]


@pytest.mark.parametrize(
    "suffix", [".json", ".npz", ".png", ".html", ".urdf", ".xml", ".md", ".csv"]
)
def test_each_format_carries_one_run_id_and_stays_of_its_format(
    tmp_path: Path, suffix: str
) -> None:
    path = tmp_path / f"output{suffix}"
    _sample(suffix, path)
    assert read_identity(path) is None
    stamp_identity(path, "a" * 32)
    assert read_identity(path) == "a" * 32
    stamp_identity(path, "b" * 32)  # replaces the first
    assert read_identity(path) == "b" * 32
    if suffix == ".npz":  # one entry (its string is UTF-32 in the archive)
        with zipfile.ZipFile(path) as archive:
            assert sorted(archive.namelist()) == ["q.npy", "run_id.npy", "t.npy"]
    else:
        data = path.read_bytes()
        assert b"a" * 32 not in data and data.count(b"b" * 32) == 1
    _still_of_its_format(path)


def test_a_file_of_a_format_without_a_stamp_is_not_written_into_a_run_s_folder(
    tmp_path: Path,
) -> None:
    with outputs.OutputFolder(tmp_path / "out") as folder:
        expected = re.escape(f"{folder.path / 'notes.txt'} cannot carry a run id: no stamp")
        with pytest.raises(OutputError, match=expected):
            with replacing(folder.path / "notes.txt") as temporary:
                temporary.write_text("a format of its own")
        assert not (folder.path / "notes.txt").exists()
    with replacing(tmp_path / "notes.txt") as temporary:  # elsewhere: written as it is
        temporary.write_text("a format of its own")
    assert (tmp_path / "notes.txt").read_text() == "a format of its own"
