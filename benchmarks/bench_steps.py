"""Cost of one closed-loop step, beside Pinocchio's share of it and a MuJoCo + Python peer.

Run: ``python benchmarks/bench_steps.py``. Prints µs per step for the paper's arm, the UR5 of
``ur5-plane`` and the Panda of ``panda-sphere``:

- ``closed loop``: the cost of one more step of a real ``simulate()`` run of the scenario
  (controller, plant step, post-step correction, logging; compiled stepper): the difference of
  the wall times of a 3 s and a 1 s run over their difference in steps, each the best of 3, so
  that the run's fixed cost (the reference table, the stepper's set-up: a few ms) is left out;
- ``object``: the same run object by object (``SimulationOptions(stepper="object")``, the path
  of a user's own Python components), best of 2 on 0.2 s;
- ``python law``: a plain-Python controller (a joint PD plus the force feedforward, written with
  numpy in ``compute``) on the same plant, which takes the object path;
- ``pinocchio``: Pinocchio's two passes of a step on the same state (CRBA in the world convention
  and the nonlinear effects: :meth:`robots.Robot.compute_terms`); a step that corrects its
  position back onto the surface adds a CRBA per Newton step and the nonlinear effects once more;
- ``mujoco peer`` (paper arm only): MuJoCo + a Python sliding-mode law at dt = 1e-4
  (``benchmarks/mujoco_peer.py``), skipped with a message when mujoco is not installed.

Then the cost of orientation rows on the compiled step: one more step of ur5-plane's table
(m = 1) and of the same table with the pad's axis along its normal (``AxisAlignment``, m = 3),
the same law (``fnn-smc-sampled``, the registry's gains), reference (a 0.05 rad sine of every
independent coordinate, sampled once before the timed runs: :class:`TabledReference`) and step
(ur5-plane's dt), measured as ``closed loop`` but in the process's CPU time, the runs of the
two interleaved, best of 5 (``python benchmarks/bench_steps.py --rows`` for these alone).
"""

from __future__ import annotations

import logging
import sys
import time
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np

from constraints import AxisAlignment, CombinedConstraint, SurfaceConstraint
from hybridctl import Hardware, SimulationOptions, registry, simulate
from hybridctl.controllers import Command, Controller
from hybridctl.plant import RigidPlant
from hybridctl.references.base import Reference, ReferenceSample, ReferenceTable
from hybridctl.scenarios import get_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from mujoco_peer import mujoco_peer_us_per_step
from sine_reference import independent_sine

CASES = {"paper_2link": "paper", "ur5": "ur5-plane", "panda": "panda-sphere"}


class PythonLaw(Controller):
    """A plain-Python law: joint damping and the desired normal force through J_Φᵀ."""

    def __init__(self, constraint, force: float) -> None:
        self.constraint = constraint
        self._force = np.full(constraint.m, force)

    def compute(self, t, state):
        J = self.constraint.jacobian(state.q)
        return Command(-2.0 * state.v + J.T @ self._force)


def best_run(scenario, runs: int, controller=None, stepper: str = "auto") -> tuple[float, int]:
    """Best wall time of ``runs`` simulations [s], and their number of steps."""
    steps = round(scenario.t_end / scenario.dt) + 1
    law = scenario.controller if controller is None else controller
    best = np.inf
    for _ in range(runs):
        start = time.perf_counter()
        simulate(
            scenario.plant, law, scenario.q0, scenario.v0, t_end=scenario.t_end,
            dt=scenario.dt, hardware=Hardware(sensor=scenario.sensor),
            options=SimulationOptions(stepper=stepper),
        )  # fmt: skip
        best = min(best, time.perf_counter() - start)
    return best, steps


def per_step(scenario, runs: int, controller=None, stepper: str = "auto") -> float:
    """Best wall time of ``runs`` simulations, per step [µs]."""
    seconds, steps = best_run(scenario, runs, controller, stepper)
    return seconds / steps * 1e6


def marginal_step(name: str) -> float:
    """The cost of one more step [µs] (the module docstring)."""
    short, short_steps = best_run(get_scenario(name, t_end=1.0), 3)
    long, long_steps = best_run(get_scenario(name, t_end=3.0), 3)
    return (long - short) / (long_steps - short_steps) * 1e6


