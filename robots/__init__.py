"""Robot models: any URDF arm turned into dynamics through Pinocchio.

>>> import robots
>>> arm = robots.load("paper_2link")
>>> arm.mass_matrix(arm.neutral()).shape
(2, 2)
"""

from robots.exceptions import (
    FrameNotFound,
    HybridControlError,
    InvalidStateError,
    JointNotFound,
    MalformedURDF,
    RobotError,
    RobotModelNotFound,
    URDFNotFound,
)
from robots.loading import ModelEntry, available_models, load
from robots.robot import PointDynamics, Robot

__all__ = [
    "FrameNotFound",
    "HybridControlError",
    "InvalidStateError",
    "JointNotFound",
    "MalformedURDF",
    "ModelEntry",
    "PointDynamics",
    "Robot",
    "RobotError",
    "RobotModelNotFound",
    "URDFNotFound",
    "available_models",
    "load",
]
