"""mt_gym: Gymnasium environments for neural-excitation control of musculotendon mechanics.

The names a user needs: the registered ids (:data:`ENV_IDS`), :func:`rollout` (one episode of
any policy), :class:`BenchmarkCost` (the cost ``J``), :func:`benchmark_cases`, the paper's
:class:`SwitchedTanhPD` and the :class:`SwitchedLQR`, and :func:`load_agent` (a shipped agent;
imported lazily, it needs the ``rl`` extra).

Importing the package registers ``AgonistAntagonist-v0`` (the paper's regulation task) and two
of its variants: ``AgonistAntagonistTracking-v0`` (a smooth random target ``xd(t)``) and
``AgonistAntagonistRandomized-v0`` (plant parameters drawn per episode).
"""

from typing import Any

from gymnasium.envs.registration import register, registry

from .benchmark.cases import benchmark_cases
from .controllers import SwitchedLQR, SwitchedTanhPD
from .cost import BenchmarkCost
from .evaluation import Trajectory, rollout
from .ids import ENV_IDS
from .plant import MusculotendonParams, PlantParams

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "BenchmarkCost", "MusculotendonParams", "PlantParams", "SwitchedLQR",
           "SwitchedTanhPD", "Trajectory", "__version__", "benchmark_cases", "load_agent",
           "rollout"]


def __getattr__(name: str) -> Any:
    """``mt_gym.load_agent``, imported on first use: it needs the ``rl`` extra (torch), which
    ``import mt_gym`` never imports."""
    if name == "load_agent":
        from .rl.loading import load_agent

        return load_agent
    raise AttributeError(f"module 'mt_gym' has no attribute {name!r}")

for _id, _kwargs in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            # the env in a TimeLimit derived from its horizon: no fixed max_episode_steps that a
            # non-default horizon or control_dt could silently disagree with
            entry_point="mt_gym.envs:make_env_with_horizon",
            vector_entry_point="mt_gym.envs:AgonistAntagonistVectorEnv",
            kwargs=_kwargs,
        )
