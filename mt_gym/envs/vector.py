"""Native batched ``AgonistAntagonist-v0``: one exact step for all sub-envs at once."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ..plant import PlantParams, exact_step
from ..task import (
    RewardWeights,
    TerminationLimits,
    is_terminated,
    observation_bounds,
    observation_scale,
    step_cost,
    to_observation,
)
from .agonist_antagonist import AgonistAntagonistEnv
from .config import EnvConfig
from .rendering import Renderer

__all__ = ["AgonistAntagonistVectorEnv"]


class AgonistAntagonistVectorEnv(VectorEnv):
    """``num_envs`` independent copies of :class:`AgonistAntagonistEnv`, stepped as one batch.

    Same physics (:func:`mt_gym.plant.exact_step`), reward, termination and start states as the
    single env, through the same functions. Autoreset is ``NEXT_STEP``, as Gymnasium's
    ``CartPoleVectorEnv``: the step after a sub-env ends returns its reset observation with
    reward 0 and both flags False, and ignores its action. Truncation after
    ``max_episode_steps`` (default: the horizon) is done here, as ``TimeLimit`` does for the
    single env.

    Each sub-env has its own generator: ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``
    (a list of seeds is also accepted), exactly as ``SyncVectorEnv`` seeds single envs, so sub-env
    ``i`` reproduces the single env seeded with ``s + i`` across autoresets.

    ``reset(options=...)`` takes the single env's options, applied to every sub-env, and
    ``options={"reset_mask": mask}`` (boolean, shape ``(num_envs,)``) resets only those sub-envs.

    Parameters
    ----------
    num_envs : int
        Number of sub-envs.
    max_episode_steps : int or None
        Truncation step count; ``None`` gives ``round(horizon / control_dt)``.
    **kwargs
        As :class:`AgonistAntagonistEnv`.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": AgonistAntagonistEnv.metadata["render_fps"],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        params: PlantParams | None = None,
        control_dt: float = 0.01,
        horizon: float = 3.0,
        reward_weights: RewardWeights | None = None,
        termination_limits: TerminationLimits | None = None,
        reset_error: float = 0.1,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
    ) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.config = EnvConfig.create(
            params, control_dt, horizon, reward_weights, termination_limits, reset_error
        )
        if max_episode_steps is None:
            max_episode_steps = self.config.max_episode_steps
        elif max_episode_steps != self.config.max_episode_steps:
            warnings.warn(
                f"max_episode_steps={max_episode_steps} ({max_episode_steps * control_dt:g} s) "
                f"disagrees with horizon={horizon:g} s = {self.config.max_episode_steps} steps",
                stacklevel=2,
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = render_mode
        cfg = self.config
        self._step_fn = exact_step(cfg.params, cfg.control_dt)
        self.obs_scale = observation_scale(cfg.params)
        self._obs_high = observation_bounds(cfg.termination_limits)
        self.single_observation_space = spaces.Box(
            np.where(np.arange(6) >= 4, 0.0, -self._obs_high).astype(np.float32),
            self._obs_high.astype(np.float32),
            dtype=np.float32,
        )
        self.single_action_space = spaces.Box(0.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.state = np.zeros((self.num_envs, 6))
        self.last_action = np.zeros((self.num_envs, 2))
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        self.prev_done = np.zeros(self.num_envs, dtype=bool)
        self._rngs: list[np.random.Generator] = []
        self._renderers: list[Renderer] | None = None

    @property
    def params(self) -> PlantParams:
        return self.config.params

    @property
    def control_dt(self) -> float:
        return self.config.control_dt

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise ValueError(f"reset_mask must be a bool array of shape ({self.num_envs},)")
        self._seed(seed)
        for i in np.flatnonzero(mask):
            self.state[i] = self.config.initial_state(self._rngs[i], options)
        self.last_action[mask] = 0.0
        self.steps[mask] = 0
        self.prev_done[mask] = False
        return self._observation(), {"state": self.state.copy()}

    def step(self, actions: NDArray[np.float32]) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]
    ]:
        if not self._rngs:
            raise gym.error.ResetNeeded("Call reset before step.")
        cfg = self.config
        u = cfg.check_action(actions, (self.num_envs, 2))
        restart = self.prev_done
        u[restart] = 0.0
        self.state = self._step_fn(self.state, u)
        self.last_action = u
        self.steps += 1
        terminated = is_terminated(self.state, cfg.params, cfg.termination_limits)
        truncated = self.steps >= self.max_episode_steps  # as TimeLimit: even if terminated
        costs = step_cost(self.state, u, cfg.reward_weights, self.obs_scale)
        costs["cost_termination"] = np.where(terminated, cfg.termination_cost(self.steps), 0.0)
        reward = -sum(costs.values())
        if restart.any():
            for i in np.flatnonzero(restart):
                self.state[i] = cfg.initial_state(self._rngs[i], None)
            self.last_action[restart] = 0.0
            self.steps[restart] = 0
            terminated[restart] = truncated[restart] = False
            reward[restart] = 0.0
            for value in costs.values():
                value[restart] = 0.0
        self.prev_done = terminated | truncated
        info: dict[str, Any] = dict(costs)
        info["state"] = self.state.copy()
        return self._observation(), reward, terminated, truncated, info

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderers is None:
            fps = self.metadata["render_fps"]
            self._renderers = [Renderer(self.params, "rgb_array", fps) for _ in range(self.num_envs)]
        return tuple(
            r.draw(s, a) for r, s, a in zip(self._renderers, self.state, self.last_action, strict=True)
        )

    def close_extras(self, **kwargs: Any) -> None:
        self._renderers = None

    def _seed(self, seed: int | list[int | None] | None) -> None:
        if seed is None and self._rngs:
            return
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"expected {self.num_envs} seeds, got {len(seeds)}")
        self._rngs = [np.random.default_rng(s) for s in seeds]
        self._np_random, self._np_random_seed = gym.utils.seeding.np_random(
            None if seed is None else seeds[0]
        )

    def _observation(self) -> NDArray[np.float32]:
        return to_observation(self.state, self.obs_scale, self._obs_high)
