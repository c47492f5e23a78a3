"""A saved run that is missing, truncated or corrupt is reported by name, not by a traceback.

``DAMAGES`` is shared with ``tests/test_cli_faults.py``, which runs ``hybridctl replay`` on the
same folders.
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hybridctl.exceptions import OutputError
from hybridctl.results.result import ARRAYS, SimulationResult


def _missing_folder(run: Path) -> Path:
    shutil.rmtree(run)
    return run


def _empty_folder(run: Path) -> Path:
    for path in run.iterdir():
        path.unlink()
    return run


def _truncated(name: str) -> Callable[[Path], Path]:
    def damage(run: Path) -> Path:
        data = (run / name).read_bytes()
        (run / name).write_bytes(data[: len(data) // 2])
        return run

    return damage


def _corrupted_arrays(run: Path) -> Path:
    data = bytearray((run / "result.npz").read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = b"\xff" * 64  # inside the stored arrays: their CRC fails
    (run / "result.npz").write_bytes(bytes(data))
    return run


def _foreign_arrays(run: Path) -> Path:
    with (run / "result.npz").open("wb") as stream:
        np.savez(stream, t=np.arange(3.0))
    return run


def _missing(name: str) -> Callable[[Path], Path]:
    def damage(run: Path) -> Path:
        (run / name).unlink()
        return run

    return damage


def _log_of_nan(run: Path) -> Path:
    result = SimulationResult.load(run)
    for name in ARRAYS:
        values = getattr(result, name)
        if name != "t" and values.dtype.kind == "f":
            values[...] = np.nan
    result.save(run)
    return run


DAMAGES: dict[str, tuple[Callable[[Path], Path], str, str]] = {
    # case: (damage, file the message names ("" for the folder), what it says)
    "missing folder": (_missing_folder, "", "does not exist"),
    "empty folder": (_empty_folder, "", "result.npz and metadata.json missing"),
    "truncated result.npz": (_truncated("result.npz"), "result.npz", "truncated or corrupt"),
    "corrupted result.npz": (_corrupted_arrays, "result.npz", "truncated or corrupt"),
    "result.npz of other arrays": (_foreign_arrays, "result.npz", "has no array q, v"),
    "missing metadata.json": (_missing("metadata.json"), "", "metadata.json missing"),
    "truncated metadata.json": (
        _truncated("metadata.json"),
        "metadata.json",
        "truncated or not JSON",
    ),
}
"""Damages that SimulationResult.load reports."""

NAN = (_log_of_nan, "result.npz", "cannot be replayed: q is not finite in 2501 of 2501 samples")
"""A log full of NaN (t kept): loadable, but the replay refuses it."""


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """0.25 s of the paper's case, saved."""
    from hybridctl.scenarios.paper import paper_scenario

    directory = tmp_path_factory.mktemp("saved_run")
    paper_scenario(t_end=0.25).run(progress=False).save(directory)
    return directory


def _incomplete(run: Path) -> Path:
    (run / "INCOMPLETE").write_text("a run stopped while writing its outputs\n")
    return run


def _edited_metadata(edit: Callable[[dict], None]) -> Callable[[Path], Path]:
    def damage(run: Path) -> Path:
        metadata = json.loads((run / "metadata.json").read_text())
        edit(metadata)
        (run / "metadata.json").write_text(json.dumps(metadata))
        return run

    return damage


def _second_surface(metadata: dict) -> None:
    surfaces = metadata["constraint"]["surfaces"]
    surfaces.append({"kind": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]})


REPLAY_DAMAGES: dict[str, tuple[Callable[[Path], Path], str, str]] = {
    "INCOMPLETE marker": (_incomplete, "", "holds an INCOMPLETE marker"),
    "metadata with another constraint": (
        _edited_metadata(_second_surface),
        "metadata.json",
        "does not describe the run's robot and constraint",
    ),
    "metadata with a negative dt": (
        _edited_metadata(lambda metadata: metadata.update(dt=-1.0)),
        "metadata.json",
        "dt = -1.0 is not a positive number",
    ),
}
"""Damages that SimulationResult.load leaves to the replay, which refuses them."""


