"""Robot models: any URDF arm turned into dynamics through Pinocchio.

>>> import robots
>>> arm = robots.load("paper_2link")
>>> arm.mass_matrix(arm.neutral()).shape
(2, 2)
"""

from robots import compile_cache  # noqa: F401 - first: the kernels' cache folder, keyed on the sources
from robots.exceptions import (
    ContinuousJointIndex,
    FrameNotFound,
    HybridControlError,
    InvalidRobotParameter,
    InvalidStateError,
    JointNotFound,
    MalformedURDF,
    NotOnUnitCircle,
    RobotError,
    RobotModelNotFound,
    UnphysicalURDF,
    UnsupportedJoint,
    URDFNotFound,
)
from robots.loading import ModelEntry, available_models, left_out_models, load, resolve_model
from robots.robot import UNIT_TOLERANCE, PointDynamics, Robot

__all__ = [
    "UNIT_TOLERANCE",
    "ContinuousJointIndex",
    "FrameNotFound",
    "HybridControlError",
    "InvalidRobotParameter",
    "InvalidStateError",
    "JointNotFound",
    "MalformedURDF",
    "ModelEntry",
    "NotOnUnitCircle",
    "PointDynamics",
    "Robot",
    "RobotError",
    "RobotModelNotFound",
    "URDFNotFound",
    "UnphysicalURDF",
    "UnsupportedJoint",
    "available_models",
    "left_out_models",
    "load",
    "resolve_model",
]
