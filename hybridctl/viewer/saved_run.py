"""A saved run's folder checked for a replay, before anything of the viewer is imported.

:func:`replay_directory` is what ``hybridctl replay DIR`` does: it reads and checks the saved run
(:meth:`~hybridctl.results.result.SimulationResult.load`, its metadata against its log, its
replayed arrays finite), and only then imports the scene's drawing
(:func:`~hybridctl.viewer.replay.write_replay`: meshcat, Pinocchio's visualizers and trimesh,
most of a second), so that a folder that cannot be replayed is said on one line at once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from constraints import Constraint
from hybridctl.exceptions import OutputError
from hybridctl.results.result import SimulationResult

__all__ = ["REPLAYED", "metadata_mismatch", "not_replayable", "replay_directory"]

REPLAYED = ("t", "q", "lam")
"""Arrays of a result a replay draws from, which must be finite (q_d may be NaN: no target)."""


def not_replayable(result: SimulationResult) -> str | None:
    """Why the result cannot be replayed (which array is not finite, from where), or None."""
    for name in REPLAYED:
        values = np.asarray(getattr(result, name), dtype=float)
        bad = ~np.isfinite(values.reshape(len(values), -1)).all(axis=1)
        if bad.any():
            first = int(np.argmax(bad))
            return (
                f"{name} is not finite in {int(bad.sum())} of {len(bad)} samples, from sample "
                f"{first} (t = {result.t[first]:g} s) on"
            )
    return None


def replay_directory(directory: str | Path, output: str | Path | None = None) -> Path:
    """Write the replay of a saved run in its folder (what ``hybridctl replay DIR`` does).

    That is ``write_replay(SimulationResult.load(DIR), result.rebuild_constraint(),
    DIR / "replay.html")``, after checking the saved run; the page written into the folder
    carries the run's ``run_id`` (:func:`hybridctl.results.outputs.saved_run_writer`).

    Args:
        directory: folder with ``result.npz`` and ``metadata.json`` (:meth:`SimulationResult.save`).
        output: HTML file; ``directory/replay.html`` by default.

    Raises:
        OutputError: the folder or its files are missing, truncated or corrupt, or one of
            them is of another run (see :meth:`SimulationResult.load`), ``metadata.json`` does
            not describe the robot and constraint, the log's t, q or λ is not finite, or another
            run holds the folder when the page is to be renamed into place.
        InvalidSurface: the run's constraint is a user implicit surface, which cannot be rebuilt
            from metadata (call :func:`~hybridctl.viewer.replay.write_replay` with the
            constraint instead).
    """
    from hybridctl.results.outputs import INCOMPLETE_MARKER, saved_run_writer

    directory = Path(directory)
    if (directory / INCOMPLETE_MARKER).exists():
        raise OutputError(
            f"{directory} holds an {INCOMPLETE_MARKER} marker: the run that wrote it stopped "
            "while writing its outputs, which may be of two runs; run it again"
        )
    result = SimulationResult.load(directory)
    reason = not_replayable(result)
    if reason is not None:
        raise OutputError(f"{directory / 'result.npz'} cannot be replayed: {reason}")
    try:
        constraint = result.rebuild_constraint()
    except (KeyError, TypeError, ValueError) as error:  # a key missing, or a wrong value
        raise OutputError(
            f"{directory / 'metadata.json'} does not describe the run's robot and constraint "
            f"({type(error).__name__}: {error}); it was not written by a simulation"
        ) from None
    mismatch = metadata_mismatch(result, constraint)
    if mismatch is not None:
        raise OutputError(
            f"{directory / 'metadata.json'} does not describe the log in result.npz: {mismatch}"
        )
    from hybridctl.viewer.replay import write_replay  # the scene's imports, once it is checked

    with saved_run_writer(directory, result.metadata.get("run_id")):
        return write_replay(
            result, constraint, directory / "replay.html" if output is None else output
        )


def metadata_mismatch(result: SimulationResult, constraint: Constraint) -> str | None:
    """Where the metadata's robot, constraint and dt disagree with the logged arrays, or None."""
    robot = constraint.robot
    checks = (
        ("configuration", result.q.shape[1], robot.nq, f"robot {robot.name!r} has nq"),
        ("velocity", result.v.shape[1], robot.nv, f"robot {robot.name!r} has nv"),
        ("constraint force", result.lam.shape[1], constraint.m, "its constraint has m"),
    )
    for what, logged, described, owner in checks:
        if logged != described:
            return f"the log's {what} has {logged} columns, and {owner} = {described}"
    try:
        dt = result.dt
    except (KeyError, TypeError, ValueError):
        return "it has no time step dt"
    if not (np.isfinite(dt) and dt > 0):
        return f"its time step dt = {dt!r} is not a positive number of seconds"
    if len(result.t) > 1 and not np.isclose(result.t[1] - result.t[0], dt, rtol=1e-9, atol=0.0):
        return f"its dt = {dt:g} s, and the log's first step is {result.t[1] - result.t[0]:g} s"
    return None
