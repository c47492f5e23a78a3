r"""The constraint interface: Φ(q), J_Φ, J̇_Φ v, and everything built on them.

Concrete constraints implement four primitives (:meth:`Constraint.phi`,
:meth:`Constraint.jacobian`, :meth:`Constraint.jacobian_dot_times_v`,
:meth:`Constraint.jacobian_time_derivative`); this base class builds the tangent basis L, its
time derivative, the projection onto Φ = 0 and the reduced-order model on them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from constraints.exceptions import SurfaceUnreachable, TooManyConstraints
from constraints.linalg import (
    MINIMUM_NORM_DAMPING,
    damped_minimum_norm,
    impulse_onto,
    impulse_projection,
)
from constraints.nullspace import NullSpaceInfo, TangentBasis
from robots import Robot

__all__ = ["IMPULSE_DAMPING", "ConstrainedTerms", "Constraint", "ConstraintRow", "ReducedModel"]

IMPULSE_DAMPING = 1e-12
"""Damping of the impulse solve of :meth:`Constraint.correct_state` [units of J M⁻¹ Jᵀ]."""


class ConstrainedTerms(NamedTuple):
    """Dynamics and constraint terms at one state (q, v), as the plant and controllers need them."""

    M: np.ndarray
    """Inertia matrix (nv, nv)."""
    M_inv: np.ndarray
    """Its inverse (nv, nv)."""
    bias: np.ndarray
    """C(q, v) v + G(q) (nv,) [N·m]."""
    phi: np.ndarray
    """Φ(q) (m,)."""
    J: np.ndarray
    """J_Φ(q) (m, nv)."""
    Jdot_v: np.ndarray
    """J̇_Φ(q, v) v (m,), the constraint's velocity-product acceleration."""
    x: np.ndarray | None = None
    """The constrained point (3,) [m]; None for a constraint without one."""
    point_jacobian: np.ndarray | None = None
    """Its world-aligned Jacobian J_x (3, nv); None likewise."""
    point_bias: np.ndarray | None = None
    """J̇_x v (3,) [m/s²]; None likewise."""
    normals: np.ndarray | None = None
    """∇φ_i at the point (m, 3); None likewise."""
    phi_t: np.ndarray | None = None
    """∂Φ/∂t (m,) of a time-dependent constraint (Φ̇ = J_Φ v + ∂Φ/∂t, and ``Jdot_v`` then holds
    all of Φ̈ − J_Φ v̇); None for one that does not depend on time."""


class ConstraintRow(NamedTuple):
    """What one row Φ_i of a constraint measures, and so what its λ_i is.

    A surface's row is a distance (its λ a force [N] along ∇φ for a unit gradient); an
    orientation's row is an angle to first order (its λ a torque [N·m], :mod:`constraints.
    orientation`): Φ_i grows with a turn of the frame about the frame direction ``axis``
    (J_Φ,i = (R a_i)ᵀ J_ω at Φ = 0, J_ω the frame's world angular Jacobian, for a constant
    target), so the constraint acts on the frame with the torque −λ_i R a_i (eq. (1)'s sign).
    """

    part: int
    """The part of a :class:`~constraints.combined.CombinedConstraint` the row belongs to (0
    for a constraint of one part)."""
    kind: str
    """The kind of constraint the row comes from (``surface``, ``axis-alignment``, …)."""
    quantity: str
    """What λ_i is: ``force``, ``torque``, or ``generalised`` (a row of unknown meaning)."""
    unit: str
    """λ_i's unit: ``N``, ``N·m``, or ``""``."""
    frame: str | None
    """The frame the row is on (None where unknown)."""
    axis: tuple[float, float, float] | None
    """For a torque: a_i, the frame direction (in the frame's coordinates) it turns about;
    None otherwise."""
    label: str
    """A short name for legends (``plane on tool0``, ``torque about tool0 -y``)."""

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable."""
        return {
            "part": self.part,
            "kind": self.kind,
            "quantity": self.quantity,
            "unit": self.unit,
            "frame": self.frame,
            "axis": None if self.axis is None else [float(a) for a in self.axis],
            "label": self.label,
        }


def axis_name(axis: np.ndarray) -> str:
    """``x``, ``-y`` … for a coordinate axis, else the direction's 3 numbers rounded."""
    for i, name in enumerate("xyz"):
        for sign, prefix in ((1.0, ""), (-1.0, "-")):
            if np.allclose(axis, sign * np.eye(3)[i], atol=1e-9):
                return prefix + name
    return str(np.round(axis, 3).tolist())


