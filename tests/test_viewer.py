"""Meshcat viewer: replays opened offline in Chromium, a live session, the server, the geometry.

Browser tests (marked ``browser``) need Debian's ``/usr/bin/chromium`` and Playwright for Python;
without them they are skipped, unless ``HYBRIDCTL_REQUIRE_BROWSER=1``, which makes them fail.
They wait on conditions evaluated in the page (never on sleeps), with a timeout on everything, and
save screenshots to ``test-artifacts/`` at the root of the repository.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import with_ctrl_c

import robots
from constraints import ImplicitSurface, SurfaceConstraint
from hybridctl.exceptions import InvalidParameterError
from hybridctl.results.result import SimulationResult
from hybridctl.viewer import (
    LiveViewer,
    MeshcatServer,
    SceneStyle,
    ViewerStateError,
    frame_schedule,
    replay_directory,
    working_area,
    write_replay,
)
from hybridctl.viewer.geometry import (
    ContactForce,
    arrow_placements,
    contact_forces,
    implicit_surface_mesh,
    surface_geometry,
)
from hybridctl.viewer.replay import run_area
from robots.exceptions import HybridControlError

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]
TIMEOUT_MS = 20_000
"""Timeout of every browser operation [ms]."""
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"

LINK1_BLUE = (0.20, 0.45, 0.80)
LINK2_ORANGE = (0.90, 0.50, 0.15)
"""Colours of the paper arm's links in its URDF (what a screenshot of the arm must contain)."""


# ---------------------------------------------------------------------------------- fixtures
def _browser_unavailable(reason: str) -> None:
    if os.environ.get("HYBRIDCTL_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{reason}, and HYBRIDCTL_REQUIRE_BROWSER=1 requires the browser tests to run")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Headless Chromium driven by Playwright (a fresh temporary profile)."""
    if not CHROMIUM.exists():
        _browser_unavailable(f"{CHROMIUM} is missing (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _browser_unavailable("Playwright for Python is not installed (pip install playwright)")
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(
            executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, timeout=TIMEOUT_MS
        )
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    page = browser.new_page(viewport={"width": 800, "height": 600})
    page.set_default_timeout(TIMEOUT_MS)
    yield page
    page.close()


@pytest.fixture(scope="module")
def paper_arm() -> robots.Robot:
    return robots.load("paper_2link")


@pytest.fixture(scope="module")
def paper_wall() -> SurfaceConstraint:
    from hybridctl.scenarios.paper import paper_constraint

    return paper_constraint()


@pytest.fixture(scope="module")
def paper_run(
    paper_wall: SurfaceConstraint, tmp_path_factory: pytest.TempPathFactory
) -> tuple[SimulationResult, Path]:
    """0.3 s of the paper's case, saved to a folder (as `hybridctl paper` would)."""
    from hybridctl.scenarios.paper import paper_scenario

    result = paper_scenario(t_end=0.3).run(progress=False)
    directory = tmp_path_factory.mktemp("paper_run")
    result.save(directory)
    return result, directory


def _synthetic_result(q: np.ndarray, lam: np.ndarray, dt: float) -> SimulationResult:
    """A result with the given q and λ and zeros elsewhere (for drawing only)."""
    n = len(q)
    zeros = np.zeros_like(q)
    return SimulationResult(
        t=dt * np.arange(n),
        q=q,
        v=zeros,
        tau=zeros,
        lam=lam,
        lam_d=lam,
        q_d=np.full_like(q, np.nan),
        v_d=zeros,
        friction=zeros,
        disturbance=zeros,
        phi=np.zeros_like(lam),
        sigma_min=np.ones(n),
        rank_deficient=np.zeros(n, dtype=bool),
        contact_force=np.zeros((n, 3)),
        in_contact=np.ones(n, dtype=bool),
        impulse=np.zeros_like(lam),
        metadata={"dt": dt},
    )


