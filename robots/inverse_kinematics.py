r"""Inverse kinematics of a point of the arm within the joint limits, with Pink.

Each iteration solves Pink's quadratic program (Caron et al., ``pin-pink``)

.. math::

    \min_{Δq} \; \| J_x Δq + (x(q) − x_d) \|^2 + w_p \| Δq − (q_{posture} ⊖ q) \|^2
    + μ \|Δq\|^2 \quad \text{s.t.} \quad θ_{min} ≤ θ(q ⊕ Δq) ≤ θ_{max}

(the limits linearised with a gain, Pink's ``ConfigurationLimit``), then q ← q ⊕ Δq, clipped into
the limits (the QP solver's feasibility tolerance, ≈ 1e-9, would otherwise remain). A first
phase with the posture term (weight w_p) settles the redundant joints near the posture; a second
one without it puts the point on its target to the tolerance. Joints whose URDF range is empty
and continuous joints have no limit. Imported only when a limit is in the way (Pink and its QP
solver take a fraction of a second to import).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import pink
import pinocchio as pin
from pink.limits import ConfigurationLimit
from pink.tasks import PostureTask, Task

from robots.exceptions import InvalidRobotParameter, InvalidStateError
from robots.robot import Robot

__all__ = ["LimitedPointIK", "PointIKResult"]

_POINT_FRAME = "hybridctl_ik_point"
_SOLVERS = ("daqp", "quadprog", "proxqp", "osqp")


class PointIKResult(NamedTuple):
    """The outcome of :meth:`LimitedPointIK.solve`."""

    q: np.ndarray
    """Configuration reached (nq,), within the joint limits."""
    error: float
    """‖x(q) − x_d‖ left [m]."""
    at_limit: dict[str, tuple[float, float, float]]
    """Joints at one of their limits (within 1e-6): name → (coordinate, lower, upper)."""


class _PointTask(Task):  # type: ignore[misc]
    """Pink task: the world position of a frame's origin, e = x(q) − x_d (3,) [m]."""

    def __init__(self, frame: str, target: np.ndarray) -> None:
        super().__init__(cost=1.0)
        self.frame = frame
        self.target = target

    def compute_error(self, configuration: pink.Configuration) -> np.ndarray:
        placement = configuration.get_transform_frame_to_world(self.frame)
        return np.asarray(placement.translation - self.target)

    def compute_jacobian(self, configuration: pink.Configuration) -> np.ndarray:
        placement = configuration.get_transform_frame_to_world(self.frame)
        local = configuration.get_frame_jacobian(self.frame)  # body frame, (linear; angular)
        return np.asarray(placement.rotation @ local[:3])

    def __repr__(self) -> str:
        return f"_PointTask(frame={self.frame!r}, target={self.target.tolist()})"


class LimitedPointIK:
    """Place a point of the arm at targets without leaving the joint limits.

    Args:
        robot: the arm (its model is copied, with an operational frame at the point; the
            robot's own model is left untouched).
        frame: frame of the point; the end effector by default.
        offset: the point in the frame's coordinates (3,) [m]; the frame origin by default.
        posture_weight: w_p, the weight of the posture term beside the point term [m²/rad²].
        solver: a qpsolvers solver name; the first installed of daqp, quadprog, proxqp, osqp.

    Raises:
        InvalidRobotParameter: no QP solver is installed (the message says which to install).
    """

    def __init__(
        self,
        robot: Robot,
        frame: str | None = None,
        offset: Any = None,
        *,
        posture_weight: float = 1e-3,
        solver: str | None = None,
    ) -> None:
        import qpsolvers  # a dependency of pin-pink

        available = [name for name in _SOLVERS if name in qpsolvers.available_solvers]
        if solver is None and not available:
            raise InvalidRobotParameter(
                "inverse kinematics within joint limits needs a QP solver: pip install daqp "
                "(or quadprog, proxsuite)"
            )
        self.solver = solver or available[0]
        self.robot = robot
        model = pin.Model(robot.model)
        body = model.frames[robot.frame_id(frame)]
        point = np.zeros(3) if offset is None else np.asarray(offset, dtype=float).reshape(3)
        model.addFrame(
            pin.Frame(
                _POINT_FRAME,
                body.parentJoint,
                robot.frame_id(frame),
                body.placement * pin.SE3(np.eye(3), point),
                pin.FrameType.OP_FRAME,
            )
        )
        self._model = model
        self._data = model.createData()
        self._limits = [ConfigurationLimit(model, config_limit_gain=0.5)]
        self._posture_weight = float(posture_weight)
        self._lower, self._upper = robot.joint_limits

    def _step(self, configuration: pink.Configuration, tasks: list[Task]) -> np.ndarray:
        velocity = pink.solve_ik(
            configuration, tasks, 1.0, solver=self.solver, damping=1e-12, limits=self._limits
        )
        configuration.integrate_inplace(velocity, 1.0)
        theta = self.robot.coordinates(configuration.q)
        clipped = np.clip(theta, self._lower, self._upper)
        if (clipped != theta).any():  # the QP solver's feasibility tolerance (≈ 1e-9)
            outside = np.flatnonzero(clipped != theta)
            q = self.robot.with_coordinates(configuration.q, outside, clipped[outside])
            configuration.update(q)
        return np.asarray(velocity)

    def solve(
        self,
        q: np.ndarray,
        target: np.ndarray,
        posture: np.ndarray,
        *,
        tolerance: float = 1e-11,
        max_iterations: int = 200,
    ) -> PointIKResult:
        """Move from q (nq, within the limits) towards the point target (3,) [m].

        Raises:
            InvalidStateError: q is outside the joint limits (Pink's linearised limits need a
                start inside them).
        """
        robot = self.robot
        q = robot.check_configuration(q)
        outside = robot.limit_violations(q)
        if outside:
            raise InvalidStateError(
                "inverse kinematics within the joint limits must start within them; outside: "
                + ", ".join(
                    f"'{name}' = {value:.6g} not in [{low:.6g}, {high:.6g}]"
                    for name, (value, low, high) in outside.items()
                )
            )
        configuration = pink.Configuration(self._model, self._data, q.copy())
        point = _PointTask(_POINT_FRAME, np.asarray(target, dtype=float))
        posture_task = PostureTask(cost=float(np.sqrt(self._posture_weight)))
        posture_task.set_target(np.asarray(posture, dtype=float))
        for _ in range(max_iterations):  # point and posture
            if np.abs(self._step(configuration, [point, posture_task])).max() < 1e-10:
                break
        error = float(np.linalg.norm(point.compute_error(configuration)))
        for _ in range(max_iterations):  # the point alone, to the tolerance
            if error <= tolerance:
                break
            self._step(configuration, [point])
            error = float(np.linalg.norm(point.compute_error(configuration)))
        reached = np.array(configuration.q)
        theta = robot.coordinates(reached)
        lower, upper = robot.joint_limits
        near = np.flatnonzero((theta - lower < 1e-6) | (upper - theta < 1e-6))
        names = robot.velocity_joint_names
        at_limit = {
            names[i]: (float(theta[i]), float(lower[i]), float(upper[i])) for i in near.tolist()
        }
        return PointIKResult(reached, error, at_limit)
