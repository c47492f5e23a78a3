"""Central finite differences on a robot's configuration manifold, for the derivative tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

EPS = 1e-6


def derivative_along(
    f: Callable[[np.ndarray], Any], robot: Any, q: np.ndarray, direction: np.ndarray, eps=EPS
) -> Any:
    """(f(q ⊕ ε d) − f(q ⊕ (−ε d))) / 2ε, with q ⊕ δ = ``robot.integrate(q, δ)``: the derivative
    of f at q along the tangent direction d (nv,), to O(ε²)."""
    plus, minus = robot.integrate(q, eps * direction), robot.integrate(q, -eps * direction)
    return (f(plus) - f(minus)) / (2 * eps)
