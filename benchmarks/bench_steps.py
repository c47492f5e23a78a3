"""Cost of one plant step and one closed-loop step, next to Pinocchio's forwardDynamics.

Run: ``python benchmarks/bench_steps.py``. Prints µs per call (best of 5 repeats) for the
paper's arm, the UR5 of ``ur5-plane`` and the Panda of ``panda-sphere``:

- ``pin.forwardDynamics``: Pinocchio's own constrained forward dynamics on the same state;
- ``rigid kkt`` / ``rigid reduced``: one semi-implicit Euler step of the rigid plant plus its
  post-step correction, with a fresh state each call (no cached evaluation);
- ``closed loop``: the wall time of a real ``simulate()`` run of the scenario (controller,
  plant step, correction, logging) divided by its number of steps (best of 3 runs).
"""

from __future__ import annotations

import logging
import time
import timeit

import numpy as np
import pinocchio as pin

from hybridctl.controllers import Command
from hybridctl.integrators import semi_implicit_euler_step
from hybridctl.plant import RigidPlant
from hybridctl.scenarios import get_scenario

CASES = {"paper_2link": "paper", "ur5": "ur5-plane", "panda": "panda-sphere"}


def best_us(function, number: int) -> float:
    """Best of 5 repeats, in µs per call."""
    return min(timeit.repeat(function, number=number, repeat=5)) / number * 1e6


def main() -> None:
    logging.disable(logging.WARNING)  # the paper's start logs its rank loss on every run
    print(
        f"{'arm':<12} {'pin.forwardDynamics':>20} {'rigid kkt':>10} {'rigid reduced':>14} "
        f"{'closed loop':>12}   [µs per step]"
    )
    for arm_name, scenario_name in CASES.items():
        scenario = get_scenario(scenario_name, t_end=1.0)
        constraint = scenario.constraint
        arm = constraint.robot
        q = scenario.q0 if arm_name != "paper_2link" else np.array([0.4, np.pi - 0.8])
        v = constraint.tangent_velocity(q, np.random.default_rng(1).normal(size=arm.nv))
        model, data = arm.model, arm.model.createData()
        tau = np.ones(arm.nv)
        J = constraint.jacobian(q)
        gamma = constraint.jacobian_dot_times_v(q, v)
        n = 20000
        figures = [best_us(lambda: pin.forwardDynamics(model, data, q, v, tau, J, gamma, 0.0), n)]
        command = Command(tau)
        for formulation in ("kkt", "reduced"):
            plant = RigidPlant(
                constraint,
                scenario.plant.friction,
                scenario.plant.disturbance,
                formulation=formulation,
            )
            velocity = v.copy()

            def plant_step(plant=plant, velocity=velocity):
                velocity[0] += 1e-12  # a new state every call: no cached evaluation
                q1, v1, _ = semi_implicit_euler_step(plant, 0.0, q, velocity, command, None, 1e-4)
                plant.correct(q1, v1)

            figures.append(best_us(plant_step, n // 4))
        steps = round(scenario.t_end / scenario.dt) + 1
        runs = []
        for _ in range(3):
            start = time.perf_counter()
            scenario.run(progress=False)
            runs.append((time.perf_counter() - start) / steps * 1e6)
        figures.append(min(runs))
        print(
            f"{arm_name:<12} {figures[0]:>20.1f} {figures[1]:>10.1f} {figures[2]:>14.1f} "
            f"{figures[3]:>12.1f}"
        )


if __name__ == "__main__":
    main()
