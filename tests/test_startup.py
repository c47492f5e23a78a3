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