def damaged_copy(saved_run: Path, tmp_path: Path, case: str) -> tuple[Path, str]:
    """A copy of the saved run with one damage, and the pattern of the message expected."""
    damage, name, says = NAN if case == "log of NaN" else REPLAY_DAMAGES.get(case) or DAMAGES[case]
    run = damage(Path(shutil.copytree(saved_run, tmp_path / "run")))
    named = run / name if name else run
    return run, re.escape(str(named)) + ".*" + re.escape(says)


@pytest.mark.parametrize("case", list(DAMAGES))
def test_load_names_the_file_and_what_is_wrong(saved_run: Path, tmp_path: Path, case) -> None:
    run, expected = damaged_copy(saved_run, tmp_path, case)
    with pytest.raises(OutputError, match=expected):
        SimulationResult.load(run)


def test_uneven_arrays_are_reported(saved_run: Path, tmp_path: Path) -> None:
    result = SimulationResult.load(saved_run)
    result.lam = result.lam[:-5]
    result.save(tmp_path)
    expected = r"one row per sample \(2501, as t\); not lam \(2496, 1\)"
    with pytest.raises(OutputError, match=expected):
        SimulationResult.load(tmp_path)


def test_replay_of_a_log_of_nan_is_refused_by_name(saved_run: Path, tmp_path: Path) -> None:
    from hybridctl.viewer import replay_directory

    run, expected = damaged_copy(saved_run, tmp_path, "log of NaN")
    assert not SimulationResult.load(run).is_finite()  # loadable: the files are whole
    with pytest.raises(OutputError, match=expected):
        replay_directory(run)
    assert not (run / "replay.html").exists()


def test_a_saved_run_loads_back_unchanged(saved_run: Path) -> None:
    result = SimulationResult.load(saved_run)
    assert len(result) == 2501 and result.metadata["scenario"] == "paper"


@pytest.mark.parametrize(
    ("target", "says"),
    [
        ("/dev/null", r"/dev/null is a special file, not a file"),
        ("folder", r"is a folder, not a file"),
        ("missing/deeper/replay.html", r"folder .*missing/deeper does not exist: create it first"),
    ],
)
def test_replay_refuses_an_output_that_is_not_a_file_it_may_write(
    saved_run: Path, tmp_path: Path, capsys, target: str, says: str
) -> None:
    """`replay --output` names a file: a device, a folder or a file in a folder that does not
    exist is refused in one line before anything is written, and nothing is created."""
    from hybridctl.cli.commands import main

    (tmp_path / "folder").mkdir()
    output = target if target.startswith("/") else str(tmp_path / target)
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(["replay", str(saved_run), "--output", output])
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and re.search(says, error)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert Path("/dev/null").is_char_device()


def test_replay_writes_a_named_file_in_an_existing_folder(saved_run: Path, tmp_path: Path) -> None:
    from hybridctl.cli.commands import main

    assert main(["replay", str(saved_run), "--output", str(tmp_path / "mine.html")]) == 0
    assert (tmp_path / "mine.html").stat().st_size > 10_000


def test_the_replay_refuses_a_log_and_metadata_of_two_different_arms(saved_run: Path) -> None:
    from conftest import load_arm

    from constraints import Plane, SurfaceConstraint
    from hybridctl.viewer.saved_run import metadata_mismatch

    result = SimulationResult.load(saved_run)  # the paper's 2-joint arm
    ur5 = SurfaceConstraint(load_arm("ur5"), Plane(point=[0.4, 0.1, 0.3], normal=[0, 0, 1]))
    assert metadata_mismatch(result, ur5) == (
        "the log's configuration has 2 columns, and robot 'ur5' has nq = 6"
    )
    assert metadata_mismatch(result, result.rebuild_constraint()) is None
