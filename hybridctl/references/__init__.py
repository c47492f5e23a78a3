"""References for the hybrid law, by where they are given: the independent coordinates
(:mod:`~hybridctl.references.joint_space`) or the constrained point's path on the surface
(:mod:`~hybridctl.references.task_space`); what every reference is and the checks against its
constraint and arm in :mod:`~hybridctl.references.base`. Paths drawn in a surface's own
coordinates (:mod:`~hybridctl.references.patterns` on a :mod:`~hybridctl.references.surface_chart`)
and force profiles (:mod:`~hybridctl.references.forces`) feed a task-space reference; the smooth
clocks they share are in :mod:`~hybridctl.references.timing`."""

from hybridctl.references.base import (
    Reference,
    ReferenceSample,
    ReferenceTable,
    check_fits,
    check_within_limits,
    no_task_space,
)
from hybridctl.references.carried import CarriedPathReference
from hybridctl.references.forces import ForceProfile
from hybridctl.references.joint_space import IndependentTrajectory, PaperReference
from hybridctl.references.patterns import Lissajous, Raster, Spiral, SurfacePath, Waypoints
from hybridctl.references.surface_chart import PathSample, PlanarSample, SurfaceChart
from hybridctl.references.task_space import (
    TaskSpaceReference,
    circle_path,
    line_path,
)
from hybridctl.references.timing import smooth_ramp

__all__ = [
    "CarriedPathReference",
    "ForceProfile",
    "IndependentTrajectory",
    "Lissajous",
    "PaperReference",
    "PathSample",
    "PlanarSample",
    "Raster",
    "Reference",
    "ReferenceSample",
    "ReferenceTable",
    "Spiral",
    "SurfaceChart",
    "SurfacePath",
    "TaskSpaceReference",
    "Waypoints",
    "check_fits",
    "check_within_limits",
    "circle_path",
    "line_path",
    "no_task_space",
    "smooth_ramp",
]
