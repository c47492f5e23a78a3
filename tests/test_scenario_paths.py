"""A relative URDF path in a scenario file is taken relative to the file's folder."""

from __future__ import annotations

import shutil
from pathlib import Path

import robots
from hybridctl.scenarios import SCENARIO_FILES, load_spec


def test_a_relative_urdf_path_resolves_against_the_files_folder(tmp_path, monkeypatch):
    folder = tmp_path / "project"
    (folder / "models").mkdir(parents=True)
    source = Path(robots.__file__).parent / "paper_2link" / "paper_2link.urdf"
    shutil.copy(source, folder / "models" / "arm.urdf")
    text = (
        SCENARIO_FILES["ur5-plane"]
        .read_text()
        .replace('model = "ur5"', 'model = "models/arm.urdf"')
    )
    (folder / "scenario.toml").write_text(text)
    monkeypatch.chdir(tmp_path)  # another folder than the file's
    spec = load_spec(folder / "scenario.toml")
    assert Path(spec["robot"]["model"]) == folder / "models" / "arm.urdf"
    assert robots.load(spec["robot"]["model"]).nq == 2
