"""The training wrappers of :mod:`mt_gym.rl.wrappers` over the native vector env.

:func:`mt_gym.rl.env_factory.make_training_vec_env` trains on
:class:`mt_gym.rl.sb3_vec_env.SB3VecEnv` (one batched step for all envs) instead of
``DummyVecEnv`` over single envs when that is faster; these ``VecEnvWrapper`` s then apply the
same maps as the single-env wrappers, through the same functions, to all sub-envs at once.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from .sb3_vec_env import SB3VecEnv
from .wrappers import (
    LastExcitation,
    PrecisionShaping,
    ResidualLQR,
    ResidualTrackingLQR,
    SignedExcitation,
    StartDraws,
    SymmetricExcitation,
)

__all__ = []


def _native(venv: VecEnv) -> SB3VecEnv:
    inner = venv
    while isinstance(inner, VecEnvWrapper):
        inner = inner.venv
    if not isinstance(inner, SB3VecEnv):
        raise ValueError("the vector training wrappers need an SB3VecEnv underneath")
    return inner


class _VecActionMap(VecEnvWrapper):
    """A single-env action wrapper's map (its static ``excitations``) for every sub-env."""

    #: The single-env wrapper whose map this applies, and the size of its action.
    wrapper: Any = None
    size = 0

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv, action_space=gym.spaces.Box(-1.0, 1.0, (self.size,),
                                                           dtype=np.float32))

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(self.wrapper.excitations(actions))

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        return self.venv.step_wait()


class VecSignedExcitation(_VecActionMap):
    """:class:`~mt_gym.rl.wrappers.SignedExcitation` for every sub-env: action ``w ∈ [-1, 1]``."""

    wrapper, size = SignedExcitation, 1


class VecSymmetricExcitation(_VecActionMap):
    """:class:`~mt_gym.rl.wrappers.SymmetricExcitation` for every sub-env: action
    ``a ∈ [-1, 1]²``."""

    wrapper, size = SymmetricExcitation, 2


class VecResidualLQR(VecEnvWrapper):
    """:class:`~mt_gym.rl.wrappers.ResidualLQR` for every sub-env (the same arguments): action
    ``r ∈ [-1, 1]`` added to the LQR's signed excitation at each sub-env's last observation
    (after a same-step autoreset, the reset one, which the next action answers)."""

    wrapper: type[ResidualLQR] = ResidualLQR

    def __init__(self, venv: VecEnv, **gate: Any) -> None:
        super().__init__(venv, action_space=gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32))
        self.gate = self.wrapper.gate_kwargs(gate)
        self._obs: Any = None  # the last observations (a Box env's array)

    def reset(self) -> Any:
        self._obs = self.venv.reset()
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        if self._obs is None:
            raise RuntimeError(f"{type(self).__name__}: call reset before step")
        self.venv.step_async(self.wrapper.excitations(actions, self._obs, **self.gate))

    def step_wait(self) -> Any:
        obs, reward, dones, infos = self.venv.step_wait()
        self._obs = obs
        return obs, reward, dones, infos


class VecResidualTrackingLQR(VecResidualLQR):
    """:class:`~mt_gym.rl.wrappers.ResidualTrackingLQR` for every sub-env."""

    wrapper = ResidualTrackingLQR