# ------------------------------------------------------------------------------ page helpers
READ_POSE = """
([path]) => {
    let node = viewer.scene_tree;
    for (const name of path) {
        node = node.children[name];
        if (node === undefined) return null;
    }
    const root = viewer.scene_tree.children.meshcat.object;
    root.updateMatrixWorld(true);
    const p = node.object.getWorldPosition(new node.object.position.constructor());
    root.worldToLocal(p);
    return {position: [p.x, p.y, p.z], scale: node.object.scale.toArray()};
}
"""
"""Position of a meshcat node in the frame of the /meshcat root (the robot's world frame [m])."""

SCENE_CONTENTS = """
() => {
    if (typeof viewer === 'undefined') return null;
    if (viewer.scene_tree.children.meshcat === undefined) return null;
    const child = (path) => {
        let node = viewer.scene_tree.children.meshcat;
        for (const name of path) {
            if (node === undefined) return undefined;
            node = node.children[name];
        }
        return node;
    };
    const count = (path, type) => {
        const node = child(path);
        let n = 0;
        if (node !== undefined) node.object.traverse((o) => { if (o.type === type) n += 1; });
        return n;
    };
    return {
        robot_meshes: count(['robot', 'visuals'], 'Mesh'),
        surface_meshes: count(['surfaces'], 'Mesh'),
        arrow_meshes: count(['force'], 'Mesh'),
        target_meshes: count(['target'], 'Mesh'),
        trail_lines: count(['trail'], 'Line'),
        duration: viewer.animator.duration,
        connected: viewer.connection !== undefined && viewer.connection !== null
            && viewer.connection.readyState === 1,
    };
}
"""


def _wait_for_scene(page: Any, n_meshes: int, *, animated: bool) -> dict[str, Any]:
    condition = f"""() => {{
        const s = ({SCENE_CONTENTS})();
        return s !== null && s.robot_meshes >= {n_meshes} && s.surface_meshes >= 1
            && s.arrow_meshes >= 2 && {"s.duration > 0" if animated else "s.connected"};
    }}"""
    page.wait_for_function(condition, timeout=TIMEOUT_MS)
    return page.evaluate(SCENE_CONTENTS)


def _pose(page: Any, *path: str) -> dict[str, np.ndarray]:
    pose = page.evaluate(READ_POSE, [["meshcat", *path]])
    assert pose is not None, f"no node /meshcat/{'/'.join(path)} in the page"
    return {key: np.array(value) for key, value in pose.items()}


def _save_and_check_screenshot(page: Any, name: str) -> Path:
    """Screenshot once the scene is rendered; check that both links of the arm are in it."""
    from PIL import Image

    page.wait_for_function("() => !viewer.needs_render", timeout=TIMEOUT_MS)
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / name
    page.screenshot(path=str(path), timeout=TIMEOUT_MS)
    pixels = np.asarray(Image.open(path).convert("RGB"), dtype=float) / 255.0
    assert pixels.std() > 0.02, f"{path} is blank (uniform)"
    for color in (LINK1_BLUE, LINK2_ORANGE):
        # Shading scales a colour: compare chromaticities (colour / its largest channel).
        chroma = pixels / np.maximum(pixels.max(axis=2, keepdims=True), 1e-3)
        target = np.array(color) / max(color)
        close = (np.abs(chroma - target).max(axis=2) < 0.12) & (pixels.max(axis=2) > 0.25)
        assert close.sum() > 200, f"{path} shows no pixels of the arm's colour {color}"
    return path


