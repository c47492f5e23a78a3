"""The controller interface: ``command = controller(t, state)``."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np

__all__ = ["Command", "Controller", "ControllerInput"]


class ControllerInput(NamedTuple):
    """What a controller reads at time t."""

    q: np.ndarray
    """Measured configuration (nq,)."""
    v: np.ndarray
    """Measured velocity (nv,) [rad/s]."""
    lam: np.ndarray
    """Constraint force λ of the previous step (m,) [N] (zero before the first step)."""


class Command(NamedTuple):
    r"""A torque command that may depend affinely on the measured constraint force.

    The torque applied is :math:`τ = τ_0 + T\,λ_{meas}`. With the ideal sensor the plant solves
    λ and this τ together (the algebraic force loop of the paper, docs/paper-notes.md item 4);
    with the sampled sensor λ_meas is the last step's (filtered, noisy) force.
    """

    tau: np.ndarray
    """τ₀ (nv,) [N·m]: the torque at λ_meas = 0."""
    force_feedback: np.ndarray | None = None
    """T (nv, m): how the torque depends on λ_meas; None for a law without force feedback."""
    q_desired: np.ndarray | None = None
    """Desired configuration (nq,), logged."""
    v_desired: np.ndarray | None = None
    """Desired velocity (nv,), logged."""
    lam_desired: np.ndarray | None = None
    """Desired constraint force (m,) [N], logged."""

    def applied_torque(self, lam_measured: np.ndarray) -> np.ndarray:
        """τ₀ + T λ_meas (nv,)."""
        if self.force_feedback is None:
            return self.tau
        return self.tau + self.force_feedback @ lam_measured


class Controller(ABC):
    """A feedback law. Subclasses implement :meth:`compute`; adaptive state lives in the object.

    The controller is called once per simulation step at increasing times; adaptive laws
    integrate their rates from one call to the next (explicit Euler over the elapsed time).
    """

    name: str = "controller"

    @abstractmethod
    def compute(self, t: float, state: ControllerInput) -> Command:
        """The command at time t [s] for the measured state."""

    def __call__(self, t: float, state: ControllerInput) -> Command:
        return self.compute(t, state)

    def reset(self) -> None:  # noqa: B027 - stateless controllers have nothing to reset
        """Return to the initial adaptive state."""

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description (name, gains) for result metadata."""
        return {"name": self.name}
