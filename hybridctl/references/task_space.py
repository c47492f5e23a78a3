r"""Task-space references: a path of the constrained point on the surface → independent coordinates.

The user gives x_d(t) (3,) [m] for the constrained point and a desired contact force λ_d(t).
The path is first put on the surface (each point moved along the surface normal by Newton on
φ), then turned into joint space by inverse kinematics on the constraint manifold, sample by
sample (warm-started, so the solution is continuous):

.. math::

    Δq = J_x^+ (x_d − x(q)) + (I − J_x^+ J_x)\, k_p (q_{posture} − q),

a damped least-squares step on the point's position whose null-space term resolves the
redundancy of a 6–7-joint arm by staying near a posture (the documented secondary objective).

Joint limits. A solution outside the joint limits (:attr:`robots.Robot.joint_limits`) is solved
again from the previous sample by Pink's task-based inverse kinematics, which keeps every joint
within its limits (:class:`robots.inverse_kinematics.LimitedPointIK`: the same point and posture
objectives in a quadratic program with the linearised limits). Where no limit is in the way the
damped least-squares solution is kept as it is: Pink's weighted objective converges to another
point of the redundant solution set, so using it everywhere would change every shipped
reference, for no gain where no limit is active. A path that cannot be followed within the
limits raises :class:`~hybridctl.exceptions.ScenarioError` naming the joints at their limits.

A :class:`~constraints.CombinedConstraint` (a pad held flat: the point on its surfaces and
rows on the tool's rotation) takes the path on its point's surfaces
(:meth:`~constraints.CombinedConstraint.point_surfaces`), and the inverse kinematics solves
the point and the other rows Φ_h(q) = 0 together: the task is y = (x, Φ_h), its residual
(x_d − x, −Φ_h) and its Jacobian [J_x; J_h], in the same damped least-squares step.

Each solution is finally projected onto Φ(q) = 0 with the independent coordinates held. The
joint coordinates of the samples (:meth:`robots.Robot.coordinates`: the angle of a continuous
joint, unwrapped along the path, in place of its (cos θ, sin θ)) are interpolated by cubic
splines, which give the reference q_a, q̇_a, q̈_a per independent velocity coordinate, and q_d, v_d,
at any t. The force reference rises from 0 with a smooth ramp.

The path is any function of t: ``circle_path``, ``line_path``, or a pattern of
:mod:`~hybridctl.references.patterns` (raster, spiral, Lissajous figure, waypoints), which also
gives its duration (the default ``t_end``) and its description. The force is a constant, a
function of t, or a :class:`~hybridctl.references.forces.ForceProfile` (ramp, approach, steps,
per waypoint …), which states λ_d(t) itself: no ``force_ramp`` is applied to it unless one is
given.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from constraints import Constraint, tool_point
from constraints.linalg import MINIMUM_NORM_DAMPING, damped_minimum_norm, solve
from hybridctl.budget import check_count
from hybridctl.exceptions import InvalidParameterError, ScenarioError
from hybridctl.references.base import Reference, ReferenceSample, ReferenceTable, no_task_space
from hybridctl.references.cubic_spline import clamped_cubic_coefficients, evaluate_cubics
from hybridctl.references.forces import ForceProfile
from hybridctl.references.patterns import SurfacePath
from hybridctl.references.timing import smooth_ramp

__all__ = ["TaskSpaceReference", "circle_path", "line_path", "smooth_ramp", "task_newton_step"]

logger = logging.getLogger(__name__)


IK_STARTS = 8
"""How many starts the inverse kinematics of a path's first point tries: the posture, then
configurations drawn within the joint limits (:data:`IK_SEED`)."""

IK_SEED = 20_241_224
"""The seed of those draws: a path's first configuration does not depend on the run."""


