"""A new arm and a table with no [controller] table: the default law holds the table within 2 mm
and 0.5 N RMS in the nominal world, or the run is refused before it starts with what to change.

The arms here are used nowhere else in the repository; ``benchmarks/defaults_on_arms.py`` runs
ten of them for 4 s."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import robots
from constraints import Plane
from hybridctl.exceptions import InvalidParameterError
from hybridctl.scenarios import build_scenario

TOOL_RMS_M = 2e-3
FORCE_RMS_N = 0.5


def well_conditioned_posture(
    arm: robots.Robot, samples: int = 300
) -> tuple[np.ndarray, np.ndarray]:
    """The configuration q (nq,) of ``samples`` seeded draws within the joint limits whose tool
    point is above z = 5 cm and whose point Jacobian has the largest σ_min, and that point [m]."""
    rng = np.random.default_rng(1)
    low, high = arm.joint_limits
    best, best_sigma, point = None, -1.0, None
    for _ in range(samples):
        theta = rng.uniform(np.maximum(low, -np.pi), np.minimum(high, np.pi))
        q = arm.configuration_from_coordinates(theta)
        x, J = arm.point_position_and_jacobian(q)
        sigma = np.linalg.svd(J[:3], compute_uv=False)[-1]
        if x[2] > 0.05 and sigma > best_sigma:
            best, best_sigma, point = q, sigma, x
    return best, point


def table_scenario(name: str, t_end: float, **robot: Any):
    """A table 2 cm below the tool at :func:`well_conditioned_posture`, a circle of 3 cm in 4 s
    on it at 10 N, and nothing else: the defaults choose the law, its gains and the plant."""
    arm = robots.load(name, **robot)
    q, x = well_conditioned_posture(arm)
    top = x[2] - 0.02
    return build_scenario(
        {
            "name": f"{name}-table",
            "robot": {"model": name, **robot},
            "constraint": {"surfaces": [Plane(point=[0.0, 0.0, top], normal=[0.0, 0.0, 1.0])]},
            "reference": {
                "kind": "circle",
                "center": [x[0], x[1], top],
                "radius": 0.03,
                "period": 4.0,
                "force": 10.0,
                "posture": q.tolist(),
            },
            "simulation": {"t_end": t_end},
        }
    )


def tracking(scenario, t_from: float) -> tuple[float, float]:
    """The run's tool-point RMS error on the surface [m] and normal-force RMS error [N]."""
    result = scenario.run()
    window = result.window(t_from)
    tool = result.tool_point_errors(window)
    return float(np.sqrt(np.mean(tool**2))), result.force_rms_error(t_from)


@pytest.mark.parametrize("name", ["ur3", "kinova", "tiago_no_hand"])
def test_the_defaults_hold_a_table_on_an_arm_used_nowhere_else(name):
    tool, force = tracking(table_scenario(name, t_end=1.5), t_from=0.5)
    assert tool <= TOOL_RMS_M and force <= FORCE_RMS_N, (name, tool, force)


def test_an_arm_too_weak_for_the_push_is_refused_before_the_run_saying_what_to_change():
    scenario = table_scenario("bravo7_no_ee", t_end=1.5)
    with pytest.raises(
        InvalidParameterError,
        match=r"^the reference asks joint 'joint2' for an effort .* beyond its limit 9 N·m "
        r"\(URDF\): the arm cannot follow it; the arm's weight and the push alone need .*: "
        r"choose another posture or a smaller force$",
    ):
        scenario.run()
