"""What to change after a run whose claims fail: one line per cause, naming the law, the key and
the value to move.

A run's claims (:func:`hybridctl.results.report.run_claims`) carry a ``kind`` (``"tool"``,
``"force"``, ``"constraint"``, ``"torque"``, ``"contact"``); :func:`after_run` reads the failing
ones with the run's metadata (the law, its gains and what they were sized for) and says, in this
order:

- torques at their limits: the arm cannot do more, whatever the law (slow the path, lower the
  force);
- a law other than the default: the default, whose gains are sized for the arm;
- the default law's tool error: its bandwidth ω is tied to the control period (ω ≤ 0.04/T_c,
  :func:`~hybridctl.controllers.sizing.task_space_bandwidth`), so a slower path or a faster
  control rate;
- its force error: the tool left the surface (slow the path, raise the preload), or the force
  loop at its sized share of the discrete bound for the sensor's delay;
- the constraint violated on a rigid plant: a shorter step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from hybridctl.registry import DEFAULT_CONTROLLER
from hybridctl.scenarios.base import Claim

__all__ = ["after_run"]


def after_run(claims: Sequence[Claim], metadata: Mapping[str, Any]) -> list[str]:
    """The changes to try, one line each, for the claims of a run that fail (none when every
    bounded claim holds)."""
    failing = {claim.kind for claim in claims if claim.holds is False and claim.kind}
    tracking = failing & {"tool", "force"}
    if not failing:
        return []
    controller = metadata.get("controller") or {}
    name = controller.get("name", "")
    gains = controller.get("gains") or {}
    sized_for = controller.get("sized_for") or {}
    lines = []
    if tracking and any(c.kind == "torque" and c.verdict == "at the limit" for c in claims):
        lines.append(
            "the torques reached their limits: the arm can do no more, so slow the path "
            "([reference] period or ramp) or lower [reference] force"
        )
    if tracking and name != DEFAULT_CONTROLLER:
        lines.append(
            f"try the default law, {DEFAULT_CONTROLLER} (leave [controller] out, or --controller "
            f"{DEFAULT_CONTROLLER}): its gains are "
            f"sized for the arm, the path, the control rate and the sensor; {name} keeps the "
            "gains it was given"
        )
    elif tracking:
        period = sized_for.get("control_period_s")
        if "tool" in failing and "omega" in gains and period:
            lines.append(
                f"the tool strays from its path: ω = {gains['omega']:g} 1/s is sized to the "
                f"control period {period:g} s (ω ≤ 0.04/T_c, at most 60), so slow the path "
                "([reference] period or ramp) or raise the control rate ([world.control] rate)"
            )
        if "force" in failing:
            away = sum(c.measured for c in claims if c.kind == "contact" and c.measured > 0.0)
            if away > 0.0:
                lines.append(
                    f"the tool left the surface for {away:.3g} s: slow the path where it lets "
                    f"go, or raise [controller] preload (now {gains.get('preload', 1.0):g} N)"
                )
            elif "k_i_force" in gains:
                delay = sized_for.get("loop_delay", 1)
                lines.append(
                    f"the force loop's k_i_force = {gains['k_i_force']:.4g} 1/s is "
                    f"{gains.get('force_loop_fraction', 0.5):g} of its discrete bound for a "
                    f"delay of {delay} control period(s): raise [controller] "
                    "force_loop_fraction towards 1, or give it a sensor of less delay "
                    "([world.sensors.force] rate, latency)"
                )
    if "constraint" in failing and metadata.get("plant", {}).get("kind") == "rigid":
        lines.append(
            f"the arm drifts off its surface: shorten [simulation] dt (now "
            f"{metadata.get('dt', float('nan')):g} s)"
        )
    return lines
