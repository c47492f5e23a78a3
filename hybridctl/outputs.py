"""What a run leaves behind: result files, ``metrics.json``, figures, the HTML replay, a summary."""

from __future__ import annotations

import logging
import multiprocessing
import time
from pathlib import Path
from typing import Any, NamedTuple

from hybridctl import report
from hybridctl.exceptions import OutputError
from hybridctl.result import SimulationResult
from hybridctl.scenarios.base import Claim, Scenario

__all__ = [
    "RunOutcome",
    "replay_until_interrupted",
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


def _output_worker(kind: str, scenario: Scenario, out: Path, go: Any, results: Any) -> None:
    """A forked process started with the simulation: it does its slow imports (and, for the
    replay, starts its meshcat server) while the simulation runs, then waits for the saved
    result and draws the figures or the replay from it."""
    try:
        if kind == "replay":
            from hybridctl.viewer import MeshcatServer, write_replay

            server = MeshcatServer()
        else:
            report.load_pyplot()
        go.wait()
        result = SimulationResult.load(out)
        if kind == "replay":
            with server:
                paths = [
                    write_replay(result, scenario.constraint, out / "replay.html", server=server)
                ]
        else:
            paths = write_figures(scenario, result, out)
        results.put((kind, [str(path) for path in paths], None))
    except Exception as error:  # reported by the parent, which raises OutputError
        results.put((kind, None, f"{type(error).__name__}: {error}"))


def run_scenario(
    scenario: Scenario,
    out: str | Path,
    *,
    replay: bool = True,
    progress: bool | None = None,
    observer: Any = None,
) -> RunOutcome:
    """Simulate a scenario, check its claims and write every output into ``out``.

    Where processes can be forked (Linux), two worker processes start with the simulation, do
    their slow imports and start the replay's meshcat server while it runs, then draw the
    figures and the replay from the saved result while this process checks the claims;
    elsewhere the same steps run one after another.

    Args:
        scenario: what to run.
        out: output folder.
        replay: write ``replay.html``.
        progress: progress bar (see :func:`hybridctl.simulate`).
        observer: ``observer(t, q, v, λ)`` after every step, e.g. a live viewer's ``follow()``.

    Raises:
        SimulationDiverged: the run blew up (nothing is written then).
        OutputError: a figure or the replay could not be drawn (the message says why).
    """
    started = time.perf_counter()
    out = Path(out)
    if "fork" not in multiprocessing.get_all_start_methods():
        result = scenario.run(progress=progress, observer=observer)
        claims = scenario.claims(result)
        files = write_outputs(scenario, result, claims, out, replay=replay)
        return RunOutcome(result, claims, files, time.perf_counter() - started)
    context = multiprocessing.get_context("fork")
    go, results = context.Event(), context.Queue()
    kinds = ["figures", "replay"] if replay else ["figures"]
    workers = [
        context.Process(
            target=_output_worker,
            args=(kind, scenario, out, go, results),
            daemon=True,
            name=f"hybridctl-{kind}",
        )
        for kind in kinds
    ]
    for worker in workers:
        worker.start()
    try:
        result = scenario.run(progress=progress, observer=observer)
        out.mkdir(parents=True, exist_ok=True)
        result.save(out)
        go.set()
        claims = scenario.claims(result)
        files = [
            out / "result.npz",
            out / "metadata.json",
            report.write_metrics(result, claims, out / "metrics.json"),
        ]
        drawn: dict[str, list[Path]] = {}
        for _ in workers:
            kind, paths, error = results.get(timeout=_OUTPUT_TIMEOUT)
            if error is not None:
                raise OutputError(f"drawing the {kind} of the run failed: {error}")
            drawn[kind] = [Path(path) for path in paths]
        files += [path for kind in kinds for path in drawn[kind]]
    finally:
        for worker in workers:
            if not go.is_set():
                worker.terminate()
            worker.join(timeout=5.0)
    return RunOutcome(result, claims, files, time.perf_counter() - started)


_OUTPUT_TIMEOUT = 600.0
"""Longest wait for a figure or replay worker [s] (a UR5 replay takes a few seconds)."""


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
        replay_until_interrupted(viewer, result, realtime_factor)


def replay_until_interrupted(viewer: Any, result: SimulationResult, realtime_factor: float) -> None:
    """Play a run in a live viewer over and over until Ctrl-C."""
    try:
        while True:
            viewer.play(result, realtime_factor=realtime_factor)
    except KeyboardInterrupt:
        pass
