"""The compiled closed-loop step does the same arithmetic as the object-by-object loop."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl.scenarios import get_scenario
from hybridctl.simulation import simulate


@pytest.mark.parametrize("name, t_end", [("paper", 0.8), ("ur5-plane", 0.6)])
def test_compiled_loop_matches_the_generic_loop(name, t_end):
    runs = {}
    for compiled in (False, True):
        scenario = get_scenario(name, t_end=t_end)
        result = simulate(
            scenario.plant,
            scenario.controller,
            scenario.q0,
            scenario.v0,
            t_end=scenario.t_end,
            dt=scenario.dt,
            sensor=scenario.sensor,
            compiled=compiled,
        )
        runs[compiled] = (result, scenario.controller.state.W.copy())
    (generic, W_generic), (fast, W_fast) = runs[False], runs[True]
    for signal in ("q", "v", "tau", "lam", "friction", "disturbance", "phi", "q_d", "lam_d"):
        np.testing.assert_allclose(
            getattr(fast, signal), getattr(generic, signal), rtol=1e-9, atol=1e-9, err_msg=signal
        )
    np.testing.assert_array_equal(fast.rank_deficient, generic.rank_deficient)
    np.testing.assert_allclose(W_fast, W_generic, atol=1e-9)
    assert np.abs(W_fast).max() > 0  # the adaptive state moved in both


def test_sampled_sensor_takes_the_object_loop_and_still_stops_with_its_explanation():
    from hybridctl import SimulationDiverged
    from hybridctl.plant import SampledForceSensor

    scenario = get_scenario("paper", t_end=0.5)
    with pytest.raises(SimulationDiverged, match="sampled sensor"):
        simulate(
            scenario.plant,
            scenario.controller,
            scenario.q0,
            t_end=0.5,
            dt=1e-4,
            sensor=SampledForceSensor(),
        )
