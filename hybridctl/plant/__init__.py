"""Plants: the constrained arm that produces the physical constraint force λ."""

from hybridctl.plant.base import Plant, PlantEvaluation
from hybridctl.plant.compliant import CompliantPlant
from hybridctl.plant.disturbance import NoDisturbance, PaperDisturbance, SinusoidalDisturbance
from hybridctl.plant.friction import JointFriction
from hybridctl.plant.rigid import RigidPlant
from hybridctl.plant.sensors import ForceSensor, IdealForceSensor, SampledForceSensor

__all__ = [
    "CompliantPlant",
    "ForceSensor",
    "IdealForceSensor",
    "JointFriction",
    "NoDisturbance",
    "PaperDisturbance",
    "Plant",
    "PlantEvaluation",
    "RigidPlant",
    "SampledForceSensor",
    "SinusoidalDisturbance",
]
