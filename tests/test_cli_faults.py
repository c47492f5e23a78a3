"""The command line under faults: damaged saved runs, and Ctrl-C during a run.

Each fault ends with one line on stderr, no traceback, a non-zero exit code (2 for an error of
the library, 130 for Ctrl-C) and no process left behind.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import with_ctrl_c
from test_outputs_load import DAMAGES, REPLAY_DAMAGES, damaged_copy

from hybridctl.cli import commands as cli
from hybridctl.results import outputs
from hybridctl.results.outputs import run_scenario
from hybridctl.scenarios.paper import paper_scenario

INTERRUPTED = re.compile(
    r"hybridctl: interrupted(?: at t = [0-9.e+-]+ s)?(?:; nothing written to (?P<out>.+))?"
)
"""The line Ctrl-C leaves on stderr when it stops a run before anything is written."""


def _hybridctl(*args: str) -> list[str]:
    return [sys.executable, "-m", "hybridctl", *args]


def _alive(process: Any) -> bool:
    import psutil

    try:
        return bool(process.is_running() and process.status() != psutil.STATUS_ZOMBIE)
    except psutil.NoSuchProcess:
        return False


def _runs_meshcat(process: Any) -> bool:
    import psutil

    try:
        return any("meshcat" in part for part in process.cmdline())
    except psutil.Error:
        return False


def _messages(stderr: str) -> list[str]:
    """stderr without the log's warnings (a rank-loss warning is expected in the paper's run)
    and a first run's notices that numba is compiling: those say how the run goes, and one may
    be printed before a Ctrl-C is handled (a loaded machine's suite saw the library kernels'
    notice, printed 2 s after their compilation starts, before a Ctrl-C sent 0.45 s after
    numba was loaded was handled)."""
    return [
        line
        for line in stderr.splitlines()
        if line
        and not line.startswith("WARNING ")
        and not line.startswith("hybridctl: numba is compiling")
    ]


# ------------------------------------------------------------------------- damaged saved runs
@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """0.25 s of the paper's case, saved."""
    directory = tmp_path_factory.mktemp("saved_run")
    paper_scenario(t_end=0.25).run(progress=False).save(directory)
    return directory


@pytest.mark.parametrize("case", [*DAMAGES, "log of NaN", *REPLAY_DAMAGES])
def test_replay_of_a_damaged_run_prints_one_line_and_exits_2(
    saved_run: Path, tmp_path: Path, case: str
) -> None:
    run, expected = damaged_copy(saved_run, tmp_path, case)
    completed = subprocess.run(
        _hybridctl("replay", str(run)), capture_output=True, text=True, timeout=300
    )
    assert "Traceback" not in completed.stderr, completed.stderr
    assert completed.returncode == 2, completed.stderr
    (line,) = _messages(completed.stderr)
    assert re.fullmatch("hybridctl: error: .*" + expected + ".*", line), line
    assert not (run / "replay.html").exists()


# --------------------------------------------------------------------------------- Ctrl-C
@pytest.fixture(scope="module")
def compiled_kernels(tmp_path_factory: pytest.TempPathFactory) -> None:
    """One short run first, so that numba's cache is filled and Ctrl-C lands in the runs."""
    out = tmp_path_factory.mktemp("warm_up")
    completed = subprocess.run(
        _hybridctl("paper", "--t-end", "0.25", "--no-replay", "-q", "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert completed.returncode == 0, completed.stderr


def _wait_for_library(pid: int, name: str, timeout: float = 60.0) -> None:
    """Wait until the process ``pid`` has mapped a shared library whose path holds ``name``."""
    maps, deadline = Path(f"/proc/{pid}/maps"), time.monotonic() + timeout
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError):
            if name in maps.read_text():
                return
        time.sleep(0.002)
    raise AssertionError(f"process {pid} did not load {name} in {timeout:g} s")


@pytest.mark.parametrize("seconds", [0.0, 0.15, 0.45, 0.9])
@pytest.mark.parametrize("script", [False, True], ids=["python-m", "script"])
def test_ctrl_c_while_the_command_starts_is_one_line_and_130(
    seconds: float, script: bool, tmp_path: Path
) -> None:
    """From the package's first line on, Ctrl-C during the imports and the set-up ends the
    command with one line. The package's first line takes Ctrl-C before numba is imported, so
    the signal is sent ``seconds`` after numba's library appears in the process (the
    interpreter's own start, before the package, is outside: ~25 ms here)."""
    command = [str(Path(sys.executable).parent / "hybridctl")] if script else _hybridctl()
    if script and not Path(command[0]).exists():
        pytest.skip("the hybridctl script is not installed beside this interpreter")
    process = subprocess.Popen(
        [*command, "run", "ur5-plane", "--t-end", "1", "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=with_ctrl_c,
    )
    try:
        _wait_for_library(process.pid, "numba")
        time.sleep(seconds)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=120)
    finally:
        process.kill()
    assert "Traceback" not in stderr, stderr
    assert process.returncode == 130, stderr
    (line,) = _messages(stderr)
    assert line == "hybridctl: interrupted while starting; nothing was written" or (
        INTERRUPTED.fullmatch(line) is not None
    ), line


def test_importing_the_library_leaves_ctrl_c_to_python() -> None:
    """Only the command's process takes Ctrl-C while it starts; a script's import does not."""
    code = "import signal, hybridctl; print(signal.getsignal(2) is signal.default_int_handler)"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, preexec_fn=with_ctrl_c
    )
    assert done.stdout.strip() == "True", done.stderr


