"""The reference of the orientation runs' tests and benchmark: a small sine on a constraint."""

from __future__ import annotations

from typing import Any

import numpy as np

from hybridctl.references import IndependentTrajectory


def independent_sine(constraint: Any, q0: np.ndarray, force: Any) -> IndependentTrajectory:
    """A 0.05 rad sine of every independent coordinate at 2 rad/s about its value at q0, on the
    constraint from q0 (whose coordinates are partitioned there), with the force λ_d (m,)."""
    constraint.nullspace(q0)
    qa0, k, w = constraint.independent_coordinates(q0), constraint.n_independent, 2.0
    return IndependentTrajectory(
        lambda t: qa0 + 0.05 * np.sin(w * t),
        lambda t: np.full(k, 0.05 * w * np.cos(w * t)),
        lambda t: np.full(k, -0.05 * w * w * np.sin(w * t)),
        force,
        constraint=constraint,
        start=q0,
    )
