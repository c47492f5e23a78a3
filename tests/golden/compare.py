"""How a run is compared with a golden trace, and the runs that have one.

A trace's deviation is max |actual − golden| / max |golden| over the whole trace of a signal
(each signal on its own scale: τ in N·m, λ in N, Φ in m). Its bound, :data:`TRACE_TOLERANCE`,
comes from the spread measured across CPUs, code generations and library versions
(``tests/golden/spread.py``; docs/design.md, "Golden traces"); the rank-loss flags must match
exactly.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from golden.make_goldens import (
    PAPER_CONTROLLERS,
    PAPER_T_END,
    SHORT_SCENARIOS,
    SHORT_T_END,
    SIGNALS,
    two_plane_spec,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

GOLDEN = Path(__file__).resolve().parent

TRACE_TOLERANCE = 1e-9
"""Bound on a trace's deviation [-] (relative to the trace's own peak, or its floor in
:data:`SCALE_FLOORS`). The largest deviation
measured between the machine that made the goldens and an AMD EPYC (Zen 5) with Pinocchio 4.1,
under numba's host and ``generic`` targets alike, is 1.8e-11 (panda-sphere's v_d; docs/design.md);
a gain changed by 1e-6 of its value moves the traces by far more (tests/test_golden.py)."""

EXACT_SIGNALS = ("rank_deficient",)
"""Signals compared exactly (flags)."""

SCALE_FLOORS = {"phi": 1e-3}
"""The smallest scale of a signal whose trace is rounding noise on a correct run: Φ stays within
1e-9 of zero, so its deviation is taken against 1 mm (1e-12 m at the tolerance)."""


def deviation(actual: np.ndarray, expected: np.ndarray, floor: float = 0.0) -> float:
    """max |actual − expected| / max(max |expected|, floor) (against 1 where both are zero);
    ``inf`` for a shape mismatch or a non-finite value."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    if actual.shape != expected.shape:
        return float("inf")
    difference = np.abs(actual - expected)
    if not np.isfinite(difference).all():
        return float("inf")
    scale = max(float(np.abs(expected).max(initial=0.0)), floor)
    return float(difference.max(initial=0.0)) / (scale if scale > 0.0 else 1.0)


def trace_deviations(result: Any, controller: Any, golden_name: str) -> dict[str, float]:
    """Each signal's deviation from the golden ``golden_name`` (and the FNN's final W, c, b as
    ``fnn_W``, …); an exact signal's figure is the number of samples that differ."""
    golden = np.load(GOLDEN / f"{golden_name}.npz")
    deviations: dict[str, float] = {}
    for signal in SIGNALS:
        expected, actual = golden[signal], np.asarray(getattr(result, signal))
        if signal in EXACT_SIGNALS:
            same_shape = actual.shape == expected.shape
            deviations[signal] = float(np.sum(actual != expected)) if same_shape else np.inf
        else:
            deviations[signal] = deviation(actual, expected, SCALE_FLOORS.get(signal, 0.0))
    if "fnn_W" in golden.files:
        state = controller.state
        for name in ("W", "c", "b"):
            deviations[f"fnn_{name}"] = deviation(getattr(state, name), golden[f"fnn_{name}"])
    return deviations


def assert_matches(result: Any, controller: Any, golden_name: str) -> None:
    """Every signal within :data:`TRACE_TOLERANCE` of the golden, the flags exactly."""
    deviations = trace_deviations(result, controller, golden_name)
    failed = {
        signal: value
        for signal, value in deviations.items()
        if (value != 0.0 if signal in EXACT_SIGNALS else not value <= TRACE_TOLERANCE)
    }
    assert not failed, (
        f"{golden_name}: deviation beyond {TRACE_TOLERANCE:g} of the trace's peak "
        f"(flags: samples that differ): {failed}"
    )


def run(scenario: Any, stepper: str = "compiled") -> Any:
    """The scenario's run as the goldens were made (its sensor, no world)."""
    from hybridctl import Hardware, SimulationOptions, simulate

    return simulate(
        scenario.plant, scenario.controller, scenario.q0, scenario.v0,
        t_end=scenario.t_end, dt=scenario.dt, hardware=Hardware(sensor=scenario.sensor),
        options=SimulationOptions(stepper=stepper),
    )  # fmt: skip


def as_recorded(spec: dict, *, force_sign: float = -1.0) -> dict:
    """The spec as the traces were recorded: its [reference] force times ``force_sign`` and the
    reference sampled two samples past t_end, as it was then (today 0.25 s past, so that its
    spline's clamped end does not bend q̇_d inside the run).

    The traces were recorded when ``force`` was λ_d itself (a surface that pulls the tool);
    today ``force`` is the surface's push and λ_d = −force · sign φ(x(posture)) = −force on
    these surfaces, so ``force_sign = −1`` gives the recorded λ_d (the loop's arithmetic is what
    the goldens check, not the sign of the command) and +1 its opposite."""
    force = spec["reference"]["force"]
    scaled = [force_sign * f for f in force] if isinstance(force, list) else force_sign * force
    spec["reference"]["force"] = scaled
    spec["reference"]["end_margin"] = 2 * spec["reference"].get("sample_dt", 2e-3)
    return spec


RECORDED_CONTROLLERS = tomllib.loads((GOLDEN / "recorded_controllers.toml").read_text())
"""The shipped files' [controller] tables when the traces were recorded, by scenario."""


def shipped_scenario(name: str, *, force_sign: float = -1.0, **controller: Any) -> Any:
    """A shipped scenario (or ``ur5-two-planes``) as recorded (:func:`as_recorded`, the
    controller of :data:`RECORDED_CONTROLLERS`), that table updated with ``controller``."""
    from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec

    spec = two_plane_spec() if name == "ur5-two-planes" else load_spec(SCENARIO_FILES[name])
    spec = as_recorded(spec, force_sign=force_sign)
    recorded = RECORDED_CONTROLLERS["ur5-plane" if name == "ur5-two-planes" else name]
    spec["controller"] = dict(recorded) | controller
    return build_scenario(spec, t_end=SHORT_T_END)


def paper_scenario(controller: str) -> Any:
    """The paper's case with ``controller`` over the golden's duration."""
    from hybridctl.scenarios import get_scenario

    return get_scenario("paper", controller=controller, t_end=PAPER_T_END)


def golden_cases() -> Iterator[tuple[str, Callable[[], tuple[Any, Any, str]]]]:
    """(case name, a function that runs it and returns (result, controller, golden name)) for
    every golden comparison that ``tests/test_golden.py`` makes."""
    for controller in PAPER_CONTROLLERS:
        for stepper in ("compiled", "object"):
            for path in ("generic", "compiled"):

                def paper(controller: str = controller, stepper: str = stepper, path: str = path):
                    scenario = paper_scenario(controller)
                    return run(scenario, stepper), scenario.controller, f"paper-{controller}-{path}"

                yield f"paper-{controller}-{stepper}-vs-{path}", paper
    for name in (*SHORT_SCENARIOS, "ur5-two-planes"):

        def short(name: str = name):
            scenario = shipped_scenario(name)
            return run(scenario), scenario.controller, name

        yield name, short