def main() -> None:
    logging.disable(logging.WARNING)  # the paper's start logs its rank loss on every run
    print(
        f"{'arm':<12} {'closed loop':>12} {'object':>8} {'python law':>11} {'pinocchio':>10} "
        f"{'mujoco peer':>12}   [µs per step]"
    )
    for arm_name, scenario_name in CASES.items():
        per_step(get_scenario(scenario_name, t_end=0.2), 1)  # compile and warm up
        compiled = marginal_step(scenario_name)
        short = get_scenario(scenario_name, t_end=0.2)
        objects = per_step(short, 2, stepper="object")
        law = PythonLaw(short.constraint, 5.0)
        python_law = per_step(short, 2, controller=law)
        constraint = short.constraint
        robot = constraint.robot
        q = short.q0 if arm_name != "paper_2link" else np.array([0.4, np.pi - 0.8])
        v = constraint.tangent_velocity(q, np.random.default_rng(1).normal(size=robot.nv))
        pinocchio = (
            min(timeit.repeat(lambda: robot.compute_terms(q, v), number=20000, repeat=5))
            / 20000
            * 1e6
        )
        peer = mujoco_peer_us_per_step() if arm_name == "paper_2link" else None
        peer_text = "—" if peer is None else f"{peer:.1f}"
        print(
            f"{arm_name:<12} {compiled:>12.1f} {objects:>8.1f} {python_law:>11.1f} "
            f"{pinocchio:>10.1f} {peer_text:>12}"
        )
    print()
    rows()


def rows() -> None:
    """The orientation rows' comparison (the module docstring)."""
    print(f"{'ur5 plane':<24} {'closed loop':>12}   [µs per step, CPU time]")
    cases = {"m = 1": pad_run(with_axis=False), "m = 3 (+ AxisAlignment)": pad_run(with_axis=True)}
    for run in cases.values():
        run(0.2)  # compile and warm up
    best = {(name, t_end): (np.inf, 0) for name in cases for t_end in (1.0, 3.0)}
    for _ in range(5):  # interleaved, so that both see the same load
        for name, run in cases.items():
            for t_end in (1.0, 3.0):
                best[name, t_end] = min(best[name, t_end], run(t_end))
    marginal = {}
    for name in cases:
        (short, short_steps), (long, long_steps) = best[name, 1.0], best[name, 3.0]
        marginal[name] = (long - short) / (long_steps - short_steps) * 1e6
        print(f"{name:<24} {marginal[name]:>12.1f}")
    ratio = marginal["m = 3 (+ AxisAlignment)"] / marginal["m = 1"]
    print(f"{'ratio m = 3 / m = 1':<24} {ratio:>12.2f}")


class TabledReference(Reference):
    """A reference sampled once on a grid of step dt up to t_end [s], then served from its
    table, so that a timed run does not sample it again (its q_d by Newton on the constraint,
    in Python, costs more than a step)."""

    def __init__(self, reference: Reference, dt: float, t_end: float, nq: int, nv: int) -> None:
        self._dt = dt
        self._table = reference.sample(np.arange(round(t_end / dt) + 1) * dt, nq, nv)

    def sample(self, times: np.ndarray, nq: int, nv: int) -> ReferenceTable:
        n = len(times)
        return ReferenceTable(*(np.ascontiguousarray(column[:n]) for column in self._table))

    def at(self, t: float) -> ReferenceSample:
        k, table = round(t / self._dt), self._table
        return ReferenceSample(
            table.q_a[k], table.v_a[k], table.a_a[k], table.lam[k], table.q[k], table.v[k]
        )


ORIENTATION_LAW = "fnn-smc-sampled"
"""The law of the orientation rows' comparison."""


def pad_run(with_axis: bool) -> Callable[[float], tuple[float, int]]:
    """A timed run of ur5-plane's table, with or without the pad's axis (the module
    docstring): t_end [s] → (the process's CPU time [s], the number of steps)."""
    scenario = get_scenario("ur5-plane", t_end=0.2)
    arm = scenario.constraint.robot
    (table,) = scenario.constraint.surfaces
    point = SurfaceConstraint(arm, table, "tool0")
    axis = [AxisAlignment(arm, "tool0", "-z", table)] if with_axis else []
    constraint = CombinedConstraint([point, *axis]) if with_axis else point
    q0 = constraint.project(scenario.q0)
    force = np.concatenate([[-10.0], np.zeros(constraint.m - 1)])  # [N], [N·m]
    sine = independent_sine(constraint, q0, force)
    reference = TabledReference(sine, scenario.dt, 3.0, arm.nq, arm.nv)

    def run(t_end: float) -> tuple[float, int]:
        controller = registry.controller(ORIENTATION_LAW, constraint, reference)
        start = time.process_time()
        result = simulate(RigidPlant(constraint), controller, q0, t_end=t_end, dt=scenario.dt)
        seconds = time.process_time() - start
        if result.metadata["stepper"] != "compiled":
            raise RuntimeError(f"the run took the {result.metadata['stepper']} stepper")
        return seconds, len(result.t)

    return run


if __name__ == "__main__":
    if sys.argv[1:] == ["--rows"]:
        logging.disable(logging.WARNING)
        rows()
    else:
        main()
