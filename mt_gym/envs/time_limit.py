"""Truncation at the env's own horizon, so that the time limit and ``horizon`` are one fact.

The ids register no fixed ``max_episode_steps``: their entry point :func:`make_env_with_horizon`
builds the env and wraps it in :class:`HorizonLimit`, a ``TimeLimit`` whose step count is
derived from the env's ``horizon / control_dt``. A fixed registered count would truncate
``gym.make(id, control_dt=0.001, horizon=0.5)`` after 300 steps, silently.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.wrappers import TimeLimit

from .agonist_antagonist import AgonistAntagonistEnv, plant_env

__all__ = ["HorizonLimit", "make_env_with_horizon"]


class HorizonLimit(TimeLimit):
    """``TimeLimit`` after ``round(horizon / control_dt)`` steps of the wrapped env."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env, plant_env(env).config.max_episode_steps)
        # Recorded without arguments: the count is derived again wherever the env is remade.
        gym.utils.RecordConstructorArgs.__init__(self)


def make_env_with_horizon(**kwargs: Any) -> HorizonLimit:
    """``HorizonLimit(AgonistAntagonistEnv(**kwargs))``: the registered ids' entry point."""
    return HorizonLimit(AgonistAntagonistEnv(**kwargs))
