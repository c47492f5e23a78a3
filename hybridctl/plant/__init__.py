"""Plants: the constrained arm that produces the physical constraint force λ."""

from hybridctl.plant.base import Plant, PlantEvaluation
from hybridctl.plant.compliant import CompliantPlant
from hybridctl.plant.disturbance import NoDisturbance, PaperDisturbance, SinusoidalDisturbance
from hybridctl.plant.friction import JointFriction
from hybridctl.plant.rigid import RigidPlant

__all__ = [
    "CompliantPlant",
    "JointFriction",
    "NoDisturbance",
    "PaperDisturbance",
    "Plant",
    "PlantEvaluation",
    "RigidPlant",
    "SinusoidalDisturbance",
]
