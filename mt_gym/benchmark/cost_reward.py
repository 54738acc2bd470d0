r"""The benchmark cost as a reward, so that any RL library's own evaluation scores an agent
exactly as ``mt-gym benchmark`` does.

:class:`CostReward` replaces the env's reward by ``-ℓ_k`` of :class:`mt_gym.cost.BenchmarkCost`
(the stage cost of period ``k``) and, on the step that terminates an episode, by minus the
termination charge ``(N - t + 1) h r_term``, so that an episode's return is ``-J`` (the sum of
the module docstring of :mod:`mt_gym.cost`). Given benchmark cases, reset ``i`` starts from case
``i mod n``: SB3's ``evaluate_policy(model, env, n_eval_episodes=n)`` then returns the mean of
``-J`` over the cases (``mt_gym.rl.loading.agent_env`` builds that env for a trained agent).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

from ..cost import BenchmarkCost
from ..envs.agonist_antagonist import plant_env

__all__ = ["CostReward"]


class CostReward(gym.Wrapper):
    """Reward ``-ℓ_k`` (module docstring) on an ``AgonistAntagonist-v0`` env.

    Parameters
    ----------
    env : gym.Env
        The plain env (or a wrapper of it whose ``info["state"]`` is the physical state), at a
        control period that divides the cost's horizon.
    states : array_like, optional
        Initial states ``(n, 6)``; reset ``i`` without ``options`` starts from ``states[i % n]``.
    cost : BenchmarkCost, optional
        The benchmark's (default).
    """

    def __init__(self, env: gym.Env, states: ArrayLike | None = None,
                 cost: BenchmarkCost | None = None) -> None:
        super().__init__(env)
        self.cost = cost or BenchmarkCost()
        self.control_dt = float(plant_env(env).control_dt)
        self.n_steps = self.cost.steps(self.control_dt)
        self.states = None if states is None else np.atleast_2d(np.asarray(states, np.float64))
        if self.states is not None and self.states.shape[1:] != (6,):
            raise ValueError(f"states must have shape (n, 6), got {self.states.shape}")
        self.resets = 0
        self._error = 0.0
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None,
              ) -> tuple[Any, dict[str, Any]]:
        if options is None and self.states is not None:
            options = {"state": self.states[self.resets % len(self.states)]}
        self.resets += 1
        obs, info = self.env.reset(seed=seed, options=options)
        self._error, self._t = float(info["state"][0]), 0
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, _, terminated, truncated, info = self.env.step(action)
        self._t += 1
        if terminated:
            reward = -(self.n_steps - self._t + 1) * self.control_dt * self.cost.termination_rate
        else:
            u = np.asarray(plant_env(self.env).last_action, dtype=np.float64)
            error = float(info["state"][0])
            reward = -float(self.cost.stage(self._error, error, u[0], u[1], self.control_dt))
            self._error = error
        return obs, reward, terminated, truncated, info
