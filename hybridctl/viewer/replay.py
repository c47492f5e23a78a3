"""An offline HTML replay of a simulation: one self-contained file, no server needed to open it.

:func:`write_replay` draws the scene (:class:`ConstraintScene`) into a scene kept in this process
(:class:`~hybridctl.viewer.static_page.RecordedScene`, no meshcat server), records the run into a
meshcat animation at a reduced frame rate, and writes the page: meshcat's JavaScript and every
command, about 850 KB plus the meshes. The file opens from disk and makes no network request.

Animation time is simulated time: frame i shows sample ``indices[i]`` at i / fps seconds after
the first sample, where ``fps`` = 1 / (stride · dt) ≤ the requested rate (see
:func:`frame_schedule`). Between frames meshcat interpolates positions linearly.

Trap (meshcat 0.3.2): the static page replays the animation command *before* the scene's
objects and transforms (it is kept at the root of the scene tree), and three.js only
writes an animated property when its value changes. A property that the animation holds constant
(the position of a UR5's shoulder, which only turns) would thus keep whatever static transform
follows. The scene is therefore first put, statically, in the state of frame 0.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import NamedTuple

import meshcat
import numpy as np
from meshcat.animation import Animation

from constraints import Constraint, Surface
from hybridctl.exceptions import InvalidParameterError
from hybridctl.results.atomic_files import replacing
from hybridctl.results.result import SimulationResult
from hybridctl.viewer.exceptions import ViewerError
from hybridctl.viewer.framing import WorkingArea, framed_configurations, working_area
from hybridctl.viewer.overlay import bar_scale, replay_overlay
from hybridctl.viewer.parts import drawn_parts
from hybridctl.viewer.saved_run import not_replayable
from hybridctl.viewer.scene import ConstraintScene
from hybridctl.viewer.static_page import RecordedScene
from hybridctl.viewer.style import SceneStyle
from robots import Robot
from robots.exceptions import HybridControlError

__all__ = [
    "FrameSchedule",
    "frame_schedule",
    "replay_constraints",
    "run_area",
    "trail_samples",
    "write_replay",
]

logger = logging.getLogger(__name__)

DEFAULT_FPS = 30.0
"""Default frame rate of replays [frames per second of simulated time]."""

DEFAULT_MAX_FRAMES = 1800
"""Default cap on the frames of a replay (60 s of simulated time at 30 fps)."""


class FrameSchedule(NamedTuple):
    """Which logged samples a replay shows."""

    indices: np.ndarray
    """Sample index shown by each frame (F,), every ``stride``-th sample from the first."""
    fps: float
    """Frames per second of simulated time, 1 / (stride · dt)."""
    stride: int
    """Samples per frame."""

    def sample_at(self, time: float) -> int:
        """Index of the sample shown at animation time ``time`` [s] (the nearest frame)."""
        frame = min(max(round(time * self.fps), 0), len(self.indices) - 1)
        return int(self.indices[frame])


def frame_schedule(
    t: np.ndarray, fps: float = DEFAULT_FPS, max_frames: int = DEFAULT_MAX_FRAMES
) -> FrameSchedule:
    """Decimate uniformly sampled times to at most ``fps`` frames per simulated second.

    Args:
        t: sample times (N,) [s], uniformly spaced (as :func:`~hybridctl.simulation.simulate`
            logs them).
        fps: largest frame rate [1/s of simulated time].
        max_frames: largest number of frames; long runs get a lower frame rate.

    Raises:
        InvalidParameterError: fps not positive, max_frames < 2, or t empty or not increasing.
    """
    if not np.isfinite(fps) or fps <= 0.0:
        raise InvalidParameterError(f"fps must be a finite positive number [1/s]; got {fps!r}")
    if int(max_frames) != max_frames or max_frames < 2:
        raise InvalidParameterError(f"max_frames must be an integer ≥ 2; got {max_frames!r}")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) == 0 or not np.isfinite(t).all():
        raise InvalidParameterError(f"t must be a non-empty finite array (N,); got shape {t.shape}")
    if len(t) == 1:
        return FrameSchedule(np.zeros(1, dtype=int), float(fps), 1)
    dt = float(t[-1] - t[0]) / (len(t) - 1)
    if dt <= 0.0:
        raise InvalidParameterError("t must be increasing")
    stride = max(1, math.ceil(1.0 / (fps * dt) - 1e-9))
    if (len(t) - 1) // stride + 1 > max_frames:
        stride = math.ceil((len(t) - 1) / (max_frames - 1))
    indices = np.arange(0, len(t), stride)
    return FrameSchedule(indices, 1.0 / (stride * dt), stride)


def trail_samples(n_samples: int, n_frames: int, density: int = 4) -> np.ndarray:
    """Sample indices (P,) the trail is drawn through: ``density`` points per frame, at most N."""
    count = min(n_samples, density * max(n_frames - 1, 1) + 1)
    return np.unique(np.linspace(0, n_samples - 1, count).round().astype(int))


def _compact(animation: Animation) -> int:
    """Drop the keys inside runs of equal values (they change nothing); return how many."""
    dropped = 0
    for clip in animation.clips.values():
        for track in clip.tracks.values():
            values = track.values
            keep = [
                i
                for i in range(len(values))
                if i in (0, len(values) - 1)
                or values[i] != values[i - 1]
                or values[i] != values[i + 1]
            ]
            dropped += len(values) - len(keep)
            track.frames = [track.frames[i] for i in keep]
            track.values = [values[i] for i in keep]
    return dropped


def write_replay(
    result: SimulationResult,
    constraint: Constraint,
    path: str | Path,
    *,
    fps: float = DEFAULT_FPS,
    max_frames: int = DEFAULT_MAX_FRAMES,
    style: SceneStyle | None = None,
    title: str | None = None,
) -> Path:
    """Write a self-contained HTML replay of a run.

    The page shows the robot, the constraint's surfaces, the trail of the constrained point
    (revealed as the arm passes), the desired path x(q_d(t)) and the desired point on it, and
    the contact force −λ ∇φ as an arrow, animated at ``fps`` frames per second of simulated time
    (see :func:`frame_schedule`), framed on the run's q and q_d
    (:func:`~hybridctl.viewer.framing.framed_configurations`). Over the view, a readout shows
    the time and each constraint's actual and desired force at the frame shown, and a legend
    names what is drawn (:mod:`hybridctl.viewer.overlay`).
    It plays once on opening; meshcat's "Animations" panel has play, pause and a time scrubber.
    A run in a world is drawn in its true world (:func:`replay_constraints`): the true arm and
    surfaces, the nominal surfaces beside them, and the tool marked by contact (green on the
    surface; orange off it, joined to the surface by a segment).

    Args:
        result: the run (t, q, q_d, lam are used).
        constraint: its constraint (for a saved run, ``result.rebuild_constraint()``).
        path: HTML file to write (its folder is created).
        fps: largest frame rate [1/s of simulated time].
        max_frames: largest number of frames (bounds the file size of long runs).
        style: colours and sizes of the scene.
        title: page title; the robot's name and the run's duration by default.

    Returns:
        The path written.

    The page is written to a temporary file beside ``path``, then renamed to it
    (:func:`hybridctl.results.atomic_files.replacing`): an interrupted write leaves no truncated
    page.

    Raises:
        ViewerError: the result does not belong to the constraint's robot (nq differs), or its
            t, q or λ is not finite (NaN or infinite samples cannot be drawn).
        InvalidParameterError: bad fps or max_frames.
    """
    constraint, nominal_surfaces = replay_constraints(result, constraint)
    robot = constraint.robot
    if result.q.ndim != 2 or result.q.shape[1] != robot.nq:
        raise ViewerError(
            f"the result's q has shape {result.q.shape} but the constraint's robot "
            f"'{robot.name}' has nq = {robot.nq}: pass the constraint of this run"
        )
    reason = not_replayable(result)
    if reason is not None:
        raise ViewerError(f"the run cannot be replayed: {reason}")
    schedule = frame_schedule(result.t, fps, max_frames)
    t0 = float(result.t[0])
    frames = schedule.indices
    area = run_area(constraint, result, fps, max_frames)
    trail = trail_samples(len(result.t), len(frames))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recording = RecordedScene()
    vis = meshcat.Visualizer(window=recording)
    scene = ConstraintScene(vis, constraint, style, nominal_surfaces=nominal_surfaces)
    scene.frame(area)
    scene.set_trail_through(result.q[trail], result.t[trail] - t0)
    scene.set_desired_path(scene.points_through(result.q_d[trail]))
    # The static scene must already be frame 0: see the module docstring.
    first = int(schedule.indices[0])
    contact = np.asarray(result.in_contact, dtype=bool)
    scene.update(
        result.q[first], result.lam[first], result.q_d[first], in_contact=contact[first],
        t=float(result.t[first]),
    )  # fmt: skip
    scene.show_trail(0.0)
    animation = Animation(default_framerate=schedule.fps)
    scene.restart_trail()
    for frame, k in enumerate(schedule.indices):
        sink = animation.at_frame(vis, frame)
        scene.update(result.q[k], result.lam[k], result.q_d[k], sink, contact[k], result.t[k])
        scene.show_trail(float(result.t[k]) - t0, sink)
    dropped = _compact(animation)
    vis.set_animation(animation, play=True, repetitions=1)
    readout = replay_overlay(
        scene.overlay_setup(bar_scale(result.lam, result.lam_d)),
        result.t[frames],
        result.lam[frames],
        result.lam_d[frames],
        schedule.fps,
    )
    page = recording.page(title or f"{robot.name}: {result.t[-1] - t0:g} s replay", readout)
    with replacing(path) as temporary:
        temporary.write_text(page, encoding="utf-8")
    logger.info(
        "replay of %d frames at %.3g fps (%d redundant keys dropped) written to %s (%.2f MB)",
        len(schedule.indices),
        schedule.fps,
        dropped,
        path,
        path.stat().st_size / 1e6,
    )
    return path


def run_area(
    constraint: Robot | Constraint,
    result: SimulationResult,
    fps: float = DEFAULT_FPS,
    max_frames: int = DEFAULT_MAX_FRAMES,
) -> WorkingArea:
    """The working area a replay of the run frames (and a live view playing it): the run's q
    and q_d at the frames of :func:`frame_schedule` (:func:`framed_configurations`)."""
    frames = frame_schedule(result.t, fps, max_frames).indices
    return working_area(constraint, framed_configurations(result.q[frames], result.q_d[frames]))


def replay_constraints(
    result: SimulationResult, constraint: Constraint
) -> tuple[Constraint, tuple[Surface, ...]]:
    """The constraint a replay draws and the nominal surfaces it draws beside it.

    For a run in a world (:attr:`SimulationResult.had_world`), the plant's constraint rebuilt
    from the metadata (true arm from ``robot``, i.e. ``plant.urdf``, and true surfaces from
    ``constraint``) and the nominal surfaces: those of ``constraint`` where they differ from
    the true ones, else the metadata's ``nominal_constraint``. Otherwise (or where the true
    constraint cannot be rebuilt: a user's implicit surface, a ``plant.urdf`` no longer there;
    a warning says so) ``constraint`` and none.
    """
    if not result.had_world:
        return constraint, ()
    try:
        true = result.rebuild_constraint()
    except (KeyError, TypeError, OSError, HybridControlError) as error:
        logger.warning("the replay shows the nominal world, the true one not rebuilt: %s", error)
        return constraint, ()
    true_surfaces = drawn_parts(true).surfaces
    if not true_surfaces:
        return constraint, ()
    given = drawn_parts(constraint).surfaces
    if given and [s.describe() for s in given] != [s.describe() for s in true_surfaces]:
        return true, tuple(given)
    try:
        nominal = result.rebuild_nominal_constraint(true.robot)
    except (KeyError, TypeError, HybridControlError) as error:
        logger.warning("the replay draws no nominal surface: %s", error)
        return true, ()
    surfaces = drawn_parts(nominal).surfaces
    if [s.describe() for s in surfaces] == [s.describe() for s in true_surfaces]:
        return true, ()
    return true, tuple(surfaces)
