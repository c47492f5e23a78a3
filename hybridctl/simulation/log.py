"""What a run records: one row per step, written in place."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["SimulationLog", "StepRecord"]


class StepRecord(NamedTuple):
    """The signals of one step k, at t_k = k dt (what a stepper writes into row k)."""

    q: np.ndarray
    """Configuration (nq,)."""
    v: np.ndarray
    """Velocity (nv,) [rad/s]."""
    tau: np.ndarray
    """Applied torque (nv,) [N·m]."""
    lam: np.ndarray
    """Constraint force (m,) [N], including the impulse of the step's correction (Λ/dt)."""
    friction: np.ndarray
    """f(q̇) (nv,) [N·m]."""
    disturbance: np.ndarray
    """d(t) (nv,) [N·m]."""
    phi: np.ndarray
    """Φ(q) (m,)."""
    sigma_min: float
    """σ_min(J_b)."""
    rank_deficient: bool
    """Whether J_Φ had lost rank."""
    q_d: np.ndarray
    """Desired configuration (nq,); NaN where the reference gives none."""
    v_d: np.ndarray
    """Desired velocity (nv,); NaN where the reference gives none."""
    lam_d: np.ndarray
    """Desired constraint force (m,) [N]."""
    contact_force: np.ndarray
    """The force of the surfaces on the tool point, world frame (3,) [N]: −Σ λ_i ∇φ_i plus the
    contact's friction (the step's correcting impulse included, as in λ)."""
    in_contact: bool
    """Whether the surface touched the tool (always True for a bilateral constraint)."""
    impulse: np.ndarray
    """The constraint impulse Λ that the step's post-step correction applied (an impact, or
    the projection of the velocity back onto the constraint) (m,) [N·s]; Λ/dt is in λ."""
    learned: np.ndarray
    """What the controller's FNN added at its last control instant (p,) [N·m]
    (:meth:`hybridctl.controllers.base.Controller.learned_output`; p = 0 for a law without
    one)."""
    lam_measured: np.ndarray
    """The force sensor's reading at step k (m,) [N]: what the controller's force feedback saw
    (the ideal sensor's is λ itself)."""


class SimulationLog(NamedTuple):
    """The arrays of a run, one row per step (the fields of :class:`StepRecord`, stacked)."""

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    friction: np.ndarray
    disturbance: np.ndarray
    phi: np.ndarray
    sigma_min: np.ndarray
    rank_deficient: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    lam_d: np.ndarray
    contact_force: np.ndarray
    in_contact: np.ndarray
    impulse: np.ndarray
    learned: np.ndarray
    lam_measured: np.ndarray

    @classmethod
    def allocate(cls, n: int, nq: int, nv: int, m: int, learned: int = 0) -> SimulationLog:
        """Room for n steps (``learned``: the width p of the controller's learned output)."""
        return cls(
            np.empty((n, nq)),
            np.empty((n, nv)),
            np.empty((n, nv)),
            np.empty((n, m)),
            np.empty((n, nv)),
            np.empty((n, nv)),
            np.empty((n, m)),
            np.empty(n),
            np.zeros(n, dtype=bool),
            np.full((n, nq), np.nan),
            np.full((n, nv), np.nan),
            np.full((n, m), np.nan),
            np.zeros((n, 3)),
            np.ones(n, dtype=bool),
            np.zeros((n, m)),
            np.zeros((n, learned)),
            np.full((n, m), np.nan),
        )

    def write(self, k: int, record: StepRecord) -> None:
        """Row k from a step's record."""
        for column, value in zip(self, record, strict=True):
            column[k] = value
