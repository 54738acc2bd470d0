"""A stable-baselines3 ``VecEnv`` over the native vector env: one process, one batched step.

Needs the ``rl`` extra (stable-baselines3); ``import mt_gym`` never imports this module.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from ..envs.vector import AgonistAntagonistVectorEnv

__all__ = ["SB3VecEnv"]


class SB3VecEnv(VecEnv):
    """SB3's ``VecEnv`` API (4-tuple step, same-step autoreset) on
    :class:`~mt_gym.envs.AgonistAntagonistVectorEnv`.

    Behaves as SB3's ``DummyVecEnv`` over single ``AgonistAntagonist-v0`` envs: when a sub-env
    ends, the returned observation is already the reset one, ``infos[i]["terminal_observation"]``
    holds the last observation of the episode and ``infos[i]["TimeLimit.truncated"]`` says
    whether it was cut by the time limit; ``seed(s)`` seeds sub-env ``i`` with ``s + i`` at the
    next reset. With the same seeds and actions it returns what ``DummyVecEnv`` returns, up to
    float round-off (``tests/test_sb3_vec_env.py``).

    Parameters
    ----------
    venv : AgonistAntagonistVectorEnv or int
        The native env, or a number of sub-envs to create one with ``env_kwargs``.
    rescale_actions : bool
        Accept actions in [-1, 1] (where SB3 learns best) and map them affinely onto the env's
        [0, 1]: ``u = (a + 1) / 2``, as Gymnasium's ``RescaleAction(env, -1, 1)`` does.
    full_info : bool
        Also copy the per-sub-env cost terms and physical state into each info dict, as the
        single env returns them (costs one dict update per sub-env and step).
    **env_kwargs
        Passed to :class:`~mt_gym.envs.AgonistAntagonistVectorEnv` when ``venv`` is an int.
    """

    def __init__(
        self,
        venv: AgonistAntagonistVectorEnv | int,
        rescale_actions: bool = False,
        full_info: bool = False,
        **env_kwargs: Any,
    ) -> None:
        if isinstance(venv, (int, np.integer)):
            venv = AgonistAntagonistVectorEnv(num_envs=int(venv), **env_kwargs)
        elif env_kwargs:
            raise ValueError("env_kwargs are only used when venv is a number of sub-envs")
        if not isinstance(venv, AgonistAntagonistVectorEnv):
            raise ValueError(f"venv must be an AgonistAntagonistVectorEnv, got {type(venv).__name__}")
        self.venv = venv
        self.rescale_actions = rescale_actions
        self.full_info = full_info
        single = venv.single_action_space
        action_space = (
            spaces.Box(-1.0, 1.0, single.shape, dtype=np.float32) if rescale_actions else single
        )
        super().__init__(venv.num_envs, venv.single_observation_space, action_space)
        self._actions: np.ndarray | None = None
        self.step_info: dict[str, Any] = {}
        self.step_terminated = np.zeros(self.num_envs, dtype=bool)

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        seed = None if all(s is None for s in seeds) else list(seeds)
        options = self._options[0] if self._options and self._options[0] else None
        if any(opt != self._options[0] for opt in self._options):
            raise ValueError("SB3VecEnv applies one set of reset options to every sub-env")
        obs, info = self.venv.reset(seed=seed, options=options)
        self.reset_infos = [{"state": s} for s in info["state"]]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        self._actions = (actions + 1.0) / 2.0 if self.rescale_actions else actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async must be called before step_wait")
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        # The native step's arrays before the same-step reset, for VecEnv wrappers that need the
        # final state of an episode (mt_gym.rl.vec_wrappers).
        self.step_info, self.step_terminated = info, terminated
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [
            {"TimeLimit.truncated": t} for t in (truncated & ~terminated).tolist()
        ]
        if self.full_info:
            for key, value in info.items():
                if isinstance(value, dict):  # a variant's info["params"]: a dict of arrays
                    for i, d in enumerate(infos):
                        d[key] = {name: float(v[i]) for name, v in value.items()}
                    continue
                for d, v in zip(infos, value, strict=True):
                    d[key] = v.copy() if key == "state" else float(v)
        ended = np.flatnonzero(dones)
        if ended.size:
            # Same-step autoreset, as SB3 expects: reset the finished sub-envs now, so the
            # native env's next step does not spend a NEXT_STEP reset on them.
            reset_obs, reset_info = self.venv.reset(options={"reset_mask": dones})
            for i in ended.tolist():
                infos[i]["terminal_observation"] = obs[i]
                self.reset_infos[i] = {"state": reset_info["state"][i].copy()}
            obs = obs.copy()
            obs[ended] = reset_obs[ended]
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attributes are shared by all sub-envs (one config), so every index gets the native
        env's value."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            "the sub-envs of the native vector env share one configuration; create a new "
            "SB3VecEnv instead of setting attributes on it"
        )

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Only ``render`` is meaningful per sub-env; other methods act on the whole batch."""
        if method_name == "render":
            return list(self.get_images())
        raise AttributeError(f"env_method({method_name!r}) is not supported by SB3VecEnv")

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