@pytest.mark.parametrize(
    "command",
    [["paper"], ["run", "paper"], ["paper", "--view"]],
    ids=["paper", "run", "paper-view"],
)
def test_ctrl_c_prints_one_line_exits_130_and_leaves_no_process(
    command: list[str], tmp_path: Path, compiled_kernels: None
) -> None:
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "out"
    process = subprocess.Popen(
        _hybridctl(*command, "--t-end", "30", "--out", str(out)),  # still running at 1.5 s
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, BROWSER="true"),  # --view opens no browser
        preexec_fn=with_ctrl_c,
    )
    parent = psutil.Process(process.pid)
    seen: dict[int, Any] = {}
    claimed = out / outputs.CLAIM_FILE  # the run holds its folder: past its start
    started, deadline = None, time.monotonic() + 120
    while time.monotonic() < deadline:  # every process of the run, to check on them after
        try:
            seen.update((child.pid, child) for child in parent.children(recursive=True))
        except psutil.Error:
            break
        if started is None and claimed.exists():
            started = time.monotonic()
        if started is not None and time.monotonic() > started + 1.0:  # simulating by now
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    try:
        _, stderr = process.communicate(timeout=120)
    finally:
        process.kill()
    time.sleep(0.5)
    survivors = [child for child in seen.values() if _alive(child)]
    for child in survivors:
        child.kill()
    assert "Traceback" not in stderr, stderr
    assert process.returncode == 130, stderr
    (line,) = _messages(stderr)
    match = INTERRUPTED.fullmatch(line)
    assert match is not None, line
    if match["out"] is not None:
        assert match["out"] == str(out)
        assert not out.exists(), "the folder of a run that wrote nothing was left behind"
    assert not survivors, f"processes of the run survived it: {survivors}"


