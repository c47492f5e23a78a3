"""The one loop reproduces the golden traces of the two loops it replaced (tests/golden/).

The traces were made from commit 410cca5 by ``tests/golden/make_goldens.py`` (its docstring says
how). Every signal must stay within :data:`golden.compare.TRACE_TOLERANCE` of its trace's peak
(a bound chosen from the spread measured across CPUs, code generations and library versions,
``tests/golden/spread.py``), the rank-loss flags exactly, the FNN's final W, c, b likewise, and
the sampled-sensor divergence must stop at the same step. The last tests show that the bound
still catches a real change: a gain moved by 1e-6 of its value, a force of the other sign.
"""

from __future__ import annotations

import json

import pytest
from golden.compare import (
    GOLDEN,
    TRACE_TOLERANCE,
    assert_matches,
    golden_cases,
    run,
    shipped_scenario,
    trace_deviations,
)

from hybridctl import Hardware, SimulationDiverged, SimulationOptions, simulate
from hybridctl.hardware import SampledForceSensor
from hybridctl.scenarios import get_scenario

CASES = dict(golden_cases())


@pytest.mark.parametrize("case", list(CASES))
def test_golden_trace(case):
    assert_matches(*CASES[case]())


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
    assert caught.value.step == expected["step"]
    assert caught.value.time == pytest.approx(expected["time"], rel=1e-12)


def _worst(deviations):
    return max(value for signal, value in deviations.items() if signal != "rank_deficient")


@pytest.mark.parametrize("gain", ["k1", "gamma_w"])
def test_a_gain_changed_by_a_millionth_is_caught(gain):
    recorded = shipped_scenario("ur5-plane")
    value = recorded.controller.gains.__dict__[gain]
    changed = shipped_scenario("ur5-plane", **{gain: float(value) * (1.0 + 1e-6)})
    worst = _worst(trace_deviations(run(changed), changed.controller, "ur5-plane"))
    assert worst > 10.0 * TRACE_TOLERANCE, f"{gain} × (1 + 1e-6) moved the traces by {worst:.2e}"


def test_a_force_of_the_other_sign_is_caught():
    flipped = shipped_scenario("ur5-plane", force_sign=1.0)
    worst = _worst(trace_deviations(run(flipped), flipped.controller, "ur5-plane"))
    assert worst > 1e-3