class VecMovingStarts(VecEnvWrapper):
    """:class:`~mt_gym.rl.wrappers.MovingStarts` for every sub-env: sub-env ``i`` draws its
    starts from a generator seeded ``seed + i`` (:meth:`seed`), as the single-env wrapper in
    ``DummyVecEnv`` does; a moving start replaces the rest start that the native env's reset
    (or same-step autoreset) just made, by a reset of that sub-env alone from the drawn state.
    The starts are those of the single-env stack, which also resets twice for a moving one."""

    def __init__(self, venv: VecEnv, **kwargs: Any) -> None:
        super().__init__(venv)
        self._native = _native(venv)
        self.starts = StartDraws(**kwargs)
        self._rngs = [np.random.default_rng() for _ in range(venv.num_envs)]

    def seed(self, seed: int | None = None) -> Any:
        if seed is not None:
            self._rngs = [np.random.default_rng(seed + i) for i in range(self.num_envs)]
        return self.venv.seed(seed)

    def _restart(self, obs: np.ndarray, index: np.ndarray) -> np.ndarray:
        native = self._native.venv
        for i in index.tolist():
            state = self.starts.draw(self._rngs[i], native.params)
            if state is not None:
                mask = np.zeros(self.num_envs, dtype=bool)
                mask[i] = True
                reset_obs, _ = native.reset(options={"reset_mask": mask, "state": state})
                obs[i] = reset_obs[i]
        return obs

    def reset(self) -> Any:
        obs = np.array(self.venv.reset())
        return self._restart(obs, np.arange(self.num_envs))

    def step_wait(self) -> Any:
        obs, reward, dones, infos = self.venv.step_wait()
        if dones.any():
            obs = self._restart(np.array(obs), np.flatnonzero(dones))
        return obs, reward, dones, infos


class VecLastExcitation(VecEnvWrapper):
    """:class:`~mt_gym.rl.wrappers.LastExcitation` for every sub-env: the excitations this
    step applied (the actions it passes down, clipped to ``[0, 1]`` as the env clips them)
    appended, zeros for a sub-env just reset; its ``terminal_observation`` gets the step's
    excitations, as the single-env stack's last observation of the episode has them."""

    def __init__(self, venv: VecEnv) -> None:
        space = LastExcitation.extended_space(venv.observation_space)
        super().__init__(venv, observation_space=space)
        self._last = np.zeros((self.num_envs, LastExcitation.SIZE), dtype=space.dtype)

    def reset(self) -> Any:
        self._last[:] = 0
        return np.concatenate((np.asarray(self.venv.reset()), self._last), axis=1)

    def step_async(self, actions: np.ndarray) -> None:
        self._last = np.clip(np.asarray(actions, dtype=self._last.dtype), 0.0, 1.0)
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        obs, reward, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones).tolist():
            if "terminal_observation" in infos[i]:
                infos[i]["terminal_observation"] = np.concatenate(
                    (infos[i]["terminal_observation"], self._last[i]))
        self._last[dones] = 0
        return np.concatenate((np.asarray(obs), self._last), axis=1), reward, dones, infos


class VecPrecisionReward(VecEnvWrapper):
    """:class:`~mt_gym.rl.wrappers.PrecisionReward` for every sub-env, on the final state of
    each step (before the same-step reset), as the single-env wrapper sees it."""

    def __init__(self, venv: VecEnv, **kwargs: Any) -> None:
        super().__init__(venv)
        self._native = _native(venv)
        self._shaping = PrecisionShaping(**kwargs)
        self._error_scale = float(self._native.venv.obs_scale[0])

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, reward, dones, infos = self.venv.step_wait()
        error = np.asarray(self._native.step_info["state"][:, 0])
        shaping = self._shaping(error, self._native.step_terminated, self._error_scale)
        for info, value in zip(infos, shaping.tolist(), strict=True):
            info["reward_shaping"] = value
        return obs, (reward + shaping).astype(np.float32), dones, infos


#: Vector counterparts of :data:`mt_gym.rl.wrappers.WRAPPERS`, by the same names.
VEC_WRAPPERS: dict[str, type[VecEnvWrapper]] = {
    "mt_gym.rl.wrappers.LastExcitation": VecLastExcitation,
    "mt_gym.rl.wrappers.MovingStarts": VecMovingStarts,
    "mt_gym.rl.wrappers.PrecisionReward": VecPrecisionReward,
    "mt_gym.rl.wrappers.ResidualLQR": VecResidualLQR,
    "mt_gym.rl.wrappers.ResidualTrackingLQR": VecResidualTrackingLQR,
    "mt_gym.rl.wrappers.SignedExcitation": VecSignedExcitation,
    "mt_gym.rl.wrappers.SymmetricExcitation": VecSymmetricExcitation,
}
