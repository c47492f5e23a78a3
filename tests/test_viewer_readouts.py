"""What a person reads over the view, replay and live: the time, the forces, the legend; and the
live view framed as the replay.

The browser tests read the overlay's DOM text (:mod:`hybridctl.viewer.overlay`) and compare it
with the run's logged t, λ and λ_d; the live camera is read in the page and compared with the
camera of the run's replay.
"""

from __future__ import annotations

import re
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_viewer import TIMEOUT_MS, browser  # noqa: F401 (a fixture)

from hybridctl.results.result import SimulationResult
from hybridctl.viewer import LiveViewer, MeshcatServer, frame_schedule, write_replay
from hybridctl.viewer.overlay import READOUT_PATH, STATE_PROPERTY

LEGEND = (
    "robot",
    "surface (plane)",
    "desired path",
    "followed trail",
    "target",
    "contact force",
)
"""What the legend of a run on a plane names (the start of each of its lines)."""

READ_OVERLAY = """() => {
    const rows = [...document.querySelectorAll("#hybridctl-forces .force")];
    return {
        time: document.getElementById("hybridctl-time").textContent,
        forces: rows.map((row) => ({
            name: row.querySelector(".name").textContent,
            actual: row.querySelector(".actual").textContent,
            desired: row.querySelector(".desired").textContent,
        })),
        legend: [...document.querySelectorAll("#hybridctl-legend .entry")].map(
            (entry) => entry.textContent),
    };
}"""

READ_CAMERA = """() => {
    const THREE = MeshCat.THREE, root = viewer.scene_tree.children.meshcat.object;
    root.updateMatrixWorld(true);
    viewer.camera.updateMatrixWorld(true);
    const position = root.worldToLocal(viewer.camera.getWorldPosition(new THREE.Vector3()));
    const target = root.worldToLocal(viewer.controls.target.clone());
    return {position: position.toArray(), target: target.toArray(), fov: viewer.camera.fov};
}"""
"""The camera's position and aim in the robot's world frame (that of ``/meshcat``) [m], and its
vertical field of view [deg]."""


@pytest.fixture(scope="module")
def paper_case() -> tuple[Any, SimulationResult]:
    """The paper's scenario over 0.3 s and its run."""
    from hybridctl.scenarios.paper import paper_scenario

    scenario = paper_scenario(t_end=0.3)
    return scenario, scenario.run(progress=False)


def _new_page(browser: Any) -> Any:  # noqa: F811
    page = browser.new_page(viewport={"width": 480, "height": 360})
    page.set_default_timeout(TIMEOUT_MS)
    return page


def _number(text: str) -> float:
    return float(text.replace("−", "-"))


def _camera(page: Any) -> dict[str, np.ndarray]:
    return {key: np.array(value) for key, value in page.evaluate(READ_CAMERA).items()}


def _wait_for_time(page: Any, t: float) -> dict[str, Any]:
    page.wait_for_function(
        "(t) => document.getElementById('hybridctl-time').textContent === t",
        arg=f"{t:.3f}",
        timeout=TIMEOUT_MS,
    )
    return page.evaluate(READ_OVERLAY)  # type: ignore[no-any-return]


def _check_legend(shown: list[str]) -> None:
    for name in LEGEND:
        assert any(line.startswith(name) for line in shown), f"no {name!r} in {shown}"


