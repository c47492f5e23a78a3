"""The output folder of a run: checked before the run, locked, written atomically, replaced whole.

Paths that cannot be written are taken where the permission bits do not decide (``/sys`` and
``/proc`` refuse new files even to root); a chmod'ed folder is checked too, when not root.
"""

from __future__ import annotations

import functools
import json
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hybridctl.exceptions import OutputError
from hybridctl.results import outputs, report
from hybridctl.results.outputs import run_scenario
from hybridctl.results.result import SimulationResult
from hybridctl.scenarios.paper import paper_scenario

ROOT = Path(__file__).resolve().parents[1]


def _no_temporary_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob(".*") if ".tmp-" in p.name or "probe" in p.name)


def _unwritable(case: str, tmp_path: Path) -> Path:
    if case == "existing file":
        path = tmp_path / "result.txt"
        path.write_text("not a folder")
        return path
    if case == "under a file":
        (tmp_path / "file").write_text("not a folder")
        return tmp_path / "file" / "out"
    if case == "read-only folder (/sys)":
        if not Path("/sys").is_dir():
            pytest.skip("no /sys on this system")
        return Path("/sys")
    if case == "new folder in /proc":
        if not Path("/proc").is_dir():
            pytest.skip("no /proc on this system")
        return Path("/proc/hybridctl-out")
    # "chmod'ed folder"
    if os.geteuid() == 0:
        pytest.skip("running as root, which writes through permission bits (see the /sys case)")
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o500)
    return folder / "out"


UNWRITABLE = [
    "existing file",
    "under a file",
    "read-only folder (/sys)",
    "new folder in /proc",
    "chmod'ed folder",
]


@pytest.fixture
def scenario():
    """0.25 s of the paper's case (its claims are measured from t = 0.2 s)."""
    return paper_scenario(t_end=0.25)


@pytest.mark.parametrize("case", UNWRITABLE)
def test_out_that_cannot_be_written_fails_before_the_simulation(
    case: str, tmp_path: Path, scenario, monkeypatch
) -> None:
    out = _unwritable(case, tmp_path)
    simulated = []
    monkeypatch.setattr(scenario, "run", lambda **kwargs: simulated.append(kwargs))
    try:
        with pytest.raises(OutputError, match=re.escape(str(out))):
            run_scenario(scenario, out, replay=False, progress=False)
        assert not simulated, "the simulation ran although its output folder cannot be written"
        with pytest.raises(OutputError):
            outputs.check_output_folder(out)
    finally:
        if case == "chmod'ed folder":
            out.parent.chmod(0o700)


