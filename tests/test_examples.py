"""Every example script really runs (briefly) and writes its outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import robots

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(p for p in EXAMPLES.glob("*.py") if not p.name.startswith("_"))
ENVIRONMENT = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join([str(EXAMPLES.parent), os.environ.get("PYTHONPATH", "")]),
}
"""The examples import the packages the tests import (this repository's, whose compiled kernels
the other tests have cached), not an installed copy."""


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_every_example_has_a_one_line_docstring_and_the_common_options(script):
    text = script.read_text()
    assert text.startswith('"""') and "\n" not in text.split('"""')[1].strip(), script.name
    usage = subprocess.run(
        [sys.executable, str(script), "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=EXAMPLES,
        env=ENVIRONMENT,
    )
    assert usage.returncode == 0, usage.stderr
    assert "--duration" in usage.stdout and "--no-viewer" in usage.stdout


def test_there_is_an_example_per_scenario_and_one_from_a_urdf_path():
    assert {s.stem for s in SCRIPTS} >= {
        "paper_wall",
        "ur5_wipe_plane",
        "panda_sphere",
        "z1_cylinder",
        "custom_surface",
        "urdf_from_path",
    }


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_example_runs_briefly(script, tmp_path):
    arguments = [
        sys.executable,
        str(script),
        "--duration",
        "1.2",
        "--no-viewer",
        "--out",
        str(tmp_path),
    ]
    if script.stem == "urdf_from_path":
        arguments.insert(2, robots.load("ur5").source)
    completed = subprocess.run(
        arguments, capture_output=True, text=True, timeout=300, cwd=EXAMPLES, env=ENVIRONMENT
    )
    assert completed.returncode == 0, completed.stderr[-3000:]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["steps"] > 100
    assert all(
        claim["holds"] is not False
        for claim in metrics["claims"]
        if claim["name"] in ("finite", "dynamics residual", "finite through q1 = 0")
    )
