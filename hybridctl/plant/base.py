r"""The plant interface and the constrained-dynamics solve shared by the plants.

Every plant evaluates, at a state (t, q, v) and a :class:`~hybridctl.controllers.base.Command`,
the joint acceleration and the constraint force λ of

.. math:: M \ddot q + C \dot q + G + f(\dot q) + d(t) + J_Φ^T λ = τ,

λ in the paper's sign (``docs/design.md``): λ > 0 pushes Φ towards negative values.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np

from constraints import Constraint
from hybridctl.controllers.base import Command
from hybridctl.plant.disturbance import NoDisturbance
from hybridctl.plant.friction import JointFriction

__all__ = ["Plant", "PlantEvaluation"]


class PlantEvaluation(NamedTuple):
    """The plant's response at one state."""

    a: np.ndarray
    """Joint acceleration q̈ (nv,) [rad/s²]."""
    lam: np.ndarray
    """Constraint force λ (m,) [N]."""
    tau: np.ndarray
    """Torque applied, τ₀ + T λ_meas (nv,) [N·m]."""
    friction: np.ndarray
    """f(q̇) (nv,) [N·m]."""
    disturbance: np.ndarray
    """d(t) (nv,) [N·m]."""
    phi: np.ndarray
    """Φ(q) (m,)."""
    sigma_min: float
    """σ_min(J_b), the conditioning of the constraint Jacobian (see constraints.nullspace)."""
    rank_deficient: bool
    """True where J_Φ has lost rank (λ is then the regularised solution)."""


class Plant(ABC):
    """A constrained arm under friction and disturbance.

    Args:
        constraint: the constraint the arm is held on.
        friction: joint friction; none by default.
        disturbance: d(t), a callable returning (nv,) [N·m]; none by default.
    """

    kind: str = "plant"

    def __init__(
        self,
        constraint: Constraint,
        friction: JointFriction | None = None,
        disturbance: Any = None,
    ) -> None:
        self.constraint = constraint
        self.robot = constraint.robot
        self.friction = JointFriction() if friction is None else friction
        self.disturbance = NoDisturbance(self.robot.nv) if disturbance is None else disturbance
        self._zero_friction = np.zeros(self.robot.nv)

    def _friction(self, v: np.ndarray) -> np.ndarray:
        return self._zero_friction if self.friction.is_zero else self.friction(v)

    @abstractmethod
    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        """q̈ and λ at (t, q, v).

        Args:
            lam_measured: the force the controller's feedback uses; None for the ideal sensor,
                in which case the command's force feedback and λ are solved together.
        """

    def correct(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Post-step correction of the state; none by default.

        Returns:
            q, v and the constraint impulse Λ (m,) [N·s] the correction applied (None if none):
            the simulation adds Λ/dt to the step's logged λ, so that the logged signals satisfy
            the equation of motion with the velocity change the correction made.
        """
        return q, v, None

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the plant."""
        return {
            "kind": self.kind,
            "friction": self.friction.describe(),
            "disturbance": getattr(self.disturbance, "describe", lambda: repr(self.disturbance))(),
        }