def _describe_limits(joints: dict[str, tuple[float, float, float]]) -> str:
    """'quill' = 0.45 (limits [0, 0.4]), … for an error message."""
    if not joints:
        return "no joint at a limit"
    return ", ".join(
        f"'{name}' = {value:.4g} (limits [{lower:.4g}, {upper:.4g}])"
        for name, (value, lower, upper) in joints.items()
    )


def circle_path(
    center: Any, radius: float, normal: Any, period: float, ramp: float = 1.0, phase: float = 0.0
) -> Callable[[float], np.ndarray]:
    """A circle of ``radius`` [m] about ``center`` in the plane normal to ``normal``, one turn
    per ``period`` [s]; the angular speed ramps up smoothly over ``ramp`` [s] from rest."""
    center = np.asarray(center, dtype=float)
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    omega = 2.0 * np.pi / period

    def angle(t: float) -> float:
        # ω ∫₀ᵗ ramp: the quintic ramp integrates to R (2.5 s⁴ − 3 s⁵ + s⁶), s = t/R, R/2 at s = 1
        if t <= 0.0:
            return phase
        if ramp <= 0.0:
            return phase + omega * t
        if t >= ramp:
            return phase + omega * (t - 0.5 * ramp)
        s = t / ramp
        return phase + omega * ramp * s**4 * (2.5 - 3.0 * s + s * s)

    def path(t: float) -> np.ndarray:
        a = angle(t)
        return center + radius * (np.cos(a) * e1 + np.sin(a) * e2)

    return path


def line_path(start: Any, end: Any, period: float) -> Callable[[float], np.ndarray]:
    """Back and forth between ``start`` and ``end`` [m], one return trip per ``period`` [s],
    with a cosine profile (at rest at both ends)."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)

    def path(t: float) -> np.ndarray:
        s = 0.5 * (1.0 - np.cos(2.0 * np.pi * t / period))
        return start + s * (end - start)

    return path


_BYTES_PER_SAMPLE = 8.0 * 40
"""What one IK sample of the path holds per coordinate [bytes]: its q and q̇, the splines'
coefficients and the solver's work, an upper bound."""

_FEWEST_SAMPLES = 3
"""The fewest intervals a path's clamped cubic splines are built on."""


@njit(cache=True)
def task_newton_step(J: np.ndarray, residual: np.ndarray, pull: np.ndarray) -> np.ndarray:
    r"""One step δq (nv,) of the reference's inverse kinematics on the task y (its rows J (r, nv)
    and what is left of it, ``residual`` (r,)), with the posture's pull p (nv,) in the task's
    null space:

    .. math:: δq = J^T (J J^T + μ^2 I)^{-1} \text{residual} + p − J^T (J J^T + 10^{-12} I)^{-1} J p,

    μ = 10⁻⁶ max(1, ‖J‖_F) (:func:`~constraints.linalg.damped_minimum_norm`); the second
    inverse is the regularised Gram matrix's, finite where J loses rank."""
    step = damped_minimum_norm(J, residual, 1e-6)
    gram = J @ J.T
    for i in range(gram.shape[0]):
        gram[i, i] += 1e-12
    return step + pull - J.T @ solve(gram, J @ pull)


