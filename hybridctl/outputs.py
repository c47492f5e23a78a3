"""What a run leaves behind: result files, ``metrics.json``, figures, the HTML replay, a summary."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import NamedTuple

from hybridctl import report
from hybridctl.result import SimulationResult
from hybridctl.scenarios.base import Claim, Scenario

__all__ = ["RunOutcome", "run_scenario", "show_live", "summary", "write_outputs"]

logger = logging.getLogger(__name__)


class RunOutcome(NamedTuple):
    """A finished run."""

    result: SimulationResult
    claims: list[Claim]
    files: list[Path]
    seconds: float
    """Wall time of the whole run, outputs included [s]."""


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
    window = scenario.rank_loss_window
    joint = int(scenario.constraint.independent_indices[0])
    written.append(
        report.plot_joint_tracking(
            result,
            out / f"fig2_joint{joint + 1}_tracking.png",
            joint=joint,
            rank_loss_window=window,
        )
    )
    written.append(
        report.plot_force_tracking(result, out / "fig3_force_tracking.png", rank_loss_window=window)
    )
    if replay:
        from hybridctl.viewer import write_replay

        written.append(write_replay(result, scenario.constraint, out / "replay.html"))
    return written


def run_scenario(
    scenario: Scenario, out: str | Path, *, replay: bool = True, progress: bool | None = None
) -> RunOutcome:
    """Simulate a scenario, check its claims and write every output into ``out``.

    Raises:
        SimulationDiverged: the run blew up (nothing is written then).
    """
    started = time.perf_counter()
    result = scenario.run(progress=progress)
    claims = scenario.claims(result)
    files = write_outputs(scenario, result, claims, Path(out), replay=replay)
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
