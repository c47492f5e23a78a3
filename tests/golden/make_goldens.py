"""Golden traces of the simulation loop, made once from the code before the one-loop redesign.

These traces were produced from commit 410cca5 (the last commit with two closed loops,
``simulate(..., compiled=False|True)``) by checking that commit out beside this one and running

    PYTHONPATH=<checkout of 410cca5> python tests/golden/make_goldens.py tests/golden

which writes one ``.npz`` per case into the folder given. ``tests/test_golden.py`` checks that
today's loop reproduces every trace within ``golden.compare.TRACE_TOLERANCE`` of its peak
(rank-loss flags exactly, the FNN's final W, c, b included), and that the sampled-sensor
divergence stops with the same exception at the same step. The cases:

- the paper's case (0.8 s) with fnn-smc, fnn-smc-bl, smc and computed-torque, on the old
  object-by-object loop (``generic``) and on the old compiled loop (``compiled``; computed-torque
  had none, so its two traces come from the same loop);
- ur5-plane, panda-sphere and z1-cylinder (0.3 s each, the shipped TOML files);
- ur5-two-planes: the UR5's tool point on a line (two planes, m = 2), 0.3 s;
- the paper's case with the sampled sensor, which diverges (its exception, time and step).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

SIGNALS = (
    "q", "v", "tau", "lam", "friction", "disturbance", "phi", "sigma_min",
    "rank_deficient", "q_d", "v_d", "lam_d",
)  # fmt: skip
"""Logged signals kept in every golden trace."""

PAPER_CONTROLLERS = ("fnn-smc", "fnn-smc-bl", "smc", "computed-torque")
SHORT_SCENARIOS = ("ur5-plane", "panda-sphere", "z1-cylinder")
PAPER_T_END = 0.8
SHORT_T_END = 0.3


def two_plane_spec() -> dict:
    """ur5-plane with a second, vertical plane x = 0.35 m: the tool point moves on a line."""
    from hybridctl.scenarios import SCENARIO_FILES, load_spec

    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    spec["name"] = "ur5-two-planes"
    spec["constraint"]["surfaces"].append(
        {"kind": "plane", "point": [0.35, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}
    )
    spec["reference"] = {
        "kind": "line",
        "start": [0.35, 0.08, 0.389],
        "end": [0.35, 0.14, 0.389],
        "period": 2.0,
        "force": [10.0, 0.0],
        "force_ramp": 0.5,
        "posture": spec["reference"]["posture"],
    }
    return spec


def fnn_state(controller) -> dict[str, np.ndarray]:
    """The FNN's W, c, b after the run (empty for a law without one)."""
    fnn = getattr(controller, "fnn", None)
    if fnn is None:
        return {}
    return {"W": fnn.state.W.copy(), "c": fnn.state.c.copy(), "b": fnn.state.b.copy()}


def save(folder: Path, name: str, result, controller) -> None:
    arrays = {signal: getattr(result, signal) for signal in SIGNALS}
    arrays.update({f"fnn_{k}": v for k, v in fnn_state(controller).items()})
    np.savez_compressed(folder / f"{name}.npz", **arrays)


def main(folder: Path) -> None:
    from hybridctl import SimulationDiverged
    from hybridctl.hardware import SampledForceSensor
    from hybridctl.scenarios import build_scenario, get_scenario
    from hybridctl.simulation import simulate

    folder.mkdir(parents=True, exist_ok=True)
    for controller in PAPER_CONTROLLERS:
        for path in ("generic", "compiled"):
            scenario = get_scenario("paper", controller=controller, t_end=PAPER_T_END)
            result = simulate(
                scenario.plant, scenario.controller, scenario.q0, scenario.v0,
                t_end=scenario.t_end, dt=scenario.dt, sensor=scenario.sensor,
                compiled=path == "compiled",
            )  # fmt: skip
            save(folder, f"paper-{controller}-{path}", result, scenario.controller)
    for name in SHORT_SCENARIOS:
        scenario = get_scenario(name, t_end=SHORT_T_END)
        save(folder, name, scenario.run(progress=False), scenario.controller)
    scenario = build_scenario(two_plane_spec(), t_end=SHORT_T_END)
    save(folder, "ur5-two-planes", scenario.run(progress=False), scenario.controller)
    scenario = get_scenario("paper", t_end=0.5)
    try:
        simulate(
            scenario.plant, scenario.controller, scenario.q0,
            t_end=0.5, dt=1e-4, sensor=SampledForceSensor(),
        )  # fmt: skip
        raise SystemExit("the sampled-sensor case was expected to diverge")
    except SimulationDiverged as error:
        divergence = {"type": type(error).__name__, "time": error.time, "step": error.step}
    (folder / "sampled-divergence.json").write_text(json.dumps(divergence, indent=2) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent)