@pytest.mark.browser
def test_the_replay_reads_the_run_s_time_and_forces_at_the_time_shown(
    browser: Any,  # noqa: F811 (the fixture)
    paper_case: tuple[Any, SimulationResult],
    tmp_path: Path,
) -> None:
    scenario, result = paper_case
    path = write_replay(result, scenario.constraint, tmp_path / "replay.html")
    page = _new_page(browser)
    try:
        page.goto(path.as_uri(), timeout=TIMEOUT_MS)
        page.wait_for_function(
            "() => typeof viewer !== 'undefined' && viewer.animator.duration > 0"
            " && document.querySelectorAll('#hybridctl-legend .entry').length > 0",
            timeout=TIMEOUT_MS,
        )
        schedule = frame_schedule(result.t)
        shown_times = []
        for frame in (len(schedule.indices) // 3, 2 * len(schedule.indices) // 3):
            t = frame / schedule.fps + 0.2 / schedule.fps  # between frames: the nearest one
            page.evaluate(
                "(t) => { viewer.animator.play(); viewer.animator.pause();"
                " viewer.animator.seek(t); }",
                t,
            )
            k = schedule.sample_at(t)
            shown = _wait_for_time(page, float(result.t[k]))
            (force,) = shown["forces"]
            assert force["name"] == "λ1 (plane)"
            assert _number(force["actual"]) == pytest.approx(result.lam[k, 0], abs=0.006)
            assert _number(force["desired"]) == pytest.approx(result.lam_d[k, 0], abs=0.006)
            shown_times.append(_number(shown["time"]))
        assert shown_times[1] - shown_times[0] > 0.05
        _check_legend(page.evaluate(READ_OVERLAY)["legend"])
    finally:
        page.close()


@pytest.mark.browser
def test_the_live_view_reads_the_run_as_it_goes_and_frames_it_as_the_replay(
    browser: Any,  # noqa: F811 (the fixture)
    paper_case: tuple[Any, SimulationResult],
    tmp_path: Path,
) -> None:
    """``show_scenario`` then ``follow`` (what ``hybridctl run --view`` does): the readout shows
    the last state displayed, with the reference's λ_d, and the camera is the replay's within
    the tracking error; ``play`` of the run then sets exactly the replay's camera."""
    scenario, _ = paper_case
    page = _new_page(browser)
    try:
        with LiveViewer() as live:
            live.show_scenario(scenario)
            page.goto(live.url, timeout=TIMEOUT_MS)
            page.wait_for_function(
                "() => typeof viewer !== 'undefined' && viewer.connection.readyState === 1"
                " && document.querySelectorAll('#hybridctl-legend .entry').length > 0",
                timeout=TIMEOUT_MS,
            )
            before = _camera(page)
            shown: list[dict[str, Any]] = []
            display = live.display

            def record(q: np.ndarray, lam: Any = None, q_d: Any = None, **readout: Any) -> None:
                shown.append({"lam": np.copy(lam), **readout})
                display(q, lam, q_d, **readout)

            live.display = record  # type: ignore[method-assign]
            result = scenario.run(progress=False, observer=live.follow(realtime_factor=20.0))
            live.display = display  # type: ignore[method-assign]
            last = shown[-1]
            overlay = _wait_for_time(page, last["t"])
            (force,) = overlay["forces"]
            assert _number(force["actual"]) == pytest.approx(last["lam"][0], abs=0.006)
            desired = np.interp(last["t"], result.t, result.lam_d[:, 0])  # the reference's
            assert _number(force["desired"]) == pytest.approx(desired, abs=0.006)
            _check_legend(overlay["legend"])

            live.play(result, realtime_factor=20.0)
            frames = frame_schedule(result.t, max_frames=len(result.t)).indices
            _wait_for_time(page, float(result.t[frames[-1]]))
            after = _camera(page)
        replay = write_replay(result, scenario.constraint, tmp_path / "replay.html")
        page.goto(replay.as_uri(), timeout=TIMEOUT_MS)
        page.wait_for_function(
            "() => typeof viewer !== 'undefined' && viewer.animator.duration > 0",
            timeout=TIMEOUT_MS,
        )
        replayed = _camera(page)
    finally:
        page.close()
    for key in ("position", "target", "fov"):
        np.testing.assert_allclose(after[key], replayed[key], atol=1e-6, err_msg=key)
    distance = float(np.linalg.norm(replayed["position"] - replayed["target"]))
    for key in ("position", "target"):
        gap = float(np.linalg.norm(before[key] - replayed[key]))
        print(f"before the run, the live camera's {key} is {gap:.4f} m from the replay's")
        assert gap < 0.05 * distance, f"{key}: {gap:.3f} m from the replay's ({distance:.2f} m)"


def test_the_plan_of_a_scenario_is_its_run_s_reference_at_the_replay_s_frames(
    paper_case: tuple[Any, SimulationResult],
) -> None:
    from hybridctl.viewer.live import run_plan

    scenario, result = paper_case
    plan = run_plan(scenario)
    rows = np.searchsorted(result.t, plan.t)
    np.testing.assert_allclose(result.t[rows], plan.t, atol=1e-12)
    assert set(frame_schedule(result.t).indices) <= set(rows)
    np.testing.assert_allclose(plan.q_d, result.q_d[rows], atol=1e-12)
    np.testing.assert_allclose(plan.lam_d, result.lam_d[rows], atol=1e-12)
    t = 0.5 * (plan.t[3] + plan.t[4])
    q_d, lam_d = plan.at(t)
    np.testing.assert_allclose(lam_d, 0.5 * (plan.lam_d[3] + plan.lam_d[4]), atol=1e-12)
    assert any(np.array_equal(q_d, plan.q_d[k]) for k in (3, 4))


def test_the_live_server_serves_the_overlay_and_keeps_one_value_per_property() -> None:
    with MeshcatServer() as server:
        with urllib.request.urlopen(server.web_url, timeout=10) as answer:
            page = answer.read().decode("utf-8")
        assert "hybridctl-overlay" in page and "main.min.js" in page
        vis = server.connect()
        for k in range(50):
            vis[READOUT_PATH].set_property(STATE_PROPERTY, {"t": 0.01 * k})
            vis["box"].set_property("visible", k % 2 == 0)
        started = time.perf_counter()
        scene = vis.static_html()
    assert time.perf_counter() - started < 5.0
    commands = re.findall(r"octet-binary;base64,([A-Za-z0-9+/=]+)", scene)
    import base64

    import umsgpack

    properties = [umsgpack.unpackb(base64.b64decode(c)) for c in commands]
    properties = [p for p in properties if p["type"] == "set_property"]
    states = [p for p in properties if p["property"] == STATE_PROPERTY]
    assert [p["value"]["t"] for p in states] == [pytest.approx(0.49)]
    assert [p["value"] for p in properties if p["property"] == "visible"] == [False]
