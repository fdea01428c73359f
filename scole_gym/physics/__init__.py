"""SCOLE physics: parameters, structure, modes, nonlinear and perturbation models.

numpy and scipy only; nothing here imports gymnasium.
"""

from .maneuver import PRESETS, Maneuver, bang_bang
from .model import CONFIGS, SCOLEModel, free_free_modes, make_model
from .parameters import LabParameters, OrbitParameters
from .perturbation import PerturbationModel

__all__ = [
    "CONFIGS",
    "LabParameters",
    "Maneuver",
    "OrbitParameters",
    "PRESETS",
    "PerturbationModel",
    "SCOLEModel",
    "bang_bang",
    "free_free_modes",
    "make_model",
]
