"""mt_gym: Gymnasium environments for neural-excitation control of musculotendon mechanics.

Importing the package registers ``AgonistAntagonist-v0``.
"""

from gymnasium.envs.registration import register, registry

from .plant import MusculotendonParams, PlantParams

__version__ = "0.1.0"
__all__ = ["MusculotendonParams", "PlantParams", "__version__"]

DEFAULT_MAX_EPISODE_STEPS = 300  # 3 s horizon at the default 10 ms control period

if "AgonistAntagonist-v0" not in registry:
    register(
        id="AgonistAntagonist-v0",
        entry_point="mt_gym.envs:AgonistAntagonistEnv",
        vector_entry_point="mt_gym.envs:AgonistAntagonistVectorEnv",
        max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
    )