def test_an_interrupted_run_ends_its_workers_and_starts_no_server(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    psutil = pytest.importorskip("psutil")
    me = psutil.Process()
    scenario = paper_scenario(t_end=0.25)
    seen: dict[int, Any] = {}

    def interrupted_once_both_workers_run(**kwargs: Any) -> None:
        deadline = time.monotonic() + 60
        while len(seen) < 2:
            assert time.monotonic() < deadline, "the figure and replay workers did not start"
            seen.update((child.pid, child) for child in me.children(recursive=True))
            time.sleep(0.05)
        time.sleep(0.5)  # into their imports
        seen.update((child.pid, child) for child in me.children(recursive=True))
        raise KeyboardInterrupt

    monkeypatch.setattr(scenario, "run", interrupted_once_both_workers_run)
    with pytest.raises(KeyboardInterrupt) as caught:
        run_scenario(scenario, tmp_path / "out", progress=False)
    survivors = [child for child in seen.values() if _alive(child)]  # no grace period
    for child in survivors:
        child.kill()
    assert not survivors, f"left running: {survivors}"
    assert not any(_runs_meshcat(child) for child in seen.values())  # the replay needs none
    assert isinstance(caught.value, outputs.RunInterrupted)
    assert str(caught.value) == f"interrupted; nothing written to {tmp_path / 'out'}"
    assert not (tmp_path / "out").exists()


def test_a_ctrl_c_swallowed_by_compiled_code_still_stops_the_run(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    python_sigint_handler: None,
) -> None:
    scenario = paper_scenario(t_end=0.25)
    result = scenario.run(progress=False)

    def swallowing_callback() -> None:  # as llvmlite's, while numba compiles a kernel
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # interrupted here

    def run_with_a_swallowed_interrupt(**kwargs: Any) -> Any:
        ctypes.CFUNCTYPE(None)(swallowing_callback)()  # "Exception ignored on calling …"
        return result

    monkeypatch.setattr(scenario, "run", run_with_a_swallowed_interrupt)
    with pytest.raises(KeyboardInterrupt) as caught:
        run_scenario(scenario, tmp_path / "out", replay=False, progress=False)
    assert isinstance(caught.value, outputs.RunInterrupted)
    assert str(caught.value) == f"interrupted at t = 0.25 s; nothing written to {tmp_path / 'out'}"
    assert not (tmp_path / "out").exists()
    assert "Exception ignored" not in capsys.readouterr().err


def test_an_error_caused_by_a_swallowed_ctrl_c_is_an_interrupt_not_a_traceback(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    python_sigint_handler: None,
) -> None:
    """trimesh keeps a KeyboardInterrupt raised during its optional imports as a placeholder
    and then fails with a TypeError: Ctrl-C while `--view` imports the viewer. Such a failure
    after a Ctrl-C is the interrupt; the same failure without one stays a fault."""

    def import_that_swallows_ctrl_c(args: Any) -> int:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # interrupted here
        except BaseException:  # as trimesh does
            pass
        raise TypeError("unsupported operand type(s) for |: 'ExceptionWrapper' and 'NoneType'")

    monkeypatch.setattr(cli, "_cmd_robots", import_that_swallows_ctrl_c)
    assert cli.main(["robots"]) == 130
    assert capsys.readouterr().err == "hybridctl: interrupted\n"

    def plain_fault(args: Any) -> int:
        raise TypeError("a bug")

    monkeypatch.setattr(cli, "_cmd_robots", plain_fault)
    with pytest.raises(TypeError, match="a bug"):
        cli.main(["robots"])


def test_ctrl_c_exits_130_even_when_it_went_through_exec() -> None:
    # CPython marks a KeyboardInterrupt that went through exec() of a string (scipy's imports
    # run one) as unhandled, and would end the process by SIGINT instead of the code returned.
    script = textwrap.dedent(
        """
        import hybridctl.cli.commands as cli

        def interrupted(args):
            exec("raise KeyboardInterrupt")

        cli._cmd_robots = interrupted
        raise SystemExit(cli.main(["robots"]))
        """
    )
    completed = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert completed.stderr == "hybridctl: interrupted\n"
    assert completed.returncode == 130


def test_a_scenario_name_is_a_name_and_an_empty_out_is_refused(tmp_path, capsys):
    """A scenario named "../../x" would have written its run outside runs/, and `--out ""`
    into the current folder: both are refused in one line before anything runs."""
    from hybridctl.cli.commands import main
    from hybridctl.scenarios import SCENARIO_FILES

    text = (
        SCENARIO_FILES["ur5-plane"]
        .read_text()
        .replace('name = "ur5-plane"', 'name = "../../escaped"', 1)
    )
    assert 'name = "../../escaped"' in text
    scenario = tmp_path / "evil.toml"
    scenario.write_text(text)
    code = main(["run", str(scenario), "--t-end", "0.01"])
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and "name" in error and "runs/NAME" in error
    assert not (Path("runs") / ".." / ".." / "escaped").exists()  # where runs/NAME would be
    code = main(["run", "ur5-plane", "--t-end", "0.01", "--out", ""])
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and "--out is empty" in error


def test_verbose_shows_the_library_s_debug_lines_and_not_numba_s(tmp_path: Path) -> None:
    done = subprocess.run(
        _hybridctl("-v", "paper", "--t-end", "0.001", "--no-replay", "-q", "--out", str(tmp_path)),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "DEBUG hybridctl." in done.stderr or "DEBUG robots." in done.stderr
    assert "DEBUG numba" not in done.stderr


def test_the_output_workers_of_a_run_killed_outright_end_with_it(
    tmp_path: Path, compiled_kernels: None
) -> None:
    # an orphaned worker once wrote a killed run's replay into the next run's folder: the run
    # is killed once its result is saved, while its workers draw from it
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "out"
    process = subprocess.Popen(
        _hybridctl("paper", "--t-end", "20", "--out", str(out)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    parent = psutil.Process(process.pid)
    deadline = time.monotonic() + 120
    while not (out / "result.npz").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    workers = parent.children(recursive=True)  # the second drawer is the first's child
    assert len(parent.children()) == 2  # the figures' (first) drawer and the replay's worker
    process.kill()
    process.wait(timeout=30)
    _, alive = psutil.wait_procs(workers, timeout=5)
    for worker in alive:
        worker.kill()
    assert alive == []
    assert not (out / "replay.html").exists()


@pytest.mark.parametrize("options", [[], ["--no-replay"]])
def test_the_output_folder_is_held_and_the_drawers_start_before_the_scenario_is_built(
    tmp_path: Path, options: list[str]
) -> None:
    """The folder is claimed before the set-up (the reference's inverse kinematics) begins, so
    that of two runs into one folder the first started keeps it, however long its set-up; the
    figures' drawers start then too (their lead: one drawer beside the replay's worker, else two),
    and end with a set-up that fails."""
    out = tmp_path / "out"
    at_build: list[tuple[bool, list[str]]] = []

    class SetUpReached(Exception):
        pass

    def build() -> None:
        drawers = sorted(child.name for child in multiprocessing.active_children())
        at_build.append(((out / outputs.CLAIM_FILE).is_file(), drawers))
        raise SetUpReached

    arguments = cli.build_parser().parse_args(["run", "ur5-plane", "--out", str(out), *options])
    with pytest.raises(SetUpReached):
        cli._locked_run(str(out), build, arguments, None)
    assert at_build == [(True, ["hybridctl-figures"])]  # the lead, which forks the second
    assert not multiprocessing.active_children()


def test_of_two_runs_into_one_folder_the_second_is_refused(
    tmp_path: Path, compiled_kernels: None
) -> None:
    """A second run into a folder the first one holds is refused with one line, and the first
    one finishes. The second starts once the first has claimed the folder (its claim file), not
    after a fixed sleep, which a loaded machine can outlast while the first still imports."""
    out = tmp_path / "out"
    first = subprocess.Popen(
        _hybridctl("run", "ur5-plane", "--t-end", "0.3", "--no-replay", "-q", "--out", str(out)),
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not (out / outputs.CLAIM_FILE).is_file() and first.poll() is None:
        assert time.monotonic() < deadline, "the first run never claimed its folder"
        time.sleep(0.01)
    second = subprocess.run(
        _hybridctl("paper", "--t-end", "0.3", "--no-replay", "-q", "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=300,
    )
    _, first_errors = first.communicate(timeout=300)
    assert first.returncode == 0, first_errors
    assert second.returncode == 2 and "is in use by another run" in second.stderr


def test_the_shared_flags_are_one_set_and_the_papers_defaults_stay_its_own() -> None:
    """paper, run and compare take their case flags from one definition; paper's defaults
    (10 s at 1e-4 s, the rigid plant, the ideal sensor) do not become run's or compare's."""
    parser = cli.build_parser()
    paper = vars(parser.parse_args(["paper"]))
    run = vars(parser.parse_args(["run", "ur5-plane"]))
    compare = vars(parser.parse_args(["compare", "ur5-plane"]))
    case = ("t_end", "dt", "plant", "world")
    assert [paper[k] for k in case] == [10.0, 1e-4, "rigid", None]
    assert [run[k] for k in case] == [compare[k] for k in case] == [None] * 4
    outputs = ("controller", "sensor", "log_every", "view", "compare", "no_replay", "quiet")
    assert [paper[k] for k in outputs] == [None, "ideal", 1, False, False, False, False]
    assert [run[k] for k in outputs] == [None, None, 1, False, False, False, False]
    assert not set(outputs) & set(compare)
