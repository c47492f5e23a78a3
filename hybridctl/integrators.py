"""Fixed-step integrators on the configuration manifold (q ⊕ dt·v through Pinocchio).

The command is held over the step (zero-order hold, as a digital controller does); every stage
of a multi-stage method solves the plant, including the ideal-sensor force loop, at its own state.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hybridctl.controllers.base import Command
from hybridctl.plant.base import Plant, PlantEvaluation

__all__ = ["INTEGRATORS", "StepFunction", "rk4_step", "semi_implicit_euler_step"]

StepFunction = Callable[
    [Plant, float, np.ndarray, np.ndarray, Command, "np.ndarray | None", float],
    tuple[np.ndarray, np.ndarray, PlantEvaluation],
]


def semi_implicit_euler_step(
    plant: Plant,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
    command: Command,
    lam_measured: np.ndarray | None,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, PlantEvaluation]:
    """v⁺ = v + dt q̈(t, q, v);  q⁺ = q ⊕ dt v⁺ (symplectic Euler). Returns q⁺, v⁺ and q̈, λ at t."""
    evaluation = plant.evaluate(t, q, v, command, lam_measured)
    v_next = v + dt * evaluation.a
    q_next = plant.robot.integrate(q, dt * v_next, check=False)
    return q_next, v_next, evaluation


def rk4_step(
    plant: Plant,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
    command: Command,
    lam_measured: np.ndarray | None,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, PlantEvaluation]:
    """Classical Runge–Kutta 4 in the tangent space at q. Returns q⁺, v⁺ and the stage-1 result."""
    robot = plant.robot
    half = 0.5 * dt
    e1 = plant.evaluate(t, q, v, command, lam_measured)
    v2 = v + half * e1.a
    e2 = plant.evaluate(
        t + half, robot.integrate(q, half * v, check=False), v2, command, lam_measured
    )
    v3 = v + half * e2.a
    e3 = plant.evaluate(
        t + half, robot.integrate(q, half * v2, check=False), v3, command, lam_measured
    )
    v4 = v + dt * e3.a
    e4 = plant.evaluate(t + dt, robot.integrate(q, dt * v3, check=False), v4, command, lam_measured)
    q_next = robot.integrate(q, (dt / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4), check=False)
    v_next = v + (dt / 6.0) * (e1.a + 2.0 * e2.a + 2.0 * e3.a + e4.a)
    return q_next, v_next, e1


INTEGRATORS: dict[str, StepFunction] = {
    "semi-implicit-euler": semi_implicit_euler_step,
    "rk4": rk4_step,
}
"""The integrators by name."""
