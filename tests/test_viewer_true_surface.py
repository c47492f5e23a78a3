"""The replay of a run in a world draws the true surface at its true place, the nominal one
beside it, and marks the tool by contact (tests/test_viewer.py has the browser's fixtures)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_viewer import READ_POSE, TIMEOUT_MS, browser, page  # noqa: F401 (fixtures)

from hybridctl.results.result import SimulationResult
from hybridctl.scenarios.paper import paper_scenario
from hybridctl.viewer import replay_constraints, replay_directory

OFFSET = 0.02
"""The true wall is 2 cm from the nominal one, along its normal +x [m]."""


@pytest.fixture(scope="module")
def moved_wall_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[SimulationResult, Path]:
    """0.1 s of the paper's case on a wall moved by OFFSET, saved with its plant.urdf."""
    from hybridctl.world import World

    folder = tmp_path_factory.mktemp("moved_wall")
    world = World.from_table({"surface": {"offset": OFFSET}})
    result = paper_scenario(t_end=0.1).run(progress=False, world=world, folder=folder)
    result.save(folder)
    return result, folder


def test_a_saved_world_run_is_replayed_on_its_true_arm_and_wall(moved_wall_run) -> None:
    _, folder = moved_wall_run
    loaded = SimulationResult.load(folder)
    drawn, nominal = replay_constraints(loaded, loaded.rebuild_constraint())
    assert drawn.robot.source == str(folder / "plant.urdf")
    assert drawn.surfaces[0].point[0] == pytest.approx(OFFSET)
    assert len(nominal) == 1 and nominal[0].point[0] == pytest.approx(0.0)
    # a run without a world draws the constraint it is given, and no nominal ghost
    plain = SimulationResult(**{**vars(loaded), "metadata": {"dt": loaded.dt}})
    assert replay_constraints(plain, drawn) == (drawn, ())


@pytest.mark.browser
def test_the_replay_shows_the_true_wall_at_its_place_and_the_tool_off_it(
    page: Any,  # noqa: F811 (the fixture)
    moved_wall_run: tuple[SimulationResult, Path],
) -> None:
    result, folder = moved_wall_run
    # the tool off the wall after the first frame (as a contact that let go would log it)
    in_contact = np.asarray(result.in_contact).copy()
    in_contact[len(in_contact) // 10 :] = False
    SimulationResult(**{**vars(result), "in_contact": in_contact}).save(folder)
    path = replay_directory(folder)
    page.goto(path.as_uri(), timeout=TIMEOUT_MS)
    page.wait_for_function(
        """() => typeof viewer !== 'undefined' && viewer.animator.duration > 0
            && viewer.scene_tree.children.meshcat.children.nominal_surfaces !== undefined
            && viewer.scene_tree.children.meshcat.children.tool !== undefined""",
        timeout=TIMEOUT_MS,
    )

    def pose(*names: str) -> np.ndarray:
        found = page.evaluate(READ_POSE, [["meshcat", *names]])
        assert found is not None, f"no node /meshcat/{'/'.join(names)}"
        return np.array(found["position"])

    def visible(*names: str) -> bool:
        return bool(
            page.evaluate(
                """(path) => { let n = viewer.scene_tree;
                    for (const p of path) n = n.children[p];
                    return n.object.visible; }""",
                ["meshcat", *names],
            )
        )

    true_wall, nominal_wall = pose("surfaces", "0"), pose("nominal_surfaces", "0")
    # both patches are drawn the same way about the same working area: OFFSET apart along x
    np.testing.assert_allclose(true_wall - nominal_wall, [OFFSET, 0.0, 0.0], atol=1e-6)
    seek = "(t) => { viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(t); }"
    duration = float(page.evaluate("() => viewer.animator.duration"))
    page.evaluate(seek, 0.0)
    assert visible("tool", "contact") and not visible("tool", "free")
    tool = pose("tool", "contact")
    assert tool[0] == pytest.approx(OFFSET, abs=1e-5)  # the tool on the true wall, x = OFFSET
    page.evaluate(seek, duration)
    assert visible("tool", "free") and not visible("tool", "contact")
