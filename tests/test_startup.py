"""What a run of the paper's case loads before it simulates: nothing it does not use.

``hybridctl.world`` (the world's specs), the scenario files' schema, matplotlib and meshcat are
slow to import (``python -X importtime``); the main process of ``hybridctl paper`` needs none of
them (the figures and the replay are drawn by worker processes). pydantic it does need: the
laws' gains are checked by the one validation system (:mod:`hybridctl.validation`), 0.07 s.
"""

from __future__ import annotations

import subprocess
import sys

NOT_LOADED = ("hybridctl.world", "hybridctl.scenarios.spec", "scipy.stats", "matplotlib", "meshcat")

PROGRAM = f"""
import sys
import hybridctl.cli.commands, hybridctl.results.outputs
from hybridctl.scenarios import get_scenario
get_scenario("paper", t_end=0.01).run(progress=False)
print(",".join(name for name in {NOT_LOADED!r} if name in sys.modules))
"""


def test_the_paper_run_loads_neither_the_world_nor_the_drawing_libraries() -> None:
    completed = subprocess.run(
        [sys.executable, "-c", PROGRAM], capture_output=True, text=True, timeout=600
    )
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip() == "", f"loaded: {completed.stdout.strip()}"


def test_a_world_is_still_loaded_where_one_is_named() -> None:
    program = (
        "import sys\n"
        "from hybridctl.scenarios import build_scenario, load_spec, SCENARIO_FILES\n"
        "load_spec(SCENARIO_FILES['ur5-plane'])\n"
        "print('hybridctl.world' in sys.modules)\n"
    )
    completed = subprocess.run(
        [sys.executable, "-c", program], capture_output=True, text=True, timeout=600
    )
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip() == "True"


def test_a_saved_run_that_cannot_be_replayed_is_refused_before_the_viewer_is_imported(
    tmp_path,
) -> None:
    """``hybridctl replay`` of a damaged folder says so at once: the saved run is checked
    before meshcat, Pinocchio's visualizers and trimesh (most of a second) are imported."""
    (tmp_path / "result.npz").write_bytes(b"not an archive")
    (tmp_path / "metadata.json").write_text("{}")
    drawing = ("meshcat", "trimesh", "pinocchio.visualize", "hybridctl.viewer.scene")
    program = (
        "import sys\n"
        "from hybridctl.cli.commands import main\n"
        f"code = main(['replay', {str(tmp_path)!r}])\n"
        f"print(code, ','.join(name for name in {drawing!r} if name in sys.modules))\n"
    )
    completed = subprocess.run(
        [sys.executable, "-c", program], capture_output=True, text=True, timeout=600
    )
    assert completed.stdout.split() == ["2"], (completed.stdout, completed.stderr)
    assert "hybridctl: error:" in completed.stderr and completed.stderr.count("\n") == 1