def test_cli_out_that_is_a_file_fails_with_one_line_before_simulating(tmp_path: Path) -> None:
    out = tmp_path / "taken"
    out.write_text("a file")
    completed = subprocess.run(
        [sys.executable, "-m", "hybridctl", "paper", "--t-end", "0.05", "-q", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert completed.returncode == 2, completed.stderr
    assert "Traceback" not in completed.stderr
    assert completed.stderr.strip() == (
        f"hybridctl: error: the output folder {out} is an existing file, not a folder"
    )
    assert out.read_text() == "a file"


def test_a_new_run_replaces_every_output_of_the_previous_one(tmp_path: Path, scenario) -> None:
    stale = {
        "metrics.json": '{"stale": true}',
        "replay.html": "<html>an older run</html>",
        "fig2_joint2_tracking.png": "an older scenario's figure",
        "INCOMPLETE": "left by an interrupted run",
        ".replay.tmp-99999.html": "left by a killed run",
    }
    for name, text in stale.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "notes.txt").write_text("the user's own file")
    outcome = run_scenario(scenario, tmp_path, replay=False, progress=False)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(
        [
            "fig2_joint1_tracking.png",
            "fig3_force_tracking.png",
            "fig4_learned_torque.png",
            "metadata.json",
            "metrics.json",
            "notes.txt",
            "result.npz",
        ]
    )
    assert "stale" not in (tmp_path / "metrics.json").read_text()
    assert (tmp_path / "notes.txt").read_text() == "the user's own file"
    assert sorted(p.name for p in outcome.files) == sorted(set(names) - {"notes.txt"})


def test_a_run_that_stops_in_the_simulation_leaves_the_folder_as_it_was(
    tmp_path: Path, scenario, monkeypatch
) -> None:
    from hybridctl.exceptions import SimulationDiverged

    previous = tmp_path / "previous"
    previous.mkdir()
    (previous / "metrics.json").write_text('{"previous": true}')

    def diverge(**kwargs):
        raise SimulationDiverged("blew up", time=0.01, step=100)

    monkeypatch.setattr(scenario, "run", diverge)
    for out in (previous, tmp_path / "new" / "deeper"):
        with pytest.raises(SimulationDiverged):
            run_scenario(scenario, out, replay=False, progress=False)
    assert sorted(p.name for p in previous.iterdir()) == ["metrics.json"]
    assert not (tmp_path / "new").exists(), "the folders made for the run were left behind"


def _drawn_slowly(seconds: float, path: Path) -> Path:
    """A figure whose drawing outlasts the rest of the run, whatever the machine's speed."""
    time.sleep(seconds)
    return path


def test_an_interrupted_write_leaves_a_marked_folder_and_no_partial_file(
    tmp_path: Path, scenario, monkeypatch
) -> None:
    def interrupted_while_writing(result, claims, path):
        Path(path).write_text('{"claims": [{"na')  # half a file, then Ctrl-C
        raise KeyboardInterrupt

    def figures_not_drawn_yet(scenario, result):  # a drawer is still drawing when Ctrl-C
        return [report.Figure("fig2_tool_path.png", functools.partial(_drawn_slowly, 60.0))]

    monkeypatch.setattr(report, "write_metrics", interrupted_while_writing)
    monkeypatch.setattr(report, "scenario_figures", figures_not_drawn_yet)
    with pytest.raises(KeyboardInterrupt) as caught:
        run_scenario(scenario, tmp_path, replay=False, progress=False)
    interrupt = caught.value
    assert isinstance(interrupt, outputs.RunInterrupted)
    assert [p.name for p in interrupt.written] == ["result.npz", "metadata.json"]
    assert str(interrupt).startswith("interrupted at t = 0.25 s; written to")
    assert "result.npz, metadata.json only" in str(interrupt)
    assert not (tmp_path / "metrics.json").exists(), "a truncated metrics.json was left"
    assert (tmp_path / outputs.INCOMPLETE_MARKER).is_file()
    assert not (tmp_path / outputs.LOCK_FILE).exists()
    assert _no_temporary_files(tmp_path) == []
    assert not multiprocessing.active_children(), "an output worker outlived the run"
    assert len(SimulationResult.load(tmp_path)) == 2501  # what was written is whole


def _failing_figure(path: Path) -> Path:
    raise ValueError("no data to show")


def test_drawers_started_before_the_folder_is_held_write_for_its_run(
    tmp_path: Path, scenario
) -> None:
    """Drawers forked before the run's folder was held (they inherit no claim) still stamp
    each figure with the run's id, so the run keeps them all; a figure that fails, or a
    drawer that dies, is an OutputError naming it."""
    from hybridctl.results.atomic_files import read_identity

    with outputs.FigureDrawers.started(2) as drawers:
        outcome = run_scenario(scenario, tmp_path / "a", replay=False, drawers=drawers)
        run_id = json.loads((tmp_path / "a" / "metadata.json").read_text())["run_id"]
        figures = [path for path in outcome.files if path.suffix == ".png"]
        assert [path.name for path in figures] == [
            "fig2_joint1_tracking.png", "fig3_force_tracking.png", "fig4_learned_torque.png"
        ]  # fmt: skip
        assert {read_identity(path) for path in figures} == {run_id}
        assert all(drawer.is_alive() for drawer in drawers.processes)  # theirs to end
    assert not any(drawer.is_alive() for drawer in drawers.processes)
    feeders = [thread for thread in threading.enumerate() if "QueueFeeder" in thread.name]
    assert feeders == []  # a thread left running would stop the next run's compile helper
    failing = [report.Figure("fig2_joint1_tracking.png", _failing_figure)]
    with outputs.FigureDrawers.started(1) as drawers, pytest.MonkeyPatch.context() as patch:
        patch.setattr(report, "scenario_figures", lambda scenario, result: failing)
        with pytest.raises(OutputError, match=r"fig2_joint1_tracking\.png .* no data to show"):
            run_scenario(scenario, tmp_path / "b", replay=False, drawers=drawers)
    with outputs.FigureDrawers.started(1) as drawers:
        drawers.processes[0].kill()
        drawers.processes[0].join()
        with pytest.raises(OutputError, match=r"worker process \d+ \(hybridctl-figures\) ended"):
            run_scenario(scenario, tmp_path / "c", replay=False, drawers=drawers)


def _slow_figure(markers: str, seconds: float, path: Path) -> Path:
    """A figure that says which process took it (a file ``taken-<pid>`` in ``markers``), then
    takes ``seconds`` to draw."""
    import matplotlib.pyplot as plt

    (Path(markers) / f"taken-{os.getpid()}").touch()
    time.sleep(seconds)
    plt.imsave(path, np.zeros((2, 2)))
    return path


def _taken_by(markers: Path, count: int) -> list[int]:
    """The pids of the processes that took the ``count`` figures (waits for them)."""
    deadline = time.monotonic() + 60
    while len(taken := list(markers.glob("taken-*"))) < count:
        assert time.monotonic() < deadline, "the drawers never took the figures"
        time.sleep(0.01)
    return sorted(int(path.name.removeprefix("taken-")) for path in taken)


def test_the_lead_drawer_forks_its_helpers_and_says_when_one_dies(
    tmp_path: Path, scenario, monkeypatch
) -> None:
    """Of two drawers, the second is forked by the first once that one has loaded pyplot (the
    lead's child, not the run's), and they draw two slow figures at once. A helper that dies
    with a figure is an OutputError of the run, said by the lead (the run cannot see it), not
    a wait for a figure that never comes."""
    psutil = pytest.importorskip("psutil")
    names = ("fig2_joint1_tracking.png", "fig3_force_tracking.png")
    for case in ("both draw", "the helper dies"):
        markers = tmp_path / case
        markers.mkdir()
        slow = [
            report.Figure(name, functools.partial(_slow_figure, str(markers), 3.0))
            for name in names
        ]
        monkeypatch.setattr(report, "scenario_figures", lambda scenario, result, slow=slow: slow)
        killed: list[int] = []
        with outputs.FigureDrawers.started(2) as drawers:
            lead = drawers.processes[0].pid

            def kill_the_helper(markers: Path = markers) -> None:
                helper = next(pid for pid in _taken_by(markers, 2) if pid != lead)
                assert psutil.Process(helper).ppid() == lead
                os.kill(helper, signal.SIGKILL)
                killed.append(helper)

            if case == "both draw":
                outcome = run_scenario(scenario, markers / "out", replay=False, drawers=drawers)
                (helper,) = [pid for pid in _taken_by(markers, 2) if pid != lead]
                assert psutil.Process(helper).ppid() == lead
                assert {path.name for path in outcome.files} >= set(names)
                continue
            killer = threading.Thread(target=kill_the_helper)
            killer.start()
            try:
                with pytest.raises(
                    OutputError, match=r"its drawer process (\d+) ended .* -9"
                ) as caught:
                    run_scenario(scenario, markers / "out", replay=False, drawers=drawers)
            finally:
                killer.join()
            assert str(killed[0]) in str(caught.value)


def test_an_interrupted_save_keeps_the_previous_pair(tmp_path: Path, scenario, monkeypatch) -> None:
    import hybridctl.results.result as result_module

    first = scenario.run(progress=False)
    first.save(tmp_path)
    second = paper_scenario(t_end=0.02).run(progress=False)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(result_module.json, "dumps", interrupted)
    with pytest.raises(KeyboardInterrupt):
        second.save(tmp_path)
    monkeypatch.undo()
    loaded = SimulationResult.load(tmp_path)
    assert len(loaded) == len(first)
    np.testing.assert_array_equal(loaded.q, first.q)
    assert loaded.metadata == json.loads(json.dumps(first.metadata, default=str))
    assert _no_temporary_files(tmp_path) == []


def test_an_interrupted_replay_leaves_no_partial_page(tmp_path: Path, monkeypatch) -> None:
    from hybridctl.scenarios.paper import paper_constraint
    from hybridctl.viewer import write_replay

    result = paper_scenario(t_end=0.02).run(progress=False)
    (tmp_path / "replay.html").write_text("<html>the previous replay</html>")
    original = Path.write_text

    def interrupted(self, data, *args, **kwargs):
        original(self, data[: len(data) // 2], *args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(Path, "write_text", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_replay(result, paper_constraint(), tmp_path / "replay.html")
    monkeypatch.undo()
    assert (tmp_path / "replay.html").read_text() == "<html>the previous replay</html>"
    assert _no_temporary_files(tmp_path) == []


HOLDER = textwrap.dedent(
    """
    import sys, time
    from hybridctl.results import outputs
    folder = outputs.OutputFolder(sys.argv[1])
    folder.acquire()
    print("held", flush=True)
    time.sleep(120)
    """
)


def test_a_second_run_into_a_held_folder_refuses_and_a_dead_holder_does_not_block(
    tmp_path: Path, scenario
) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        with pytest.raises(OutputError) as refused:
            run_scenario(scenario, tmp_path, replay=False, progress=False)
        message = str(refused.value)
        assert str(tmp_path) in message and f"pid {holder.pid}" in message
        assert not (tmp_path / "result.npz").exists()
    finally:
        holder.send_signal(signal.SIGKILL)  # a run killed outright: its lock file stays
        holder.wait(timeout=30)
    assert (tmp_path / outputs.LOCK_FILE).exists()
    started = time.monotonic()
    outcome = run_scenario(scenario, tmp_path, replay=False, progress=False)
    assert time.monotonic() - started < 120
    assert (tmp_path / "metrics.json").is_file() and outcome.files
    assert not (tmp_path / outputs.LOCK_FILE).exists()


def test_a_folder_is_held_by_one_output_folder_at_a_time_in_one_process(tmp_path: Path) -> None:
    with outputs.OutputFolder(tmp_path / "run") as first:
        assert (first.path / outputs.CLAIM_FILE).read_text().split()[1] == str(os.getpid())
        with pytest.raises(OutputError, match="in use by another run"):
            outputs.OutputFolder(tmp_path / "run").acquire()
    with outputs.OutputFolder(tmp_path / "run"):
        pass
    assert not (tmp_path / "run").exists()  # made for a run that wrote nothing, then removed


FORKING_HOLDER = textwrap.dedent(
    """
    import multiprocessing, sys, time
    from hybridctl.results import outputs
    outputs.OutputFolder(sys.argv[1]).acquire()
    child = multiprocessing.get_context("fork").Process(target=time.sleep, args=(120,))
    child.start()
    print(child.pid, flush=True)
    time.sleep(120)
    """
)


def test_the_lock_of_a_killed_run_is_not_kept_by_its_forked_children(tmp_path: Path) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", FORKING_HOLDER, str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert holder.stdout is not None
    child = int(holder.stdout.readline())
    try:
        holder.send_signal(signal.SIGKILL)  # its forked child (an output worker) lives on
        holder.wait(timeout=30)
        with outputs.OutputFolder(tmp_path):
            pass
    finally:
        os.kill(child, signal.SIGKILL)
