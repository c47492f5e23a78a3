"""References for the hybrid law, by where they are given: the independent coordinates
(:mod:`~hybridctl.references.joint_space`) or the constrained point's path on the surface
(:mod:`~hybridctl.references.task_space`); what every reference is and the checks against its
constraint and arm in :mod:`~hybridctl.references.base`."""

from hybridctl.references.base import (
    Reference,
    ReferenceSample,
    ReferenceTable,
    check_fits,
    check_within_limits,
    no_task_space,
)
from hybridctl.references.joint_space import IndependentTrajectory, PaperReference
from hybridctl.references.task_space import (
    TaskSpaceReference,
    circle_path,
    line_path,
    smooth_ramp,
)

__all__ = [
    "IndependentTrajectory",
    "PaperReference",
    "Reference",
    "ReferenceSample",
    "ReferenceTable",
    "TaskSpaceReference",
    "check_fits",
    "check_within_limits",
    "circle_path",
    "line_path",
    "no_task_space",
    "smooth_ramp",
]