# ------------------------------------------------------------------------- browser tests
@pytest.mark.browser
def test_replay_opens_offline_and_shows_the_logged_motion(
    page: Any,
    paper_run: tuple[SimulationResult, Path],
    paper_arm: robots.Robot,
    paper_wall: SurfaceConstraint,
) -> None:
    result, directory = paper_run
    path = replay_directory(directory)
    assert path == directory / "replay.html"
    requests: list[str] = []
    page.on("request", lambda request: requests.append(request.url))
    page.goto(path.as_uri(), timeout=TIMEOUT_MS)
    contents = _wait_for_scene(page, len(paper_arm.visual_model.geometryObjects), animated=True)
    assert contents["robot_meshes"] == len(paper_arm.visual_model.geometryObjects)
    assert contents["surface_meshes"] == 1 and contents["arrow_meshes"] == 2
    assert contents["target_meshes"] == 1 and contents["trail_lines"] > 1

    # The frames the animation shows, as write_replay chose them.
    schedule = frame_schedule(result.t)
    area = run_area(paper_wall, result)  # the run's q and q_d at those frames
    frames = (len(schedule.indices) // 3, 2 * len(schedule.indices) // 3)
    tips = []
    for frame in frames:
        time_shown = frame / schedule.fps
        page.evaluate(
            "(t) => { viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(t); }",
            time_shown,
        )
        k = schedule.sample_at(time_shown)
        q = result.q[k]
        tip = _pose(page, "robot", "visuals", "tip_0")["position"]
        elbow = _pose(page, "robot", "visuals", "link1_1")["position"]  # the mass at joint 2
        np.testing.assert_allclose(tip, paper_arm.frame_position(q, "tip"), atol=1e-4)
        np.testing.assert_allclose(elbow, paper_arm.frame_position(q, "link2"), atol=1e-4)
        contact = contact_forces(paper_wall, q, result.lam[k])[0]
        shaft, head = arrow_placements(contact, SceneStyle(), area)
        drawn_shaft, drawn_head = (
            _pose(page, "force", "0", "shaft"),
            _pose(page, "force", "0", "head"),
        )
        np.testing.assert_allclose(drawn_shaft["position"], shaft.position, atol=1e-4)
        np.testing.assert_allclose(drawn_shaft["scale"], shaft.scale, rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(drawn_head["position"], head.position, atol=1e-4)
        tips.append(tip)
    assert np.linalg.norm(tips[1] - tips[0]) > 0.05, "the two seeks show the same configuration"

    _save_and_check_screenshot(page, "viewer-replay.png")
    assert requests, "no request was recorded at all"
    remote = [url for url in requests if url.split(":", 1)[0] not in ("file", "data", "blob")]
    assert not remote, f"the replay made network requests: {remote}"


@pytest.mark.browser
def test_live_session_follows_display_and_leaves_no_process(
    page: Any, paper_arm: robots.Robot, paper_wall: SurfaceConstraint
) -> None:
    psutil = pytest.importorskip("psutil")
    q1, q2 = np.array([0.3, np.pi - 0.6]), np.array([-0.4, np.pi + 0.8])
    with LiveViewer() as live:
        pid = live.pid
        server = psutil.Process(pid)
        owned = [server, *server.children(recursive=True)]
        assert live.url.startswith("http://127.0.0.1:")
        live.show(paper_wall, q=np.array([q1, q2]))
        page.goto(live.url, timeout=TIMEOUT_MS)
        _wait_for_scene(page, len(paper_arm.visual_model.geometryObjects), animated=False)
        for q in (q1, q2):
            live.display(q, lam=np.array([8.0]), q_d=q)
            expected = paper_arm.frame_position(q, "tip")
            page.wait_for_function(
                f"""(e) => {{
                    const p = ({READ_POSE})([['meshcat', 'robot', 'visuals', 'tip_0']]).position;
                    return Math.hypot(p[0] - e[0], p[1] - e[1], p[2] - e[2]) < 1e-6;
                }}""",
                arg=expected.tolist(),
                timeout=TIMEOUT_MS,
            )
            np.testing.assert_allclose(
                _pose(page, "robot", "visuals", "tip_0")["position"], expected, atol=1e-9
            )
            np.testing.assert_allclose(
                _pose(page, "robot", "visuals", "link1_1")["position"],
                paper_arm.frame_position(q, "link2"),
                atol=1e-9,
            )
        _save_and_check_screenshot(page, "viewer-live.png")
    assert live.closed
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert not [p.pid for p in owned if p.is_running()], "a process of the viewer survived close()"

    def runs_meshcat(process: Any) -> bool:
        try:
            return any("meshcat" in part for part in process.cmdline())
        except psutil.Error:  # ended meanwhile, or a zombie
            return False

    leftovers = [p for p in psutil.Process().children(recursive=True) if runs_meshcat(p)]
    assert not leftovers, f"meshcat processes left: {leftovers}"


@pytest.mark.browser
def test_paper_view_shows_the_run_then_writes_its_replay_and_ends_on_ctrl_c(
    page: Any, paper_arm: robots.Robot, tmp_path: Path
) -> None:
    """``hybridctl paper --view``: the live page fills while the run goes on, the outputs
    (replay included) are written, and the live replay that follows ends on Ctrl-C (it plays
    until then by design), leaving no process."""
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "hybridctl", "paper", "--view", "--t-end", "0.5", "-q"]
    process = subprocess.Popen(
        [*command, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, BROWSER="true"),  # `true URL`: no browser of the user's opens
        preexec_fn=with_ctrl_c,
    )
    lines: queue.Queue[str] = queue.Queue()
    assert process.stdout is not None
    reader = threading.Thread(target=lambda: [lines.put(line) for line in process.stdout])
    reader.start()

    def next_line_with(text: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = lines.get(timeout=max(deadline - time.monotonic(), 0.01))
            except queue.Empty:
                pytest.fail(f"`{' '.join(command)}` printed no line with {text!r} in {timeout} s")
            if text in line:
                return line

    owned: list[Any] = []
    try:
        url = next_line_with("live viewer at", 120).split("live viewer at ")[1].split()[0]
        url = url.rstrip(":")
        assert url.startswith("http://127.0.0.1:")
        owned = psutil.Process(process.pid).children(recursive=True)
        page.goto(url, timeout=TIMEOUT_MS)
        meshes = len(paper_arm.visual_model.geometryObjects)
        assert _wait_for_scene(page, meshes, animated=False)["robot_meshes"] == meshes
        next_line_with("written to", 120)  # hung here, in the replay worker, before the fix
        owned += psutil.Process(process.pid).children(recursive=True)
        replay = out / "replay.html"
        assert replay.stat().st_size > 500_000 and "</html>" in replay.read_text()[-200:]
        assert not (out / "INCOMPLETE").exists()
        process.send_signal(signal.SIGINT)  # ends the live replay, as a person would
        _, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
        reader.join(timeout=10)
    assert "Traceback" not in stderr, stderr
    assert process.returncode == 0, stderr
    time.sleep(0.5)
    survivors = [p for p in owned if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    assert not survivors, f"processes of the command survived it: {survivors}"


# ------------------------------------------------------------------- server and live, no browser
def test_server_serves_on_loopback_only_by_default() -> None:
    psutil = pytest.importorskip("psutil")

    def listening(server: MeshcatServer) -> set[str]:
        connections = psutil.Process(server.pid).net_connections(kind="inet")
        return {c.laddr.ip for c in connections if c.status == psutil.CONN_LISTEN}

    with MeshcatServer() as server:
        assert listening(server) == {"127.0.0.1"}
    with MeshcatServer(loopback_only=False) as server:
        # as meshcat's own server: the web server listens on every interface.
        assert listening(server) - {"127.0.0.1"}
    assert not server.running


def _draw_in_a_fork(parent_server: MeshcatServer, results: Any) -> None:
    import meshcat.geometry as mg  # imported by hybridctl.viewer (which hides its warning)

    try:
        parent_server.close()  # a forked copy: must leave the parent's server alone
        with MeshcatServer(start_timeout=20.0, response_timeout=20.0) as server:
            server.connect()["probe"].set_object(mg.Box([0.1, 0.1, 0.1]))
        results.put("drawn")
    except BaseException as error:
        results.put(f"{type(error).__name__}: {error}")


def test_a_forked_child_draws_while_its_parent_holds_a_client() -> None:
    """The output workers of `--view`: forked once the live viewer's client exists. They used
    the parent's ZeroMQ context, and waited forever for their server's first answer."""
    import multiprocessing

    import meshcat.geometry as mg

    context = multiprocessing.get_context("fork")
    with MeshcatServer() as parent_server:
        parent_server.connect()  # ZeroMQ's context is in use in this process
        results = context.Queue()
        child = context.Process(target=_draw_in_a_fork, args=(parent_server, results))
        child.start()
        try:
            outcome = results.get(timeout=60)
        except queue.Empty:
            outcome = "the forked child did not answer within 60 s"
        finally:
            child.terminate()
            child.join(timeout=10)
        assert outcome == "drawn"
        assert parent_server.running
        parent_server.connect()["again"].set_object(mg.Sphere(0.1))


def test_server_ends_itself_when_its_client_is_killed(tmp_path: Path) -> None:
    script = textwrap.dedent(
        """
        import os, signal, sys
        from hybridctl.viewer import MeshcatServer
        server = MeshcatServer()
        sys.stdout.write(f"{server.pid}\\n")
        sys.stdout.flush()
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    child = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=30, env=env
    )
    pid = int(child.stdout.split()[0])
    psutil = pytest.importorskip("psutil")
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return  # ended, waiting to be reaped by whoever adopted it
        except psutil.NoSuchProcess:
            return
        time.sleep(0.05)
    os.kill(pid, 9)
    pytest.fail(f"the orphaned meshcat server {pid} was still running 5 s after its client died")


def test_live_viewer_states_and_play(
    paper_run: tuple[SimulationResult, Path], paper_wall: SurfaceConstraint
) -> None:
    result, _ = paper_run
    with LiveViewer() as live:
        with pytest.raises(ViewerStateError, match="show"):
            live.display(np.zeros(2))
        live.show(paper_wall)
        with pytest.raises(InvalidParameterError):
            live.play(result, realtime_factor=0.0)
        started = time.perf_counter()
        shown = live.play(result, realtime_factor=3.0)
        elapsed = time.perf_counter() - started
        assert 1 <= shown <= len(frame_schedule(result.t).indices)
        assert elapsed >= 0.8 * (len(frame_schedule(result.t).indices) - 1) / 30 / 3.0
    with pytest.raises(ViewerStateError, match="closed"):
        live.show(paper_wall)


def test_follow_shows_a_running_simulation_at_the_chosen_pace(
    paper_wall: SurfaceConstraint,
) -> None:
    from hybridctl.scenarios.paper import paper_scenario
    from hybridctl.simulation import simulate

    scenario = paper_scenario(t_end=0.2)
    shown: list[np.ndarray] = []
    with LiveViewer() as live:
        live.show(paper_wall)
        with pytest.raises(InvalidParameterError, match="fps"):
            live.follow(fps=0.0)
        display = live.display
        live.display = lambda q, lam=None, q_d=None, **readout: (
            shown.append(q.copy()),
            display(q, lam, q_d, **readout),
        )
        started = time.perf_counter()
        result = simulate(
            scenario.plant,
            scenario.controller,
            scenario.q0,
            t_end=0.2,
            dt=1e-4,
            observer=live.follow(realtime_factor=1.0, fps=50.0),
        )
        elapsed = time.perf_counter() - started
    assert 8 <= len(shown) <= 11  # 50 frames per simulated second over 0.2 s
    assert elapsed >= 0.18  # held back to real time
    logged = {tuple(q) for q in result.q}
    assert all(tuple(q) in logged for q in shown)  # the states the simulation reached


def test_replay_of_an_implicit_surface_is_small(paper_arm: robots.Robot, tmp_path: Path) -> None:
    wavy = ImplicitSurface(
        lambda x: float(x[0] - 0.1 * np.sin(3.0 * x[1])),
        name="wavy wall",
        bounds=((-0.3, -1.0, -0.3), (0.3, 1.0, 0.3)),
    )
    constraint = SurfaceConstraint(paper_arm, wavy)
    q1 = np.linspace(-0.5, 0.5, 201)
    result = _synthetic_result(
        np.column_stack([q1, np.pi - 2 * q1]), 10 * np.sin(q1)[:, None], 0.01
    )
    path = write_replay(result, constraint, tmp_path / "wavy.html", fps=10)
    assert 0.5e6 < path.stat().st_size < 3e6


# ------------------------------------------------------------------------------- geometry
def test_frame_schedule_respects_fps_and_max_frames() -> None:
    t = 1e-3 * np.arange(10_001)
    schedule = frame_schedule(t, fps=30)
    assert schedule.fps <= 30 and schedule.stride == 34
    np.testing.assert_array_equal(np.diff(schedule.indices), 34)
    assert schedule.sample_at(2.0) == round(2.0 * schedule.fps) * 34
    assert len(frame_schedule(t, fps=30, max_frames=100).indices) <= 100
    with pytest.raises(InvalidParameterError):
        frame_schedule(t, fps=0.0)


def test_implicit_mesh_lies_on_the_surface_and_faces_outwards() -> None:
    radius = 0.5
    ball = ImplicitSurface(lambda x: float(x @ x - radius**2))
    vertices, faces = implicit_surface_mesh(ball, (np.full(3, -0.7), np.full(3, 0.7)), 20)
    assert len(faces) > 500
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), radius, atol=0.01)
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    normals = np.cross(b - a, c - a)
    assert (np.einsum("ij,ij->i", normals, (a + b + c) / 3) > 0).all()


def test_surface_shapes_are_oriented_and_laid_away_from_the_arm(
    paper_wall: SurfaceConstraint,
) -> None:
    from constraints import Cylinder

    area = working_area(paper_wall, np.array([[0.3, np.pi - 0.6]]))
    assert area.approach[0] > 0  # the elbow is on the +x side of the wall
    style = SceneStyle()
    wall = surface_geometry(paper_wall.surfaces[0], area, style).placement
    np.testing.assert_allclose(wall.rotation[:, 2], [1.0, 0.0, 0.0], atol=1e-12)
    assert wall.position[0] == pytest.approx(-0.5 * style.plane_thickness)
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    tube = surface_geometry(Cylinder([0, 0, 0], axis, 0.1), area, style).placement
    np.testing.assert_allclose(tube.rotation[:, 1], axis, atol=1e-12)  # meshcat's y is the axis


def test_force_arrow_shows_minus_lambda_gradient_clipped(paper_wall: SurfaceConstraint) -> None:
    q = np.array([0.3, np.pi - 0.6])
    area = working_area(paper_wall, q)
    style = SceneStyle(force_scale=25.0, force_max_length=0.3)
    (contact,) = contact_forces(paper_wall, q, np.array([5.0]))
    np.testing.assert_allclose(contact.force, [-5.0, 0.0, 0.0])  # −λ ∇φ with ∇φ = +x
    shaft, head = arrow_placements(contact, style, area)
    assert head.position[0] < shaft.position[0] < contact.point[0]
    tip = head.position[0] - 0.5 * head.scale[1]
    assert contact.point[0] - tip == pytest.approx(5.0 / 25.0)
    spike = ContactForce(contact.point, np.array([4e6, 0.0, 0.0]))
    shaft, head = arrow_placements(spike, style, area)
    assert head.position[0] + 0.5 * head.scale[1] - contact.point[0] == pytest.approx(0.3)


def test_style_validation_raises_library_errors() -> None:
    with pytest.raises(InvalidParameterError):
        SceneStyle(force_scale=0.0)
    with pytest.raises(HybridControlError):
        SceneStyle(surface_opacity=1.5)
    with pytest.raises(InvalidParameterError):
        SceneStyle(view_direction=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("arm", ["ur5", "ur3"])
def test_a_ur_arm_s_collada_meshes_are_read_whole_where_its_stl_collision_meshes_are(arm):
    """Each visual .dae of the UR's links (nodes with their own transforms, drawn apart by
    three.js's ColladaLoader) is read by hybridctl.viewer.meshes with its nodes applied: its
    bounding box is that of the link's STL collision mesh, in the same frame, to 2 mm."""
    import trimesh

    from hybridctl.viewer.meshes import collada_mesh

    robot = robots.load(arm)
    meshes = [g.meshPath for g in robot.visual_model.geometryObjects if g.meshPath.endswith(".dae")]
    assert len(meshes) == 7
    for path in meshes:
        drawn = collada_mesh(path)
        vertices = getattr(drawn, "geometry", drawn).vertices
        collision = trimesh.load(
            path.replace("/visual/", "/collision/")[:-4] + ".stl", force="mesh"
        )
        np.testing.assert_allclose(
            np.array([vertices.min(axis=0), vertices.max(axis=0)]), collision.bounds, atol=2e-3,
            err_msg=path,
        )  # fmt: skip
