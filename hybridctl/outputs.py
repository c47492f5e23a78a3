"""What a run leaves behind: result files, ``metrics.json``, figures, the HTML replay, a summary."""

from __future__ import annotations

import logging
import multiprocessing
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

from hybridctl import report
from hybridctl.result import SimulationResult
from hybridctl.scenarios.base import Claim, Scenario

__all__ = [
    "RunOutcome",
    "run_scenario",
    "show_live",
    "summary",
    "write_figures",
    "write_outputs",
]

logger = logging.getLogger(__name__)


class RunOutcome(NamedTuple):
    """A finished run."""

    result: SimulationResult
    claims: list[Claim]
    files: list[Path]
    seconds: float
    """Wall time of the whole run, outputs included [s]."""


def write_figures(scenario: Scenario, result: SimulationResult, out: Path) -> list[Path]:
    """The paper's two figures for a run: joint tracking (Fig. 2) and force tracking (Fig. 3)."""
    window = scenario.rank_loss_window
    joint = int(scenario.constraint.independent_indices[0])
    return [
        report.plot_joint_tracking(
            result,
            out / f"fig2_joint{joint + 1}_tracking.png",
            joint=joint,
            rank_loss_window=window,
        ),
        report.plot_force_tracking(
            result, out / "fig3_force_tracking.png", rank_loss_window=window
        ),
    ]


def write_outputs(
    scenario: Scenario,
    result: SimulationResult,
    claims: list[Claim],
    out: Path,
    *,
    replay: bool = True,
) -> list[Path]:
    """Write result.npz, metadata.json, metrics.json, the two figures and optionally the replay."""
    out.mkdir(parents=True, exist_ok=True)
    result.save(out)
    written = [out / "result.npz", out / "metadata.json"]
    written.append(report.write_metrics(result, claims, out / "metrics.json"))
    written += write_figures(scenario, result, out)
    if replay:
        from hybridctl.viewer import write_replay

        written.append(write_replay(result, scenario.constraint, out / "replay.html"))
    return written


_JOB: tuple[Scenario, SimulationResult, Path, Any] | None = None
"""What the forked output workers of :func:`run_scenario` draw (inherited, not pickled)."""


def _figures_job() -> list[Path]:
    scenario, result, out, _ = _JOB  # type: ignore[misc]
    return write_figures(scenario, result, out)


def _replay_job() -> list[Path]:
    from hybridctl.viewer import write_replay

    scenario, result, out, server = _JOB  # type: ignore[misc]
    return [write_replay(result, scenario.constraint, out / "replay.html", server=server)]


def _start_server() -> tuple[threading.Thread, list[Any]]:
    """Start the replay's meshcat server in the background (its start takes about a second).

    The client module is imported here, before the simulation, so that the thread does nothing
    but wait for the server process while the simulation holds the interpreter.
    """
    from hybridctl.viewer.server import MeshcatServer

    box: list[Any] = []
    thread = threading.Thread(target=lambda: box.append(MeshcatServer()), daemon=True)
    thread.start()
    return thread, box


def run_scenario(
    scenario: Scenario, out: str | Path, *, replay: bool = True, progress: bool | None = None
) -> RunOutcome:
    """Simulate a scenario, check its claims and write every output into ``out``.

    Where processes can be forked (Linux), worker processes draw the figures and the replay
    (whose meshcat server starts while the simulation runs) while this one checks the claims and
    saves the result; elsewhere the same steps run one after another.

    Raises:
        SimulationDiverged: the run blew up (nothing is written then).
    """
    global _JOB
    started = time.perf_counter()
    out = Path(out)
    if "fork" not in multiprocessing.get_all_start_methods():
        result = scenario.run(progress=progress)
        claims = scenario.claims(result)
        files = write_outputs(scenario, result, claims, out, replay=replay)
        return RunOutcome(result, claims, files, time.perf_counter() - started)
    server_thread, server_box = _start_server() if replay else (None, [])
    try:
        result = scenario.run(progress=progress)
        if server_thread is not None:
            server_thread.join()
        out.mkdir(parents=True, exist_ok=True)
        _JOB = (scenario, result, out, server_box[0] if server_box else None)
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=2, mp_context=context) as pool:
            jobs = [pool.submit(_figures_job)]
            if replay:
                jobs.append(pool.submit(_replay_job))
            claims = scenario.claims(result)
            result.save(out)
            files = [
                out / "result.npz",
                out / "metadata.json",
                report.write_metrics(result, claims, out / "metrics.json"),
            ]
            for job in jobs:
                files += job.result()
    finally:
        _JOB = None
        for server in server_box:
            server.close()
    return RunOutcome(result, claims, files, time.perf_counter() - started)


def summary(scenario: Scenario, outcome: RunOutcome) -> str:
    """The text a person reads after a run: settings, claims table, files written."""
    result = outcome.result
    meta = result.metadata
    out = outcome.files[0].parent
    return "\n".join(
        [
            scenario.description,
            f"controller {meta['controller']['name']}, plant {meta['plant']['kind']}, sensor "
            f"{meta['sensor']['kind']}, dt = {result.dt:g} s, {result.t[-1]:g} s simulated in "
            f"{meta['wall_time_s']:.2f} s",
            "",
            report.claims_table(outcome.claims),
            "",
            f"written to {out}/: "
            + ", ".join(p.name for p in outcome.files)
            + f"  (total {outcome.seconds:.2f} s)",
        ]
    )


def show_live(scenario: Scenario, result: SimulationResult, realtime_factor: float = 1.0) -> None:
    """Play the run in the live Meshcat viewer, over and over, until Ctrl-C."""
    from hybridctl.viewer import LiveViewer

    with LiveViewer() as viewer:
        viewer.show(scenario.constraint)
        logger.warning("live viewer at %s (Ctrl-C to stop)", viewer.url)
        viewer.open_browser()
        try:
            while True:
                viewer.play(result, realtime_factor=realtime_factor)
        except KeyboardInterrupt:
            pass
