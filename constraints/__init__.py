"""Constraint geometry: surfaces on a point of the arm and orientations of a frame → Φ, J_Φ,
J̇_Φ v, L, reduced model.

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
from constraints.combined import CombinedConstraint, constraint_from_description, tool_point
from constraints.constraint import ConstrainedTerms, Constraint, ConstraintRow, ReducedModel
from constraints.exceptions import (
    BranchAmbiguous,
    ConstraintError,
    DegenerateSurface,
    InvalidConstraint,
    InvalidExpression,
    InvalidSurface,
    OrientationSingular,
    RedundantConstraints,
    SurfaceUnreachable,
    TooManyConstraints,
)
from constraints.joint_space import JointSpaceConstraint
from constraints.motion import Motion, MotionState, PoseTrajectory, Rotation, Translation
from constraints.moving_constraint import MovingSurfaceConstraint
from constraints.moving_surface import MovingSurface, SurfaceRates
from constraints.nullspace import NullSpaceInfo, TangentBasis
from constraints.orientation import (
    AxisAlignment,
    FixedAxis,
    FixedOrientation,
    HeldDirection,
    OrientationConstraint,
    SurfaceOrientation,
)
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
    "AxisAlignment",
    "BranchAmbiguous",
    "CombinedConstraint",
    "ConstrainedTerms",
    "Constraint",
    "ConstraintError",
    "ConstraintRow",
    "Cylinder",
    "DegenerateSurface",
    "FixedAxis",
    "FixedOrientation",
    "HeldDirection",
    "ImplicitSurface",
    "InvalidConstraint",
    "InvalidExpression",
    "InvalidSurface",
    "JointSpaceConstraint",
    "Motion",
    "MotionState",
    "MovingSurface",
    "MovingSurfaceConstraint",
    "NullSpaceInfo",
    "OrientationConstraint",
    "OrientationSingular",
    "Plane",
    "PoseTrajectory",
    "ReducedModel",
    "RedundantConstraints",
    "Rotation",
    "Sphere",
    "Surface",
    "SurfaceConstraint",
    "SurfaceOrientation",
    "SurfaceRates",
    "SurfaceUnreachable",
    "TangentBasis",
    "TooManyConstraints",
    "Translation",
    "constraint_from_description",
    "surface_from_description",
    "tool_point",
]
