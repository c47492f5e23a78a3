"""The one loop reproduces the golden traces of the two loops it replaced (tests/golden/).

The traces were made from commit 410cca5 by ``tests/golden/make_goldens.py`` (its docstring says
how); every signal must match at rtol = atol = 1e-12, the rank-loss flags exactly, the FNN's final
W, c, b at the same tolerance, and the sampled-sensor divergence must stop the same way.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hybridctl import Hardware, SimulationDiverged, SimulationOptions, simulate
from hybridctl.plant import SampledForceSensor
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, get_scenario, load_spec

GOLDEN = Path(__file__).resolve().parent / "golden"

from golden.make_goldens import (  # noqa: E402
    PAPER_CONTROLLERS,
    PAPER_T_END,
    SHORT_SCENARIOS,
    SHORT_T_END,
    SIGNALS,
    two_plane_spec,
)


def _run(scenario, stepper):
    return simulate(
        scenario.plant, scenario.controller, scenario.q0, scenario.v0,
        t_end=scenario.t_end, dt=scenario.dt, hardware=Hardware(sensor=scenario.sensor),
        options=SimulationOptions(stepper=stepper),
    )  # fmt: skip


def _compare(result, controller, golden_name):
    golden = np.load(GOLDEN / f"{golden_name}.npz")
    for signal in SIGNALS:
        expected, actual = golden[signal], getattr(result, signal)
        if signal == "rank_deficient":
            np.testing.assert_array_equal(actual, expected, err_msg=signal)
        else:
            np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12, err_msg=signal)
    if "fnn_W" in golden.files:
        state = controller.state
        for name in ("W", "c", "b"):
            np.testing.assert_allclose(
                getattr(state, name), golden[f"fnn_{name}"], rtol=1e-12, atol=1e-12, err_msg=name
            )


@pytest.mark.parametrize("stepper", ["compiled", "object"])
@pytest.mark.parametrize("controller", PAPER_CONTROLLERS)
def test_paper_case_matches_both_old_loops(controller, stepper):
    scenario = get_scenario("paper", controller=controller, t_end=PAPER_T_END)
    result = _run(scenario, stepper)
    for path in ("generic", "compiled"):
        _compare(result, scenario.controller, f"paper-{controller}-{path}")


def _as_recorded(spec):
    """The spec with its [reference] force negated: the traces were recorded when ``force`` was
    λ_d itself (a surface that pulls the tool); today ``force`` is the surface's push and
    λ_d = −force · sign φ(x(posture)) = −force on these surfaces, so −force gives the recorded λ_d
    (the loop's arithmetic is what the goldens check, not the sign of the command); and the
    reference sampled two samples past t_end, as it was then (today 0.25 s past, so that its
    spline's clamped end does not bend q̇_d inside the run)."""
    force = spec["reference"]["force"]
    spec["reference"]["force"] = [-f for f in force] if isinstance(force, list) else -float(force)
    spec["reference"]["end_margin"] = 2 * spec["reference"].get("sample_dt", 2e-3)  # as recorded
    return spec


@pytest.mark.parametrize("name", SHORT_SCENARIOS)
def test_shipped_scenarios_match(name):
    scenario = build_scenario(_as_recorded(load_spec(SCENARIO_FILES[name])), t_end=SHORT_T_END)
    _compare(_run(scenario, "compiled"), scenario.controller, name)


def test_two_planes_match():
    scenario = build_scenario(_as_recorded(two_plane_spec()), t_end=SHORT_T_END)
    _compare(_run(scenario, "compiled"), scenario.controller, "ur5-two-planes")


@pytest.mark.parametrize("stepper", ["compiled", "object"])
def test_sampled_sensor_divergence_is_the_same(stepper):
    expected = json.loads((GOLDEN / "sampled-divergence.json").read_text())
    scenario = get_scenario("paper", t_end=0.5)
    with pytest.raises(SimulationDiverged, match="sampled sensor") as caught:
        simulate(
            scenario.plant, scenario.controller, scenario.q0,
            t_end=0.5, dt=1e-4, hardware=Hardware(sensor=SampledForceSensor()),
            options=SimulationOptions(stepper=stepper),
        )  # fmt: skip
    assert type(caught.value).__name__ == expected["type"]
    assert (caught.value.time, caught.value.step) == (expected["time"], expected["step"])
