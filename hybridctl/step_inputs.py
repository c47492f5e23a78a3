"""The records a compiled law and a compiled plant read at one step (:class:`LawInputs`,
:class:`PlantInputs`, :class:`SensorInputs`), and the model terms both carry (:class:`ModelTerms`),
built once per route: :func:`model_terms` from a constraint's object API, ``_terms`` in the compiled
step (:mod:`hybridctl.simulation.compiled_step`). How the step reaches a law's or a plant's kernel
with them is :mod:`hybridctl.hooks`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "LawInputs",
    "ModelTerms",
    "PlantInputs",
    "SensorInputs",
    "empty_model_terms",
    "model_terms",
]


class ModelTerms(NamedTuple):
    """A model's terms at one state, as a compiled law or plant reads them: its arm's dynamics,
    its constraint's geometry and tangent basis, and the constrained point."""

    M: np.ndarray
    """M(q) (nv, nv)."""
    M_inv: np.ndarray
    """M(q)⁻¹ (nv, nv)."""
    bias: np.ndarray
    """C v + G (nv,) [N·m]."""
    phi: np.ndarray
    """Φ(q) (m,): where the model puts the point relative to its surfaces."""
    J: np.ndarray
    """J_Φ(q) (m, nv)."""
    Jdot_v: np.ndarray
    """J̇_Φ v (m,)."""
    L: np.ndarray
    """The tangent basis (nv, k)."""
    dependent: np.ndarray
    """Velocity indices of the dependent coordinates (m,) int64."""
    rank_deficient: bool
    """Whether J_Φ has lost rank (L is then the held basis)."""
    point: np.ndarray
    """The constrained (tool) point x (3,) [m] (zeros for a constraint without a point)."""
    point_jacobian: np.ndarray
    """Its world-aligned Jacobian J_x (3, nv)."""
    point_bias: np.ndarray
    """J̇_x v (3,) [m/s²]."""
    normals: np.ndarray
    """∇φ_i at x, one row per surface (m, 3): the surface acts on the point with
    −Σ λ_i ∇φ_i (zeros for a constraint without surfaces)."""
    phi_t: np.ndarray
    """∂Φ/∂t (m,) [m/s]: how fast a moving surface leaves the point, Φ̇ = J_Φ v + ∂Φ/∂t (zeros
    for a constraint that does not move)."""
    surface_velocity: np.ndarray
    """u_i (m, 3) [m/s]: the velocity of surface i's material at x, world frame, which the
    tool's slip on it is relative to (zeros for a constraint that does not move)."""


def empty_model_terms(nv: int = 1, m: int = 1, k: int = 1) -> ModelTerms:
    """:class:`ModelTerms` of zeros for nv joints, m rows and k independent coordinates, each
    array C-contiguous float64 (int64 indices): the type the compiled step passes."""
    return ModelTerms(
        np.zeros((nv, nv)),
        np.zeros((nv, nv)),
        np.zeros(nv),
        np.zeros(m),
        np.zeros((m, nv)),
        np.zeros(m),
        np.zeros((nv, k)),
        np.zeros(m, np.int64),
        False,
        np.zeros(3),
        np.zeros((3, nv)),
        np.zeros(3),
        np.zeros((m, 3)),
        np.zeros(m),
        np.zeros((m, 3)),
    )


def model_terms(constraint: Any, q: np.ndarray, v: np.ndarray) -> tuple[ModelTerms, Any]:
    """The :class:`ModelTerms` of ``constraint`` at (q, v), and its null-space information
    (σ_min(J_b), the rank-loss flag), from its object API."""
    terms = constraint.terms(q, v)
    info = constraint.nullspace_info(q, terms.J)
    m, nv = constraint.m, constraint.robot.nv
    has_point = terms.point_jacobian is not None
    return (
        ModelTerms(
            terms.M,
            terms.M_inv,
            terms.bias,
            terms.phi,
            terms.J,
            terms.Jdot_v,
            info.L,
            constraint.tangent.dependent.astype(np.int64),
            bool(info.rank_deficient),
            terms.x if has_point else np.zeros(3),
            terms.point_jacobian if has_point else np.zeros((3, nv)),
            terms.point_bias if has_point else np.zeros(3),
            terms.normals if has_point else np.zeros((m, 3)),
            *_surface_motion(constraint, q),
        ),
        info,
    )


def _surface_motion(constraint: Any, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """∂Φ/∂t (m,) [m/s] and the surfaces' material velocities at the point (m, 3) [m/s] at q
    and the constraint's time (zeros for a constraint that does not move)."""
    m = constraint.m
    if not getattr(constraint, "time_dependent", False):
        return np.zeros(m), np.zeros((m, 3))
    return constraint.phi_time_derivative(q), constraint.surface_velocities(q)


class LawInputs(NamedTuple):
    """What a compiled control law reads at one control instant: the measurement, its own model
    evaluated at the measured state, and the reference."""

    t: float
    """Time [s]."""
    q: np.ndarray
    """Measured configuration (nq,)."""
    v: np.ndarray
    """Measured velocity (nv,) [rad/s]."""
    lam: np.ndarray
    """The measured constraint force (m,) [N]: the sampled sensor's reading, or with the ideal
    sensor the force of the previous step."""
    model: ModelTerms
    """The controller's model at the measured state."""
    reference: Any
    """The reference at the instant: a row of :class:`~hybridctl.references.ReferenceTable`
    (q_a,d (k,), q̇_a,d, q̈_a,d, λ_d (m,), the full q_d (nq,) and q̇_d (nv,), and x_d, ẋ_d, ẍ_d
    (3,)), NaN where the reference gives none (x_d unless the law asks for a task-space
    reference, :meth:`hybridctl.controllers.base.Controller.reference_table`)."""


class PlantInputs(NamedTuple):
    """What a compiled plant reads at one state: the terms of its own model and the torque."""

    model: ModelTerms
    """The plant's model at the state."""
    v: np.ndarray
    """Velocity (nv,) [rad/s]."""
    tau0: np.ndarray
    """τ₀ of the command (nv,) [N·m]."""
    T: np.ndarray
    """Force feedback T of the command (nv, m): τ = τ₀ + T λ_meas."""
    lam_measured: np.ndarray
    """λ_meas (m,) [N]; unused where ``ideal``."""
    ideal: bool
    """Ideal sensor: the force feedback sees the λ being solved (the algebraic loop)."""
    friction: np.ndarray
    """f(q̇) (nv,) [N·m]."""
    disturbance: np.ndarray
    """d(t) (nv,) [N·m]."""


class SensorInputs(NamedTuple):
    """What a compiled force sensor reads at step k (:func:`hybridctl.hooks.compiled_sensor`):
    the last step's forces and the state step k starts from."""

    k: int
    """The step."""
    dt: float
    """The simulation step [s]."""
    lam: np.ndarray
    """λ of step k − 1, with its correction's impulse (m,) [N] (zeros at k = 0)."""
    contact_force: np.ndarray
    """The surfaces' force on the tool over step k − 1, world frame (3,) [N] (unused at
    k = 0)."""
    normals: np.ndarray
    """∇φ_i of step k − 1 (m, 3)."""
    views: Any
    """Pinocchio's data of the plant's arm at state k (:class:`robots.robot.PinocchioViews`)."""
