"""Gymnasium environments composed of :mod:`mt_gym.plant` and :mod:`mt_gym.task`."""

from .agonist_antagonist import AgonistAntagonistEnv
from .config import EnvKwargs
from .vector import AgonistAntagonistVectorEnv

__all__ = ["AgonistAntagonistEnv", "AgonistAntagonistVectorEnv", "EnvKwargs"]
