"""A live Meshcat view that owns its server process.

>>> with LiveViewer() as viewer:                          # doctest: +SKIP
...     viewer.show(constraint)
...     viewer.open_browser()
...     viewer.play(result, realtime_factor=0.5)          # half speed

The viewer prints nothing (it logs to ``hybridctl.viewer``); :attr:`LiveViewer.url` is the page to
open. :meth:`LiveViewer.close` (also run by ``with`` and at interpreter exit) ends the server.

The page shows what a replay shows (:func:`~hybridctl.viewer.write_replay`), framed by the same
code: the time and each constraint's actual and desired force over the view, and a legend
(:mod:`hybridctl.viewer.overlay`, in the page the server serves). Following a run
(:meth:`LiveViewer.show_scenario`, then :meth:`LiveViewer.follow` as the simulation's observer),
the camera frames q0 and the reference's desired configurations at the replay's frames, and the
desired path and forces are the reference's; playing a run (:meth:`LiveViewer.play`) frames it
exactly as its replay does (:func:`~hybridctl.viewer.replay.run_area`).
"""

from __future__ import annotations

import atexit
import logging
import time
import webbrowser
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Any, NamedTuple

import numpy as np

from constraints import Constraint, Surface
from hybridctl.exceptions import InvalidParameterError
from hybridctl.results.result import SimulationResult
from hybridctl.viewer.exceptions import ViewerError, ViewerStateError
from hybridctl.viewer.framing import WorkingArea, framed_configurations, working_area
from hybridctl.viewer.overlay import bar_scale, send_setup, send_state
from hybridctl.viewer.replay import (
    DEFAULT_FPS,
    frame_schedule,
    replay_constraints,
    run_area,
    trail_samples,
)
from hybridctl.viewer.scene import ConstraintScene
from hybridctl.viewer.server import MeshcatServer, translate_timeouts
from hybridctl.viewer.style import SceneStyle
from robots import Robot

__all__ = ["LiveViewer", "RunPlan", "run_plan"]

logger = logging.getLogger(__name__)


def _same_area(a: WorkingArea | None, b: WorkingArea) -> bool:
    return (
        a is not None
        and bool(np.allclose(a.center, b.center, atol=1e-6))
        and abs(a.radius - b.radius) < 1e-6
    )


