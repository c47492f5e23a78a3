"""The replay of a run on a surface that moves carries the surface with its motion, frame by
frame, in a real browser (tests/test_viewer.py has the browser's fixtures)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_viewer import READ_POSE, TIMEOUT_MS, browser, page  # noqa: F401 (fixtures)

from constraints.motion import Translation
from hybridctl.results.outputs import run_scenario
from hybridctl.scenarios import get_scenario
from hybridctl.viewer.replay import frame_schedule

T_END = 0.6
BELT = Translation([0.0, -0.1, 0.0], ramp=0.5)
"""The shipped conveyor's belt: from rest to 0.1 m/s along −y in 0.5 s."""


@pytest.fixture(scope="module")
def conveyor_replay(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    """The replay of 0.6 s of the shipped conveyor, and its run's times."""
    folder = tmp_path_factory.mktemp("conveyor")
    outcome = run_scenario(get_scenario("conveyor", t_end=T_END), folder, progress=False)
    return folder / "replay.html", outcome.result.t


@pytest.mark.browser
def test_the_replay_carries_the_belt_with_its_motion(
    page: Any,  # noqa: F811 (the fixture)
    conveyor_replay: Path,
) -> None:
    path, times = conveyor_replay
    page.goto(path.as_uri(), timeout=TIMEOUT_MS)
    page.wait_for_function(
        "() => typeof viewer !== 'undefined' && viewer.animator.duration > 0", timeout=TIMEOUT_MS
    )
    seek = "(t) => { viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(t); }"
    schedule = frame_schedule(times)  # the frames the animation shows, as write_replay chose
    last = len(schedule.indices) - 1
    belt, target = [], []
    for frame in (0, last // 2, last):
        page.evaluate(seek, frame / schedule.fps)
        t = float(times[schedule.indices[frame]])
        shown = np.array(page.evaluate(READ_POSE, [["meshcat", "surfaces", "0"]])["position"])
        np.testing.assert_allclose(shown, BELT.state(t).p, atol=1e-6)  # T(t) of that frame
        belt.append(shown)
        target.append(np.array(page.evaluate(READ_POSE, [["meshcat", "target"]])["position"]))
    assert belt[2][1] < -0.03  # it moved: 3.5 cm along −y by 0.6 s
    # the target rides the belt: it moved with it, give or take the circle's own arc on it
    assert np.linalg.norm((target[2] - target[0]) - (belt[2] - belt[0])) < 0.05