class TaskSpaceReference(Reference):
    """A reference built from a path of the constrained point (see the module docstring).

    Args:
        constraint: the surface constraint (single surface or several), or a
            :class:`~constraints.CombinedConstraint` of the tool point's surfaces and other
            rows (:func:`~constraints.tool_point`), which the inverse kinematics also holds.
        path: x_d(t) (3,) [m], a function of t or a pattern (:class:`~hybridctl.references.
            patterns.SurfacePath`); points off the surface are moved onto it.
        force: λ_d [N] in the sign of eq. (1): a constant (m,), a function of t (checked at
            every call: finite, one number or m), or a :class:`~hybridctl.references.forces.
            ForceProfile`.
        t_end: the path is sampled on [0, t_end] [s]; a pattern's duration when None.
        posture: configuration (nq,) the redundancy is resolved towards; also the IK start;
            within the joint limits.
        sample_dt: spacing of the IK samples [s].
        end_margin: the path is sampled this long past t_end [s], so that the splines' clamped
            end (zero velocity) does not bend the reference inside the run.
        posture_gain: k_p of the null-space posture term [-].
        force_ramp: λ_d is multiplied by the quintic 0 → 1 over this time [s]; None: 0.5 s
            for a constant or a function, none for a ForceProfile (which states its own rise).

    Raises:
        InvalidParameterError: no ``t_end`` for a path function, a force of another size than 1
            or m, a force function whose value at t = 0 is not finite.
        InvalidConstraint: a constraint without a tool point on surfaces
            (:func:`~constraints.tool_point`).
        ScenarioError: a posture outside the joint limits, or a path point the arm cannot
            reach (within its limits): the message gives the time, the point, the distance left
            and the joints at their limits.
    """

    def __init__(
        self,
        constraint: Constraint,
        path: Callable[[float], np.ndarray] | SurfacePath,
        force: Any,
        *,
        t_end: float | None = None,
        posture: np.ndarray,
        sample_dt: float = 2e-3,
        end_margin: float = 0.25,
        posture_gain: float = 0.2,
        force_ramp: float | None = None,
    ) -> None:
        self.constraint = constraint
        self.tool, self._held = tool_point(constraint)
        self._path = path
        if t_end is None:
            if not isinstance(path, SurfacePath):
                raise InvalidParameterError(
                    "TaskSpaceReference needs t_end [s] for a path given as a function (a "
                    "pattern of hybridctl.references.patterns gives its own duration)"
                )
            t_end = path.duration
        self._profile: ForceProfile | None = None
        self._constant_force = np.zeros(0)  # read where no profile is
        if isinstance(force, ForceProfile) or callable(force):
            given = force if isinstance(force, ForceProfile) else ForceProfile.function(force)
            self._profile = given.bind(constraint.m)
        else:
            self._constant_force = np.atleast_1d(np.asarray(force, dtype=float))
        self._described_force = force if isinstance(force, ForceProfile) else None
        if force_ramp is None:
            force_ramp = 0.0 if isinstance(force, ForceProfile) else 0.5
        self.force_ramp = float(force_ramp)
        robot = constraint.robot
        span = t_end + end_margin
        samples = check_count(
            span / sample_dt,
            _BYTES_PER_SAMPLE * (robot.nq + robot.nv),
            "inverse-kinematics samples of the path",
            f"t_end + end_margin = {span:g} s at sample_dt = {sample_dt:g} s",
        )
        if samples < _FEWEST_SAMPLES:
            raise InvalidParameterError(
                f"sample_dt = {sample_dt:g} s leaves {samples + 1} sample(s) of the path over "
                f"t_end + end_margin = {span:g} s; its splines need {_FEWEST_SAMPLES + 1}: give "
                f"sample_dt ≤ {span / _FEWEST_SAMPLES:.3g} s"
            )
        times = np.arange(0.0, span, sample_dt)
        q = robot.check_configuration(posture).copy()
        posture = q.copy()
        outside = robot.limit_violations(posture)
        if outside:
            raise ScenarioError(
                f"the posture is outside the joint limits ({_describe_limits(outside)}): give a "
                "posture within them"
            )
        self._limited_ik: Any = None
        configurations = []
        points = []
        for t in times:
            target = self._on_surface(np.asarray(path(t), dtype=float))
            q = self._solve_ik(q, target, posture, posture_gain, float(t))
            configurations.append(q)
            points.append(target)
        self.times = times
        self.points = np.array(points)
        self.configurations = np.array(configurations)
        self.q0 = self.configurations[0].copy()
        self._k = constraint.n_independent
        self._continuous = bool(robot.continuous_joints)
        if not constraint.tangent.is_partitioned:  # choose the independent joints at q0
            constraint.tangent.ensure_partition(constraint.jacobian(self.q0))
        coordinates = robot.unwrapped_coordinates(self.configurations)  # = q when nq = nv
        table = np.hstack([coordinates[:, constraint.independent_indices], coordinates])
        self._step = float(times[1] - times[0])
        # piecewise cubics on the uniform grid: row i holds c3 … c0 of [t_i, t_i+1)
        self._coefficients = clamped_cubic_coefficients(table, self._step)
        self._point_coefficients = clamped_cubic_coefficients(self.points, self._step)

    def _on_surface(self, x: np.ndarray) -> np.ndarray:
        for _ in range(50):
            values = np.array([s.value(x) for s in self.tool.surfaces])
            if np.abs(values).max() < 1e-13:
                break
            gradients = np.array([s.gradient(x) for s in self.tool.surfaces])
            x = x - damped_minimum_norm(gradients, values, MINIMUM_NORM_DAMPING)
        return x

    def _solve_ik(
        self, q: np.ndarray, target: np.ndarray, posture: np.ndarray, gain: float, t: float
    ) -> np.ndarray:
        """The configuration (nq,) that puts the constrained point at ``target`` (3,) [m]
        (and the other rows of a combined constraint at Φ_h = 0), within the joint limits,
        from q (the previous sample's: the path stays on its branch).

        At the path's first point, which has no branch to keep, a start that does not get there
        is followed by others (:data:`IK_STARTS`: the posture, then configurations drawn within
        the limits), and the first that does is kept.

        Raises:
            ScenarioError: no start reaches the point (the message says what stopped it).
        """
        starts = [q]
        if t == 0.0:
            rng = np.random.default_rng(IK_SEED)
            robot = self.constraint.robot
            starts += [robot.random_configuration(rng) for _ in range(IK_STARTS - 1)]
        best: tuple[float, dict[str, tuple[float, float, float]]] = (np.inf, {})
        for start in starts:
            reached, error, at_limit = self._reach(start, target, posture, gain)
            if error <= 1e-6:
                q = reached
                break
            best = min(best, (error, at_limit), key=lambda attempt: attempt[0])
        else:
            error, at_limit = best
            where = f"the path point {np.round(target, 4).tolist()} m at t = {t:.3f} s"
            tried = f"from {len(starts)} starts" if len(starts) > 1 else "from the last sample"
            stopped = (
                f"with {_describe_limits(at_limit)} at a limit"
                if at_limit
                else "with no joint at a limit (the point is beyond the arm's reach there)"
            )
            raise ScenarioError(
                f"{where} is out of the arm's reach within its joint limits: inverse "
                f"kinematics {tried} stopped {error * 1e3:.3g} mm away at best, {stopped}; "
                "move the path or the surface closer, or choose another posture"
            )
        robot, constraint = self.constraint.robot, self.constraint
        projected = constraint.project(q, hold_independent=True)
        outside = robot.limit_violations(projected)
        if outside:
            raise ScenarioError(
                f"at t = {t:.3f} s the configuration on the surface is outside the joint limits "
                f"({_describe_limits(outside)}); move the path or the surface"
            )
        return projected

    def _reach(
        self, start: np.ndarray, target: np.ndarray, posture: np.ndarray, gain: float
    ) -> tuple[np.ndarray, float, dict[str, tuple[float, float, float]]]:
        """Damped least squares on the task y = (x, Φ_h) from ``start`` with the posture in the
        null space, then, where that leaves the joint limits, the within-limits solve from
        ``start``: (q, the residual left [m, and rad on the held rows], the joints at a limit)."""
        robot, tool, held = self.constraint.robot, self.tool, self._held
        q, error = robot.check_configuration(start), np.inf
        posture = robot.check_configuration(posture)
        for _ in range(200):  # q and posture checked once: the passes below take them as they are
            x, Jx = robot.point_position_and_jacobian(q, tool.frame, tool.offset)
            residual = target - x
            if held.size:
                phi, J = self.constraint.phi_and_jacobian(q)
                residual = np.concatenate([residual, -phi[held]])
                Jx = np.vstack([Jx, J[held]])
            error = float(np.linalg.norm(residual))
            if error < 1e-11:
                break
            pull = gain * robot.difference(q, posture, check=False)
            q = robot.integrate(q, task_newton_step(Jx, residual, pull), check=False)
        if not robot.limit_violations(q):
            return q, error, {}
        return self._solve_within_limits(start, target, posture)

    def _solve_within_limits(
        self, q: np.ndarray, target: np.ndarray, posture: np.ndarray
    ) -> tuple[np.ndarray, float, dict[str, tuple[float, float, float]]]:
        if self._limited_ik is None:
            from robots.inverse_kinematics import LimitedPointIK  # imports Pink: only if needed

            tool = self.tool
            self._limited_ik = LimitedPointIK(tool.robot, tool.frame, tool.offset)
        return tuple(self._limited_ik.solve(q, target, posture))  # type: ignore[return-value]

    @property
    def horizon(self) -> float:
        """The last time of the sampled path [s] (t_end + end_margin): beyond it the splines
        hold their clamped end."""
        return float(self.times[-1])

    def at(self, t: float) -> ReferenceSample:
        t_clamped = min(max(t, 0.0), float(self.times[-1]))
        index = min(int(t_clamped / self._step), len(self._coefficients) - 1)
        h = t_clamped - index * self._step
        h2 = h * h
        powers = np.array(
            [[h2 * h, h2, h, 1.0], [3.0 * h2, 2.0 * h, 1.0, 0.0], [6.0 * h, 2.0, 0.0, 0.0]]
        )
        value, rate, curvature = powers @ self._coefficients[index]
        k = self._k
        force = self._constant_force if self._profile is None else self._profile(t)
        lam = force * smooth_ramp(t, self.force_ramp)
        q = value[k:]
        if self._continuous:
            q = self.constraint.robot.configuration_from_coordinates(q)
        return ReferenceSample(value[:k], rate[:k], curvature[:k], lam, q, rate[k:])

    def sample(self, times: np.ndarray, nq: int, nv: int) -> ReferenceTable:
        """The grid at once: the same piecewise cubics as :meth:`at`, on arrays."""
        value, rate, curvature = evaluate_cubics(self._coefficients, self._step, times)
        if self._profile is None:
            constant = self._constant_force
            force = np.broadcast_to(constant, (len(times), constant.size))
        else:
            force = self._profile.sample(times)
        ramp = np.array([smooth_ramp(float(t), self.force_ramp) for t in times])
        k = self._k
        q = value[:, k:]  # joint coordinates: the configurations themselves when nq = nv
        if self._continuous:
            q = self.constraint.robot.configuration_from_coordinates(q)
        return ReferenceTable(
            value[:, :k],
            rate[:, :k],
            curvature[:, :k],
            force * ramp[:, None],
            q,
            rate[:, k:],
            *no_task_space(len(times)),
        )

    def point(self, t: float | np.ndarray) -> np.ndarray:
        """x_d(t) on the surface (3,) or (N, 3) [m]: the clamped cubic spline through the
        path's samples (the configurations' spline passes through their IK solutions)."""
        points = evaluate_cubics(self._point_coefficients, self._step, np.atleast_1d(t))[0]
        return points[0] if np.ndim(t) == 0 else points

    def describe(self) -> dict[str, Any]:
        """The sampling, and the pattern and the force profile where they were given as such."""
        description: dict[str, Any] = {
            "kind": "task-space",
            "samples": len(self.times),
            "sample_dt": float(self.times[1] - self.times[0]),
        }
        if isinstance(self._path, SurfacePath):
            description["path"] = self._path.describe()
        if self._described_force is not None:
            description["force"] = self._described_force.describe()
            description["force_ramp"] = self.force_ramp
        return description