class ReducedModel(NamedTuple):
    r"""The reduced-order model of eq. (8).

    .. math:: M_L \ddot q_a + C_L \dot q_a + G_L = L^T (τ − f − d)
    """

    M_L: np.ndarray
    """Lᵀ M L (k, k)."""
    C_L: np.ndarray
    """Lᵀ (M L̇ + C L) (k, k); Ṁ_L − 2 C_L is skew-symmetric."""
    G_L: np.ndarray
    """Lᵀ G (k,) (the paper's Lᵀ J_Φᵀ λ term is identically zero)."""
    L: np.ndarray
    """Tangent basis (nv, k)."""
    L_dot: np.ndarray
    """dL/dt along the motion (nv, k)."""


class Constraint(ABC):
    """m holonomic constraints Φ(q) = 0 on a robot, with branch-continuous tangent basis.

    A time-dependent constraint Φ(q, t) (:attr:`time_dependent`, a surface that moves:
    :class:`~constraints.moving_constraint.MovingSurfaceConstraint`) is evaluated at the time
    last given to :meth:`set_time`; a constraint that does not depend on time ignores it.

    Args:
        robot: the arm.
        m: number of scalar constraints.
        independent_joints: names of the nv − m joints used as independent coordinates
            (the paper uses ``["joint1"]``); chosen automatically (best-conditioned split at the
            first regular configuration) when None.
        branch_hint: tangent direction(s) at a rank-loss configuration with no history (the
            paper's start needs ``[1, -2]``); see :mod:`constraints.nullspace`.
        rank_tolerance: σ_min(J_b) below which J_Φ counts as rank deficient.
    """

    def __init__(
        self,
        robot: Robot,
        m: int,
        *,
        independent_joints: Sequence[str] | None = None,
        branch_hint: Any = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        self.robot = robot
        self.m = int(m)
        if self.m >= robot.nv:
            raise TooManyConstraints(
                f"{self.m} constraint(s) on '{robot.name}', an arm of {robot.nv} joint(s): no "
                f"motion is left along the constraint (nv − m = {robot.nv - self.m}), and a "
                "constrained arm needs at least one; free more joints (fewer locked_joints) or "
                "constrain fewer surfaces"
            )
        independent = (
            None if independent_joints is None else robot.joint_indices(independent_joints)
        )
        self.tangent = TangentBasis(robot.nv, self.m, independent, branch_hint, rank_tolerance)
        self._q_indices: tuple[np.ndarray, np.ndarray] | None = None
        self._cache_key: tuple[bytes, bytes] | None = None
        self._cache_terms: ConstrainedTerms | None = None

    time_dependent: bool = False
    """Whether Φ depends on t (then only the object stepper runs it)."""

    def set_time(self, t: float) -> None:  # noqa: B027 - a constraint of q alone ignores t
        """Evaluate every later call at time t [s] (a time-dependent constraint); ignored by
        a constraint that does not depend on time."""

    def phi_time_derivative(self, q: np.ndarray) -> np.ndarray:
        """∂Φ/∂t (m,) at q and the time of :meth:`set_time`: zero for a constraint of q alone."""
        return np.zeros(self.m)

    def phi_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Φ̇ = J_Φ v + ∂Φ/∂t (m,) [units of Φ per s]."""
        rate = self.jacobian(q) @ v
        if self.time_dependent:
            rate = rate + self.phi_time_derivative(q)
        return rate

    def _velocity_projection(
        self,
        terms: ConstrainedTerms,
        q: np.ndarray,
        J: np.ndarray,
        J_impulse: np.ndarray,
        v: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """v⁺ and Λ of the impulse that brings v onto Φ̇ = J_Φ(q) v (+ ∂Φ/∂t for a moving
        constraint) = 0 (:meth:`correct_state`; M⁻¹ from ``terms``)."""
        if not self.time_dependent:
            return impulse_projection(terms.M_inv, J, J_impulse, v, IMPULSE_DAMPING)
        rate = J @ v + self.phi_time_derivative(q)
        return impulse_onto(terms.M_inv, J, J_impulse, v, rate, IMPULSE_DAMPING)

    # --------------------------------------------------------------------------- primitives
    @abstractmethod
    def phi(self, q: np.ndarray) -> np.ndarray:
        """Φ(q) (m,)."""

    @abstractmethod
    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_Φ(q) = ∂Φ/∂q (m, nv), with Φ̇ = J_Φ v."""

    @abstractmethod
    def jacobian_dot_times_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J̇_Φ(q, v) v (m,): Φ̈ = J_Φ v̇ + J̇_Φ v."""

    @abstractmethod
    def jacobian_time_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """dJ_Φ/dt (m, nv) along the motion (q, v)."""

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the constraint, for metadata."""

    def row_meanings(self) -> tuple[ConstraintRow, ...]:
        """What each of the m rows measures (:class:`ConstraintRow`); rows of unknown meaning
        (``generalised``) by default."""
        kind = str(self.describe().get("kind", type(self).__name__))
        return tuple(
            ConstraintRow(0, kind, "generalised", "", None, None, f"{kind} row {i + 1}")
            for i in range(self.m)
        )

    def _compute_terms(self, q: np.ndarray, v: np.ndarray) -> ConstrainedTerms:
        robot = self.robot
        M = robot.mass_matrix(q)
        return ConstrainedTerms(
            M,
            np.linalg.inv(M),
            robot.bias_forces(q, v),
            self.phi(q),
            self.jacobian(q),
            self.jacobian_dot_times_v(q, v),
        )

    def terms(self, q: np.ndarray, v: np.ndarray) -> ConstrainedTerms:
        """M, C v + G, Φ, J_Φ and J̇_Φ v at (q, v); the last evaluation is cached.

        The plant and a controller built on the same constraint evaluate the same state once.
        q and v are not validated here (inner loops validate the state once per step).
        """
        key = (q.tobytes(), v.tobytes())
        if key != self._cache_key:
            self._cache_terms = self._compute_terms(q, v)
            self._cache_key = key
        return self._cache_terms  # type: ignore[return-value]

    def forget_terms(self) -> None:
        """Drop the cached evaluation of :meth:`terms` (a new run starts from nothing cached)."""
        self._cache_key = None
        self._cache_terms = None

    # ----------------------------------------------------------------------- tangent basis
    @property
    def independent_indices(self) -> np.ndarray:
        """Velocity indices of the independent coordinates (k,)."""
        return self.tangent.independent

    @property
    def independent_q_indices(self) -> np.ndarray:
        """Configuration indices of the independent coordinates (k,), when each is one entry of
        q (revolute and prismatic joints): then q_a = q[independent_q_indices].

        Raises:
            ContinuousJointIndex: an independent joint is continuous; its coordinate, the angle
                atan2(sin θ, cos θ), is no single entry of q: use :meth:`independent_coordinates`.
        """
        independent = self.independent_indices
        cached = self._q_indices
        if cached is None or cached[0] is not independent:
            cached = (independent, self.robot.configuration_indices(independent))
            self._q_indices = cached
        return cached[1]

    @property
    def independent_layout(self) -> tuple[np.ndarray, np.ndarray]:
        """The q index (k,) int64 and the continuity flag (k,) bool of each independent
        coordinate, for compiled laws that read q_a out of q themselves (see
        :meth:`robots.Robot.coordinate_layout`); without continuous joints the indices are
        :attr:`independent_q_indices` and the flags all False."""
        return self.robot.coordinate_layout(self.independent_indices)

    def independent_coordinates(self, q: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
        r"""The independent coordinates q_a (k,) of a configuration q (nq,) [rad or m].

        A revolute or prismatic joint's coordinate is its entry of q (exactly
        ``q[independent_q_indices]``); a continuous joint's is its angle θ = atan2(sin θ, cos θ).
        With ``near`` (k,), typically the reference q_a,d, each angle is taken on the turn
        within π of it, so that ``independent_coordinates(q, q_a_d) − q_a_d`` is the error on
        the manifold, q_a ⊖ q_a,d ∈ [−π, π) (what :meth:`Robot.difference` gives, but for the
        end point ±π):

        .. math:: q_{a,i} = q_{a,d,i} + \operatorname{wrap}_{[−π, π)}(θ_i − q_{a,d,i}).

        q is not validated (inner loops validate the state once per step).
        """
        robot = self.robot
        if not robot.continuous_joints:
            return q[self.independent_q_indices]
        independent = self.independent_indices
        theta = robot.coordinates(q)[independent]
        if near is not None:
            continuous = robot.continuous_mask[independent]
            centre = np.asarray(near, dtype=float)[continuous]
            theta[continuous] = centre + (
                np.remainder(theta[continuous] - centre + np.pi, 2.0 * np.pi) - np.pi
            )
        return theta

    @property
    def independent_joints(self) -> tuple[str, ...]:
        """Names of the independent joints."""
        return tuple(self.robot.joint_names[i] for i in self.independent_indices)

    @property
    def chosen_independent_joints(self) -> list[str] | None:
        """The independent joints' names once chosen (given, or found at a regular q), else
        None: what :meth:`describe` records and a rebuilt constraint is given."""
        return list(self.independent_joints) if self.tangent.is_partitioned else None

    @property
    def n_independent(self) -> int:
        """k = nv − m, the number of reduced coordinates."""
        return self.tangent.k

    def nullspace_info(self, q: np.ndarray, J: np.ndarray | None = None) -> NullSpaceInfo:
        """The tangent basis at q with its conditioning and rank-loss flag."""
        return self.tangent.basis(self.jacobian(q) if J is None else J)

    def nullspace(self, q: np.ndarray) -> np.ndarray:
        """L(q) (nv, nv − m) with J_Φ(q) L = 0 and L_a = I (branch-continuous)."""
        return self.nullspace_info(q).L

    def nullspace_dot_times_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""L̇ v_a (nv,) for a tangent velocity v = L v_a: :math:`L̇ v_a = [0; −J_b^{-1} J̇_Φ v]`.

        Zero where J_Φ is rank deficient (the held basis does not change there).
        """
        J = self.jacobian(q)
        info = self.tangent.basis(J)
        return self.tangent.particular_solution(
            J, -self.jacobian_dot_times_v(q, v), info.rank_deficient
        )

    def nullspace_time_derivative(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""L̇ (nv, nv − m) along (q, v): :math:`L̇ = [0; −J_b^{-1} J̇_Φ L]` (zero at rank loss)."""
        J = self.jacobian(q)
        info = self.tangent.basis(J)
        if info.rank_deficient:
            return np.zeros_like(info.L)
        rhs = -self.jacobian_time_derivative(q, v) @ info.L
        L_dot = np.zeros_like(info.L)
        b = self.tangent.dependent
        L_dot[b] = np.linalg.solve(J[:, b], rhs)
        return L_dot

    def tangent_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The velocity L v_a (nv,) keeping the independent components of v."""
        return self.nullspace(q) @ v[self.independent_indices]

    # ---------------------------------------------------------------------------- projection
    def project(
        self,
        q: np.ndarray,
        *,
        hold_independent: bool = False,
        tolerance: float = 1e-12,
        max_iterations: int = 100,
    ) -> np.ndarray:
        """Newton projection of a nearby configuration onto Φ(q) = 0.

        Args:
            q: starting configuration (nq,).
            hold_independent: move only the dependent coordinates (q_b = ψ(q_a)); otherwise a
                minimum-norm (Gauss–Newton) step in all coordinates.
            tolerance: max |Φ| accepted.
            max_iterations: Newton iterations before giving up.

        Raises:
            SurfaceUnreachable: Φ could not be brought below the tolerance; the message gives the
                residual and the closest |Φ| reached.
        """
        robot = self.robot
        q = robot.check_configuration(q).copy()
        phi = self.phi(q)
        residual = float(np.abs(phi).max())
        closest = residual
        for iteration in range(max_iterations):
            if residual <= tolerance:
                return q
            J = self.jacobian(q)
            if hold_independent:
                self.tangent.ensure_partition(J)
                b = self.tangent.dependent
                step = np.zeros(robot.nv)
                step[b] = -damped_minimum_norm(J[:, b], phi, MINIMUM_NORM_DAMPING)
            else:
                step = -damped_minimum_norm(J, phi, MINIMUM_NORM_DAMPING)
            accepted = False
            for _ in range(40):
                candidate = robot.integrate(q, step)
                candidate_phi = self.phi(candidate)
                candidate_residual = float(np.abs(candidate_phi).max())
                if candidate_residual < residual:
                    accepted = True
                    break
                step *= 0.5
            if not accepted:
                raise SurfaceUnreachable(
                    residual,
                    closest,
                    iteration,
                    "Newton made no further progress (the surface is out of reach, or the "
                    "arm is at a singular configuration). ",
                )
            q, phi, residual = candidate, candidate_phi, candidate_residual
            closest = min(closest, residual)
        if residual <= tolerance:
            return q
        raise SurfaceUnreachable(residual, closest, max_iterations)

    def phi_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Φ(q) and J_Φ(q) together (constraints on a point share one kinematics pass)."""
        return self.phi(q), self.jacobian(q)

    def jacobians(self, configurations: np.ndarray) -> np.ndarray:
        """J_Φ at every configuration of a trajectory: (N, m, nv) for configurations (N, nq)."""
        return np.array([self.phi_and_jacobian(q)[1] for q in configurations])

    def correct_state(
        self,
        q: np.ndarray,
        v: np.ndarray,
        J_impulse: np.ndarray | None = None,
        *,
        hold_independent: bool = False,
        tolerance: float = 1e-9,
        velocity_tolerance: float = 1e-6,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        r"""Put a state that has drifted back on the constraint, as a constraint impulse would.

        q: Newton steps onto Φ = 0 (minimum-norm, or in the dependent coordinates only with
        ``hold_independent``; :meth:`project` as the fallback). v: the kinetic-energy-metric
        projection onto J_Φ v = 0,

        .. math:: v^+ = v − M^{-1} J_0^T Λ, \qquad Λ = (J_Φ M^{-1} J_0^T)^{-1} J_Φ v,

        the velocity change of an impulse Λ along the normals J_0 (J_0 = J_Φ at the start of
        the step when given, so that the impulse acts along the same normals as the step's
        constraint force; damped where J_Φ loses rank). The state is evaluated with
        :meth:`terms`, whose cache the next step reuses when nothing needs correcting.

        Args:
            q, v: the drifted state.
            J_impulse: J_0 (m, nv); J_Φ(q) when None.
            tolerance: |Φ| accepted without Newton steps [units of Φ, m for a surface]; the
                drift below it is held by the next steps (and by Baumgarte terms, if any).
            velocity_tolerance: |J_Φ v| accepted without an impulse [m/s for a surface].

        Returns:
            The corrected q and v, and the impulse Λ (m,) [N·s] in the sign of λ (None when
            the state was left as it was).
        """
        terms = self.terms(q, v)
        phi, J = terms.phi, terms.J
        normal_velocity = J @ v if terms.phi_t is None else J @ v + terms.phi_t
        if (
            phi @ phi <= tolerance * tolerance
            and normal_velocity @ normal_velocity <= velocity_tolerance * velocity_tolerance
        ):
            return q, v, None
        for _ in range(3):
            if np.abs(phi).max() <= tolerance:
                break
            if hold_independent:
                self.tangent.ensure_partition(J)
                b = self.tangent.dependent
                step = np.zeros(self.robot.nv)
                step[b] = -damped_minimum_norm(J[:, b], phi, MINIMUM_NORM_DAMPING)
            else:
                step = -damped_minimum_norm(J, phi, MINIMUM_NORM_DAMPING)
            q = self.robot.integrate(q, step)
            phi, J = self.phi_and_jacobian(q)
        else:
            if np.abs(phi).max() > tolerance:
                q = self.project(q, hold_independent=hold_independent, tolerance=tolerance)
                J = self.jacobian(q)
        v, impulse = self._velocity_projection(
            terms, q, J, J if J_impulse is None else J_impulse, v
        )
        return q, v, impulse

    # --------------------------------------------------------------------------- reduced model
    def reduced_model(self, q: np.ndarray, v: np.ndarray) -> ReducedModel:
        """M_L, C_L, G_L of eq. (8) at (q, v), v a tangent velocity."""
        robot = self.robot
        L = self.nullspace(q)
        L_dot = self.nullspace_time_derivative(q, v)
        M = robot.mass_matrix(q)
        C = robot.coriolis_matrix(q, v)
        G = robot.gravity_torques(q)
        return ReducedModel(L.T @ M @ L, L.T @ (M @ L_dot + C @ L), L.T @ G, L, L_dot)
