"""Errors raised while building or evaluating a constraint."""

from __future__ import annotations

from robots.exceptions import HybridControlError

__all__ = [
    "BranchAmbiguous",
    "ConstraintError",
    "DegenerateSurface",
    "InvalidConstraint",
    "InvalidExpression",
    "InvalidSurface",
    "OrientationSingular",
    "RedundantConstraints",
    "SurfaceUnreachable",
    "TooManyConstraints",
]


class ConstraintError(HybridControlError):
    """Base class of the errors of the constraint module."""


class InvalidSurface(ConstraintError, ValueError):
    """A surface parameter is invalid: a zero normal or axis, a non-positive radius, NaN, or a
    user function that returns the wrong shape or a non-finite value."""


class InvalidExpression(InvalidSurface):
    """The text of :meth:`ImplicitSurface.from_expression` is not an allowed expression."""

    def __init__(self, expression: str, reason: str) -> None:
        self.expression = expression
        self.reason = reason
        super().__init__(f"the surface expression {expression!r} is not accepted: {reason}")


class DegenerateSurface(InvalidSurface):
    """∇φ vanishes on φ = 0 (φ = g² instead of g): J_Φ would have lost rank at every step."""


class InvalidConstraint(ConstraintError, ValueError):
    """A constraint argument is invalid: an offset that is not 3 finite numbers, no surfaces."""


class RedundantConstraints(InvalidConstraint):
    """Surfaces that repeat one another (two identical planes), or that have no common point:
    J_Φ has lower rank than the number of surfaces everywhere, so no branch hint can help."""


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


class OrientationSingular(ConstraintError, RuntimeError):
    """An orientation constraint evaluated where its formulation has no value: the tool turned
    by π from its target (the one configuration a minimal three- or two-number measure of a
    rotation or a direction cannot represent), a normal field with ∇φ = 0 (a sphere's centre),
    or a tangent frame whose reference direction is along the normal.

    Attributes:
        what: which quantity degenerated.
        margin: its value (0 at the singularity itself).
    """

    def __init__(self, what: str, margin: float, advice: str) -> None:
        self.what = what
        self.margin = margin
        super().__init__(f"{what} (margin {margin:.3e}): {advice}")
