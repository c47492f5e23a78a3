"""Constraint geometry: surfaces on a point of the arm → Φ, J_Φ, J̇_Φ v, L, reduced model.

>>> import numpy as np, robots
>>> from constraints import Plane, SurfaceConstraint
>>> arm = robots.load("paper_2link")
>>> wall = SurfaceConstraint(arm, Plane([0, 0, 0], [1, 0, 0]), independent_joints=["joint1"])
>>> wall.nullspace(np.array([0.4, np.pi - 0.8])).ravel().round(12).tolist()
[1.0, -2.0]
"""

# isort: off
import robots.compile_cache  # noqa: F401 - first: the kernels' cache folder

# isort: on
from constraints.constraint import ConstrainedTerms, Constraint, ReducedModel
from constraints.exceptions import (
    BranchAmbiguous,
    ConstraintError,
    DegenerateSurface,
    InvalidConstraint,
    InvalidExpression,
    InvalidSurface,
    RedundantConstraints,
    SurfaceUnreachable,
    TooManyConstraints,
)
from constraints.joint_space import JointSpaceConstraint
from constraints.nullspace import NullSpaceInfo, TangentBasis
from constraints.surface_constraint import SurfaceConstraint
from constraints.surfaces import (
    Cylinder,
    ImplicitSurface,
    Plane,
    Sphere,
    Surface,
    surface_from_description,
)

__all__ = [
    "BranchAmbiguous",
    "ConstrainedTerms",
    "Constraint",
    "ConstraintError",
    "Cylinder",
    "DegenerateSurface",
    "ImplicitSurface",
    "InvalidConstraint",
    "InvalidExpression",
    "InvalidSurface",
    "JointSpaceConstraint",
    "NullSpaceInfo",
    "Plane",
    "ReducedModel",
    "RedundantConstraints",
    "Sphere",
    "Surface",
    "SurfaceConstraint",
    "SurfaceUnreachable",
    "TangentBasis",
    "TooManyConstraints",
    "surface_from_description",
]
