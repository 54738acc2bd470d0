"""mt_gym: Gymnasium environments for neural-excitation control of musculotendon mechanics.

Importing the package registers ``AgonistAntagonist-v0`` (the paper's regulation task) and two
of its variants: ``AgonistAntagonistTracking-v0`` (a smooth random target ``xd(t)``) and
``AgonistAntagonistRandomized-v0`` (plant parameters drawn per episode).
"""

from gymnasium.envs.registration import register, registry

from .plant import MusculotendonParams, PlantParams

__version__ = "0.1.0"
__all__ = ["MusculotendonParams", "PlantParams", "__version__"]

DEFAULT_MAX_EPISODE_STEPS = 300  # 3 s horizon at the default 10 ms control period

#: Registered ids and their keyword arguments (mappings, as YAML files would give them).
ENV_IDS = {
    "AgonistAntagonist-v0": {},
    # |r| <= 40 mm within 0.1-0.5 Hz; starts within 50 mm of the moving target
    "AgonistAntagonistTracking-v0": {"reference": {"kind": "random"}, "reset_error": 0.05},
    # mass, viscosity, F0M, time constants and LsT per episode (ParameterRandomization())
    "AgonistAntagonistRandomized-v0": {"randomization": True},
}

for _id, _kwargs in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="mt_gym.envs:AgonistAntagonistEnv",
            vector_entry_point="mt_gym.envs:AgonistAntagonistVectorEnv",
            max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
            kwargs=_kwargs,
        )
