"""Cost of one plant step and one closed-loop step, next to Pinocchio's forwardDynamics.

Run: ``python benchmarks/bench_steps.py``. Prints µs per call (best of 5 repeats).
"""

from __future__ import annotations

import timeit

import numpy as np
import pinocchio as pin

import robots
from constraints import Plane, SurfaceConstraint
from hybridctl.controllers import Command, ControllerInput, FNNSlidingModeController
from hybridctl.integrators import semi_implicit_euler_step
from hybridctl.plant import JointFriction, PaperDisturbance, RigidPlant
from hybridctl.references import IndependentTrajectory, PaperReference


def best_us(function, number: int) -> float:
    return min(timeit.repeat(function, number=number, repeat=5)) / number * 1e6


def case(name: str):
    if name == "paper_2link":
        arm = robots.load(name)
        constraint = SurfaceConstraint(
            arm, Plane([0, 0, 0], [1, 0, 0]), independent_joints=["joint1"], branch_hint=[1, -2]
        )
        q = np.array([0.4, np.pi - 0.8])
        reference = PaperReference()
        disturbance = PaperDisturbance()
    else:
        arm = robots.load(name)
        q0 = arm.random_configuration(np.random.default_rng(0))
        constraint = SurfaceConstraint(arm, Plane(arm.frame_position(q0), [0.0, 0.0, 1.0]))
        q = constraint.project(q0)
        k = constraint.n_independent
        reference = IndependentTrajectory(
            lambda t: q[constraint.independent_q_indices] + 0.1 * np.sin(t) * np.ones(k),
            lambda t: 0.1 * np.cos(t) * np.ones(k),
            lambda t: -0.1 * np.sin(t) * np.ones(k),
            np.array([10.0]),
        )
        disturbance = None
    v = constraint.tangent_velocity(q, np.random.default_rng(1).normal(size=arm.nv))
    return arm, constraint, q, v, reference, disturbance


def main() -> None:
    print(f"{'arm':<12} {'pin.forwardDynamics':>20} {'rigid kkt':>10} {'rigid reduced':>14} "
          f"{'closed loop':>12}   [µs per step]")
    for name in ("paper_2link", "ur5"):
        arm, constraint, q, v, reference, disturbance = case(name)
        model, data = arm.model, arm.model.createData()
        tau = np.ones(arm.nv)
        J = constraint.jacobian(q)
        gamma = constraint.jacobian_dot_times_v(q, v)
        n = 20000
        fd = best_us(lambda: pin.forwardDynamics(model, data, q, v, tau, J, gamma, 0.0), n)
        friction = JointFriction(0.5, 0.3)
        command = Command(tau)
        results = [fd]
        for formulation in ("kkt", "reduced"):
            plant = RigidPlant(constraint, friction, disturbance, formulation=formulation)
            velocity = v.copy()

            def plant_step(plant=plant, velocity=velocity):
                velocity[0] += 1e-12  # defeat the evaluation cache: every step is a new state
                q1, v1, _ = semi_implicit_euler_step(plant, 0.0, q, velocity, command, None, 1e-4)
                plant.correct(q1, v1)

            results.append(best_us(plant_step, n // 4))
        plant = RigidPlant(constraint, friction, disturbance, formulation="reduced")
        controller = FNNSlidingModeController(constraint, reference)
        clock = [0.0]
        velocity = v.copy()

        def closed_loop_step():
            clock[0] += 1e-4
            velocity[0] += 1e-12
            cmd = controller(clock[0], ControllerInput(q, velocity, np.zeros(1)))
            q1, v1, _ = semi_implicit_euler_step(plant, clock[0], q, velocity, cmd, None, 1e-4)
            plant.correct(q1, v1)

        results.append(best_us(closed_loop_step, n // 4))
        print(f"{name:<12} {results[0]:>20.1f} {results[1]:>10.1f} {results[2]:>14.1f} "
              f"{results[3]:>12.1f}")


if __name__ == "__main__":
    main()
