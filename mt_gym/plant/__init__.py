"""The agonist-antagonist musculotendon plant: parameters, eq. (14), exact step, eq. (22).

Pure numpy/scipy; knows nothing of rewards, episodes or gymnasium.
"""

from .dynamics import STATE_NAMES, STATE_UNITS, dynamics
from .linearize import jacobian, pd_linearization
from .params import MusculotendonParams, PlantParams
from .stacked import StackedExactStep
from .zoh import ExactStep, exact_step

__all__ = ["STATE_NAMES", "STATE_UNITS", "ExactStep", "MusculotendonParams", "PlantParams",
           "StackedExactStep", "dynamics", "exact_step", "jacobian", "pd_linearization"]
