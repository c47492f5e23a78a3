"""A replay of a mesh-heavy robot stays under 10 MB and still shows the robot, framed.

Anymal with one leg moving (``robots.load("anymal", chain="LF_FOOT")``) draws 18 visual meshes from
7 COLLADA files of up to 125 000 triangles: its replay was 37.7 MB before the meshes were decimated
(:data:`~hybridctl.viewer.meshes.TRIANGLE_BUDGET`) and the files shared
(``python benchmarks/bench_replay.py --sizes`` prints the sizes of this and other arms).
"""

from __future__ import annotations

import base64
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import umsgpack
from test_viewer import ARTIFACTS, TIMEOUT_MS, _synthetic_result, browser  # noqa: F401
from test_viewer_readouts import _number, _wait_for_time

import robots
from constraints import Plane, SurfaceConstraint
from hybridctl.viewer import write_replay
from hybridctl.viewer.meshes import TRIANGLE_BUDGET
from hybridctl.viewer.static_page import SHARED_PLACEHOLDER

LIMIT = 10e6
"""Largest replay [bytes]."""


@pytest.fixture(scope="module")
def anymal_leg_replay(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, robots.Robot]:
    """Two seconds of anymal's front-left leg swinging, its foot on a plane, at 30 fps."""
    leg = robots.load("anymal", chain="LF_FOOT")
    q0 = leg.neutral()
    swing = np.linspace(0.0, 1.0, 61)[:, None] * np.array([0.3, -0.4, 0.6])[: leg.nq]
    constraint = SurfaceConstraint(leg, Plane(leg.frame_position(q0), [0.0, 0.0, 1.0]))
    result = _synthetic_result(q0 + swing, np.full((61, 1), -20.0), dt=1.0 / 30.0)
    path = write_replay(result, constraint, tmp_path_factory.mktemp("anymal") / "replay.html")
    return path, leg


def _set_objects(page: str) -> list[dict[str, Any]]:
    script = page.split("new MeshCat.Viewer", 1)[1]
    commands = [
        umsgpack.unpackb(base64.b64decode(text))
        for text in re.findall(r'"([A-Za-z0-9+/]{100,}={0,2})"', script)
    ]
    return [c for c in commands if c["type"] == "set_object"]


def test_the_anymal_leg_replay_is_small_and_holds_each_mesh_once(
    anymal_leg_replay: tuple[Path, robots.Robot],
) -> None:
    path, leg = anymal_leg_replay
    assert path.stat().st_size < LIMIT, f"{path.stat().st_size / 1e6:.1f} MB"
    robot_objects = [
        c for c in _set_objects(path.read_text()) if c["path"].startswith("/meshcat/robot/")
    ]
    geometries = [g for c in robot_objects for g in c["object"].get("geometries", [])]
    full = [g for g in geometries if g.get("name") != SHARED_PLACEHOLDER]
    shared = [g for g in geometries if g.get("name") == SHARED_PLACEHOLDER]
    files = {g.meshPath for g in leg.visual_model.geometryObjects if g.meshPath.endswith(".dae")}
    assert len(full) <= len(files) + 1  # each file's triangles once (+ the one box)
    assert len(shared) >= 8  # the thighs, hips, shanks and feet of the other legs
    assert {g["uuid"] for g in shared} <= {g["uuid"] for g in full}
    for geometry in full:
        index = geometry.get("data", {}).get("index")
        if index is not None:  # uint32 triangle indices, packed
            assert len(index["array"].data) // 12 <= TRIANGLE_BUDGET


FRAMING = """() => {
    const THREE = MeshCat.THREE, robot = viewer.scene_tree.children.meshcat.children.robot;
    let meshes = 0, empty = 0;
    robot.object.traverse((o) => {
        if (!o.isMesh) return;
        meshes += 1;
        const p = o.geometry.attributes.position;
        if (p === undefined || p.count === 0) empty += 1;
    });
    return {meshes: meshes, empty: empty};
}"""


@pytest.mark.browser
def test_the_anymal_leg_replay_shows_the_robot_whole_and_framed(
    browser: Any,  # noqa: F811 (the fixture)
    anymal_leg_replay: tuple[Path, robots.Robot],
) -> None:
    """Every mesh has its triangles (the shared ones too), and the robot, seen apart from the
    rest of the scene (the pixels that change when it is hidden), fills a good part of the view
    without touching its edges."""
    from io import BytesIO

    from PIL import Image

    path, leg = anymal_leg_replay
    page = browser.new_page(viewport={"width": 480, "height": 360})
    page.set_default_timeout(TIMEOUT_MS)
    try:
        page.goto(path.as_uri(), timeout=TIMEOUT_MS)
        page.wait_for_function(
            "() => typeof viewer !== 'undefined' && viewer.animator.duration > 0",
            timeout=TIMEOUT_MS,
        )
        page.evaluate(
            "() => { viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(1.0); }"
        )
        shown = _wait_for_time(page, 1.0)  # the readouts of the mesh-heavy robot's run
        ((force,),) = [shown["forces"]]
        assert _number(force["actual"]) == pytest.approx(-20.0)
        legend = shown["legend"]  # what is drawn: this synthetic run has no reference
        for name in ("robot", "surface", "followed trail", "contact force"):
            assert any(line.startswith(name) for line in legend), (name, legend)
        page.evaluate(
            "() => { viewer.gui.domElement.style.display = 'none';"
            " document.getElementById('hybridctl-overlay').style.display = 'none'; }"
        )
        counts = page.evaluate(FRAMING)
        assert counts["meshes"] >= len(leg.visual_model.geometryObjects) and not counts["empty"]

        def shot() -> np.ndarray:
            page.wait_for_function("() => !viewer.needs_render", timeout=TIMEOUT_MS)
            image = Image.open(BytesIO(page.screenshot())).convert("RGB")
            return np.asarray(image, dtype=float) / 255.0

        ARTIFACTS.mkdir(exist_ok=True)
        shown = shot()
        Image.fromarray((255 * shown).astype(np.uint8)).save(ARTIFACTS / "viewer-anymal-leg.png")
        page.evaluate(
            "() => { viewer.scene_tree.children.meshcat.children.robot.object.visible = false;"
            " viewer.set_dirty(); }"
        )
        robot = np.abs(shot() - shown).max(axis=2) > 0.1
    finally:
        page.close()
    height, width = robot.shape
    assert robot.mean() > 0.08, f"the robot covers {100 * robot.mean():.1f} % of the view"
    rows, columns = np.flatnonzero(robot.any(axis=1)), np.flatnonzero(robot.any(axis=0))
    assert rows[0] > 0 and rows[-1] < height - 1, "the robot is cut at the top or bottom"
    assert columns[0] > 0 and columns[-1] < width - 1, "the robot is cut at a side"
    middle = np.array([rows.mean(), columns.mean()]) / [height, width]
    assert np.abs(middle - 0.5).max() < 0.2, f"the robot is off centre: {middle.round(2)}"