class RunPlan(NamedTuple):
    """What a run is to do, known before it starts: its reference on a grid of times."""

    t: np.ndarray
    """Times (P,) [s], increasing."""
    q_d: np.ndarray
    """Desired configurations (P, nq) [rad]; NaN rows where the reference gives none."""
    lam_d: np.ndarray
    """Desired constraint forces (P, m) [N]."""

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_d at the grid time nearest to t, λ_d (m,) interpolated linearly at t)."""
        nearest = int(np.argmin(np.abs(self.t - t)))
        lam_d = np.array([np.interp(t, self.t, column) for column in self.lam_d.T])
        return self.q_d[nearest], lam_d


def run_plan(scenario: Any) -> RunPlan:
    """The reference of a scenario (its ``controller.reference``, sampled once, before the run:
    the controller's own state is not touched) at the frames and trail samples of the replay
    of its run (:func:`frame_schedule` and :func:`trail_samples` of the times k · dt,
    k = 0 … t_end / dt)."""
    robot = scenario.constraint.robot
    n = round(scenario.t_end / scenario.dt) + 1
    t = scenario.dt * np.arange(n)
    frames = frame_schedule(t).indices
    rows = np.union1d(frames, trail_samples(n, len(frames)))
    table = scenario.controller.reference.sample(t[rows], robot.nq, robot.nv)
    q_d = np.asarray(table.q, dtype=float).reshape(len(rows), robot.nq)
    return RunPlan(t[rows], q_d, np.asarray(table.lam, dtype=float).reshape(len(rows), -1))


class LiveViewer:
    """A browser view of a robot and its constraint, served by a meshcat server it owns.

    Args:
        style: colours and sizes of the scene.
        loopback_only: serve the page on 127.0.0.1 only (see :class:`MeshcatServer`).
        start_timeout: how long to wait for the server to start [s].
        response_timeout: how long to wait for any answer of the server [s].

    Raises:
        ServerStartError: the server did not start.
    """

    def __init__(
        self,
        *,
        style: SceneStyle | None = None,
        loopback_only: bool = True,
        start_timeout: float = 10.0,
        response_timeout: float = 60.0,
    ) -> None:
        self._style = style
        self._server = MeshcatServer(
            loopback_only=loopback_only,
            start_timeout=start_timeout,
            response_timeout=response_timeout,
        )
        try:
            self._vis = self._server.connect()
        except BaseException:
            self._server.close()
            raise
        self._scene: ConstraintScene | None = None
        self._shown_for: Robot | Constraint | None = None
        self._plan: RunPlan | None = None
        self._closed = False
        atexit.register(self.close)

    # ------------------------------------------------------------------------------ properties
    @property
    def url(self) -> str:
        """Address of the viewer page (``http://127.0.0.1:<port>/static/``)."""
        return self._server.web_url

    @property
    def pid(self) -> int:
        """Process id of the meshcat server."""
        return self._server.pid

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    @property
    def scene(self) -> ConstraintScene | None:
        """The scene shown, once :meth:`show` has been called."""
        return self._scene

    def open_browser(self) -> bool:
        """Open :attr:`url` in the user's web browser; False if no browser could be started."""
        self._check_open()
        return bool(webbrowser.open(self.url, new=2))

    # -------------------------------------------------------------------------------- drawing
    def show(
        self,
        target: Robot | Constraint,
        q: np.ndarray | None = None,
        *,
        nominal_surfaces: Sequence[Surface] = (),
    ) -> None:
        """Draw a robot (and its constraint's surfaces), replacing what was shown.

        Args:
            target: the robot, or a constraint on it.
            q: configuration(s) (nq,) or (K, nq) [rad] the camera frames and the arm is shown
                at (the first); the neutral configuration if None.
            nominal_surfaces: a run in a world's nominal surfaces, drawn beside the true ones
                of ``target`` (:class:`ConstraintScene`).
        """
        self._check_open()
        timeout = self._server.response_timeout
        with translate_timeouts("drawing the scene", timeout):
            self._vis.delete()
            scene = ConstraintScene(
                self._vis, target, self._style, nominal_surfaces=nominal_surfaces
            )
            qs = None if q is None else np.atleast_2d(np.asarray(q, dtype=float))
            scene.frame(working_area(target, qs))
            scene.update(scene.robot.neutral() if qs is None else qs[0])
            send_setup(self._vis, scene.overlay_setup(bar_scale()))
            send_state(self._vis, None, None, None)
        self._scene, self._shown_for, self._plan = scene, target, None

    def show_scenario(self, scenario: Any) -> None:
        """Draw a scenario before it runs, as the replay of its run will look.

        The arm is shown at q0; the camera frames q0 and the desired configurations of the
        scenario's reference at the replay's frames (:func:`run_plan`,
        :func:`~hybridctl.viewer.framing.framed_configurations`: the replay frames the run's q
        and q_d there, which differ by the tracking error); the desired path is drawn, and the
        readout's desired forces and the target follow the reference in :meth:`follow`.

        Args:
            scenario: a :class:`hybridctl.scenarios.Scenario` (its ``constraint``,
                ``controller.reference``, ``q0``, ``t_end`` and ``dt`` are read).
        """
        plan = run_plan(scenario)
        self.show(scenario.constraint, framed_configurations(scenario.q0, plan.q_d))
        scene = self._require_scene()
        with translate_timeouts("drawing the scene", self._server.response_timeout):
            scene.set_desired_path(scene.points_through(plan.q_d))
            send_setup(self._vis, scene.overlay_setup(bar_scale(plan.lam_d)))
        self._plan = plan

    def display(
        self,
        q: np.ndarray,
        lam: np.ndarray | None = None,
        q_d: np.ndarray | None = None,
        *,
        t: float | None = None,
        lam_d: np.ndarray | None = None,
    ) -> None:
        """Move the arm to q; with λ (m,) [N] show the contact force, with q_d the target;
        with the time t [s], show t, λ and λ_d (m,) [N] in the readout.

        Raises:
            ViewerStateError: nothing shown yet (call :meth:`show` first) or viewer closed.
        """
        scene = self._require_scene()
        with translate_timeouts("moving the robot", self._server.response_timeout):
            scene.update(np.asarray(q, dtype=float), lam, q_d, t=t)
            if t is not None:
                send_state(self._vis, t, lam, lam_d)

    def play(
        self,
        result: SimulationResult,
        constraint: Constraint | None = None,
        *,
        realtime_factor: float = 1.0,
        fps: float = DEFAULT_FPS,
    ) -> int:
        """Play a run in the browser at ``realtime_factor`` × real time; returns the frames shown.

        Frames are the run decimated to at most ``fps`` per simulated second; when sending falls
        behind the clock, frames are dropped rather than slowing down. The trail is revealed as
        the arm passes; the camera is reframed only if the run's working area differs from the
        one shown (so that a view the user has turned stays turned while a run loops).

        Args:
            result: the run.
            constraint: its constraint; the one shown by :meth:`show` by default, or the one
                rebuilt from the result's metadata if nothing is shown.
            realtime_factor: simulated seconds per wall-clock second (0.5 is half speed).
            fps: largest frame rate [1/s of simulated time].

        Raises:
            InvalidParameterError: realtime_factor or fps not positive.
            ViewerError: the result does not belong to the robot shown.
        """
        self._check_open()
        if not np.isfinite(realtime_factor) or realtime_factor <= 0.0:
            raise InvalidParameterError(
                f"realtime_factor must be a finite positive number; got {realtime_factor!r}"
            )
        schedule = frame_schedule(result.t, fps, max_frames=max(2, len(result.t)))
        if constraint is not None and (self._scene is None or self._shown_for is not constraint):
            drawn, nominal = replay_constraints(result, constraint)  # a world's: the true one
            self.show(drawn, result.q[schedule.indices], nominal_surfaces=nominal)
            self._shown_for = constraint
        elif self._scene is None:
            drawn, nominal = replay_constraints(result, result.rebuild_constraint())
            self.show(drawn, result.q[schedule.indices], nominal_surfaces=nominal)
        scene = self._require_scene()
        if result.q.ndim != 2 or result.q.shape[1] != scene.robot.nq:
            raise ViewerError(
                f"the result's q has shape {result.q.shape} but the robot shown, "
                f"'{scene.robot.name}', has nq = {scene.robot.nq}"
            )
        target = scene.robot if scene.constraint is None else scene.constraint
        contact = np.asarray(result.in_contact, dtype=bool)
        t0 = float(result.t[0])
        shown = 0
        with translate_timeouts("playing the run", self._server.response_timeout):
            area = run_area(target, result)  # exactly the replay's (its frames, not ours)
            if not _same_area(scene.area, area):
                scene.frame(area)
            trail = trail_samples(len(result.t), len(schedule.indices))
            scene.set_trail_through(result.q[trail], result.t[trail] - t0)
            scene.set_desired_path(scene.points_through(result.q_d[trail]))
            send_setup(self._vis, scene.overlay_setup(bar_scale(result.lam, result.lam_d)))
            start = time.perf_counter()
            last = len(schedule.indices) - 1
            for frame, k in enumerate(schedule.indices):
                elapsed = time.perf_counter() - start
                if frame < last and elapsed > (frame + 1) / schedule.fps / realtime_factor:
                    continue  # behind the clock: drop this frame
                due = frame / schedule.fps / realtime_factor
                if elapsed < due:
                    time.sleep(due - elapsed)
                scene.update(
                    result.q[k], result.lam[k], result.q_d[k], in_contact=contact[k],
                    t=float(result.t[k]),
                )  # fmt: skip
                scene.show_trail(float(result.t[k]) - t0)
                send_state(self._vis, float(result.t[k]), result.lam[k], result.lam_d[k])
                shown += 1
        if shown < len(schedule.indices):
            logger.info(
                "played %d of %d frames (the others were dropped to keep up with the clock)",
                shown,
                len(schedule.indices),
            )
        return shown

    def follow(
        self, *, realtime_factor: float = 1.0, fps: float = DEFAULT_FPS
    ) -> Callable[[float, np.ndarray, np.ndarray, np.ndarray], None]:
        """An observer for :func:`hybridctl.simulate` that shows the run while it happens.

        It displays the arm, the contact force, the path followed so far and the readout
        (time, λ; after :meth:`show_scenario` also the target and λ_d, from the reference)
        at most ``fps`` times per simulated second and holds the simulation back to
        ``realtime_factor`` × real time (a faster simulation waits; a slower one is shown as
        it comes). Call :meth:`show` or :meth:`show_scenario` first.

        Raises:
            InvalidParameterError: realtime_factor or fps not positive.
            ViewerStateError: nothing shown yet, or the viewer is closed.
        """
        for name, value in (("realtime_factor", realtime_factor), ("fps", fps)):
            if not np.isfinite(value) or value <= 0.0:
                raise InvalidParameterError(
                    f"{name} must be a finite positive number; got {value!r}"
                )
        scene = self._require_scene()
        plan = self._plan
        period = 1.0 / fps
        clock: dict[str, float] = {}
        followed: list[np.ndarray] = []

        def observe(t: float, q: np.ndarray, v: np.ndarray, lam: np.ndarray) -> None:
            if "start" not in clock:
                clock["start"], clock["t0"], clock["next"] = time.perf_counter(), t, t
            if t < clock["next"]:
                return
            clock["next"] = t + period
            due = (t - clock["t0"]) / realtime_factor - (time.perf_counter() - clock["start"])
            if due > 0.0:
                time.sleep(due)
            q_d, lam_d = (None, None) if plan is None else plan.at(t)
            self.display(q, lam, q_d, t=t, lam_d=lam_d)
            followed.append(scene.point(np.asarray(q, dtype=float)))
            with translate_timeouts("drawing the trail", self._server.response_timeout):
                scene.draw_trail(np.array(followed))
                if len(followed) == 2:  # the legend now has the trail
                    scale = bar_scale() if plan is None else bar_scale(plan.lam_d)
                    send_setup(self._vis, scene.overlay_setup(scale))

        return observe

    # -------------------------------------------------------------------------------- closing
    def close(self) -> None:
        """End the meshcat server (SIGTERM, then SIGKILL); idempotent."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        self._scene = None
        self._server.close()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"LiveViewer(url={self.url!r}, pid={self.pid}, closed={self._closed})"

    # -------------------------------------------------------------------------------- helpers
    def _check_open(self) -> None:
        if self._closed:
            raise ViewerStateError("this LiveViewer is closed; start a new one")

    def _require_scene(self) -> ConstraintScene:
        self._check_open()
        if self._scene is None:
            raise ViewerStateError("nothing is shown yet: call show(robot or constraint) first")
        return self._scene
