"""The library's law and hybrid-rc hold a probe normal to its sphere on the realistic world's
rocking seat by servoing the held angle (their ``held_servo``), and their ablation, the same law
with the torque loop alone, lets the probe tip over: the claim of the servo, measured on the
same world."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl.scenarios import SCENARIO_FILES
from hybridctl.scenarios.spec import build_scenario, load_spec
from hybridctl.world import World

T_END = 1.6
"""Long enough for the ablation's probe to tip (60° by 1.4 s, docs/tasks.md) [s]."""


def _probe_run(law: str, held_servo: float):
    spec = load_spec(SCENARIO_FILES["ur5-probe"])
    spec["controller"] = {"name": law, "held_servo": held_servo}
    scenario = build_scenario(spec, t_end=T_END)
    return scenario.run(world=World.preset("probe-realistic"))


@pytest.mark.parametrize("held_servo", [1.0, 0.0], ids=["servoed", "torque-alone"])
@pytest.mark.parametrize("law", ["fnn-smc-sampled", "hybrid-rc"])
def test_the_servo_holds_the_probe_normal_and_its_ablation_tips_over(law, held_servo):
    result = _probe_run(law, held_servo)
    angle = np.degrees(result.orientation_errors()).max(axis=1)  # θ per sample [deg]
    if held_servo:
        assert angle.max() <= 1.0  # 0.25° over 3 s measured
        assert result.force_rms_error(0.5) <= 0.1
    else:
        assert angle.max() > 10.0  # the probe tips over
