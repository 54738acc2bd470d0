"""The agonist-antagonist musculotendon plant: parameters, eq. (14), exact step, eq. (22).

Pure numpy/scipy; knows nothing of rewards, episodes or gymnasium.
"""

from .dynamics import STATE_NAMES, STATE_UNITS, activation_rates, dynamics, mechanical_matrices
from .linearize import closed_loop_matrices, jacobian
from .params import MusculotendonParams, PlantParams
from .stacked import StackedExactStep
from .zoh import ExactStep, exact_step, step

__all__ = [
    "STATE_NAMES",
    "STATE_UNITS",
    "ExactStep",
    "MusculotendonParams",
    "PlantParams",
    "StackedExactStep",
    "activation_rates",
    "closed_loop_matrices",
    "dynamics",
    "exact_step",
    "jacobian",
    "mechanical_matrices",
    "step",
]
