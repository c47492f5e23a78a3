"""Errors raised while building or evaluating a constraint."""

from __future__ import annotations

from robots.exceptions import HybridControlError

__all__ = [
    "BranchAmbiguous",
    "ConstraintError",
    "InvalidSurface",
    "SurfaceUnreachable",
    "TooManyConstraints",
]


class ConstraintError(HybridControlError):
    """Base class of the errors of the constraint module."""


class InvalidSurface(ConstraintError, ValueError):
    """A surface parameter is invalid: a zero normal or axis, a non-positive radius, NaN."""


class TooManyConstraints(ConstraintError, ValueError):
    """More independent constraints than the arm has degrees of freedom."""


class SurfaceUnreachable(ConstraintError, RuntimeError):
    """Projection onto Φ(q) = 0 failed: the constrained point cannot reach the surface from here."""

    def __init__(self, residual: float, closest: float, iterations: int, detail: str = "") -> None:
        self.residual = residual
        self.closest = closest
        self.iterations = iterations
        super().__init__(
            f"the constrained point cannot be brought onto the surface: after {iterations} "
            f"Newton iterations |Φ| = {residual:.3e}, closest reached |Φ| = {closest:.3e} "
            f"(tolerance 1e-10). {detail}Move the surface within the arm's reach or start "
            "from a configuration closer to it."
        )


class BranchAmbiguous(ConstraintError, RuntimeError):
    """The constraint Jacobian has lost rank here and no history or hint selects a branch."""
