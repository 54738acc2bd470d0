r"""Wrappers of the training pipeline only; the env itself and the benchmark never use them.

The action wrappers map a policy's action in ``[-1, 1]^k`` (the range SB3's Gaussian (PPO)
and squashed-Gaussian (SAC) policies are built for) onto the env's excitations in ``[0, 1]²``,
each on its own, over the plain env: a hyperparameter file lists the one it wants in
``env_wrapper`` and nothing is added implicitly, so rl-baselines3-zoo, plain SB3
(:func:`mt_gym.rl.agent.agent_env`) and :class:`mt_gym.rl.agent.TrainedAgent` (through
:func:`action_map`) build the same env from the same list.

* :class:`SymmetricExcitation`: ``a ∈ [-1, 1]²`` -> ``u = (a + 1) / 2``, Gymnasium's
  ``RescaleAction`` to ``[-1, 1]²``.
* :class:`SignedExcitation`: a one-dimensional action ``w ∈ [-1, 1]``, the signed excitation
  of the switched controllers, ``u1 = max(w, 0)``, ``u2 = max(-w, 0)``: the centre of the
  action space is "both muscles off" (the rest equilibrium) instead of ``u1 = u2 = 0.5``, and
  the policy cannot co-activate (which costs effort and, in this model, buys nothing).
* :class:`ResidualLQR`: a residual policy on the switched LQR, a one-dimensional action
  ``r ∈ [-1, 1]`` added to the LQR's signed excitation, ``w = clip(w_LQR(obs) + r, -1, 1)``,
  then mapped as :class:`SignedExcitation` does: ``r = 0`` is exactly
  :class:`mt_gym.controllers.SwitchedLQR`, so a policy whose mean starts near zero (SB3's
  orthogonal init with gain 0.01 on the action head) starts as the LQR and learns a
  correction only.
* :class:`PrecisionReward`: reward shaping for the 1 mm success band.

Why shaping: the env's error term ``w_e (x̃1/0.13515 m)²`` is 5.5e-5 at 1 mm, so the quadratic
reward hardly distinguishes 1 mm from 0.1 mm, while success asks for ``|x̃1| < 1 mm`` over the
last 0.5 s. :class:`PrecisionReward` adds

.. math:: r' = r - w_{abs}\,\frac{|\tilde x_1|}{e_s} + b\,\mathbb 1[|\tilde x_1| < \delta],

an absolute-error term whose gradient does not vanish at zero and a bonus for each step inside
the band ``δ``. The benchmark scores with :class:`mt_gym.cost.BenchmarkCost`, never with this.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import RescaleAction

__all__ = ["PrecisionReward", "PrecisionShaping", "ResidualLQR", "SignedExcitation",
           "SymmetricExcitation", "action_map"]


class SymmetricExcitation(RescaleAction):
    """Action ``a ∈ [-1, 1]²`` -> excitations ``u = (a + 1) / 2`` (Gymnasium's
    ``RescaleAction``); :meth:`excitations` is the same map on arrays."""

    def __init__(self, env: gym.Env) -> None:
        low = np.full(env.action_space.shape, -1.0, dtype=np.float32)
        super().__init__(env, low, -low)

    @staticmethod
    def excitations(a: Any) -> np.ndarray:
        """``clip((a + 1) / 2, 0, 1)``, batched over leading axes, in float32 as the env
        receives it."""
        a = np.asarray(a, dtype=np.float32)
        return np.clip(0.5 * (a + np.float32(1.0)), 0.0, 1.0).astype(np.float32)


class SignedExcitation(gym.ActionWrapper):
    """Action ``w ∈ [-1, 1]`` -> excitations ``(max(w, 0), max(-w, 0))`` in ``[0, 1]²``, over
    the plain env; :meth:`excitations` is the same map on arrays."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    @staticmethod
    def excitations(w: Any) -> np.ndarray:
        """``(u1, u2) = (clip(w, 0, 1), clip(-w, 0, 1))`` in float32, batched over leading
        axes."""
        w = np.asarray(w, dtype=np.float64)[..., 0]
        return np.stack((np.clip(w, 0.0, 1.0), np.clip(-w, 0.0, 1.0)), axis=-1).astype(np.float32)

    def action(self, action: Any) -> np.ndarray:
        return self.excitations(action)


@lru_cache(maxsize=1)
def _design_lqr() -> Any:
    """The default :class:`~mt_gym.controllers.SwitchedLQR` (10 ms, nominal plant) and its
    observation scale: built once, the Riccati solve is the costly part."""
    from ..controllers import SwitchedLQR
    from ..task import observation_scale

    lqr = SwitchedLQR()
    return lqr, observation_scale(lqr.params)


class ResidualLQR(gym.Wrapper):
    r"""Residual action ``r ∈ [-1, 1]`` on the switched LQR: excitations

    .. math:: w = \mathrm{clip}(-K z(o) + r, -1, 1), \quad u_1 = \max(w, 0), \quad
              u_2 = \max(-w, 0),

    with ``-K z(o)`` the signed excitation of the default
    :class:`~mt_gym.controllers.SwitchedLQR` at the state read from the observation ``o`` the
    policy acts on (its first 6 entries times the nominal observation scale; a tracking env's
    reference entries are left to the policy). The wrapper keeps the last observation, so it
    sits directly over the env (or over reward wrappers, which pass observations through);
    :meth:`excitations` is the same map on arrays, used by
    :class:`mt_gym.rl.agent.TrainedAgent` and the native-vector-env path.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if env.unwrapped.control_dt != _design_lqr()[0].control_dt:
            raise ValueError(f"ResidualLQR: the LQR is designed for a control period of "
                             f"{_design_lqr()[0].control_dt} s, the env steps at "
                             f"{env.unwrapped.control_dt} s; leave env_kwargs.control_dt at "
                             f"its default")
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._obs: Any = None

    @staticmethod
    def excitations(action: Any, observation: Any) -> np.ndarray:
        """``(u1, u2)`` in float32 for residuals ``action`` (..., 1) and the observations
        (..., 6 or 8) they answer, batched over leading axes."""
        lqr, scale = _design_lqr()
        state = np.asarray(observation, dtype=np.float64)[..., :6] * scale
        r = np.clip(np.asarray(action, dtype=np.float64)[..., 0], -1.0, 1.0)
        w = np.clip(lqr.signed_excitation(state) + r, -1.0, 1.0)
        return SignedExcitation.excitations(w[..., None])

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise gym.error.ResetNeeded("ResidualLQR: call reset before step")
        obs, reward, terminated, truncated, info = self.env.step(
            self.excitations(action, self._obs))
        self._obs = obs
        return obs, reward, terminated, truncated, info


@dataclass(frozen=True)
class PrecisionShaping:
    r"""``-w_abs |x̃1|/e_s + b 1[|x̃1| < δ]`` (module docstring), validated once.

    Parameters
    ----------
    band : float
        ``δ`` [m], positive.
    band_bonus : float
        ``b`` [-] per step inside the band, non-negative.
    abs_weight : float
        ``w_abs`` [-], non-negative.

    Raises
    ------
    ValueError
        For a negative or non-finite value, naming the argument.
    """

    band: float = 1e-3
    band_bonus: float = 0.0
    abs_weight: float = 0.0

    def __post_init__(self) -> None:
        for name, positive in (("band", True), ("band_bonus", False), ("abs_weight", False)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0 or (positive and value == 0):
                kind = "positive" if positive else "non-negative"
                raise ValueError(f"PrecisionReward.{name} must be {kind} and finite, got {value!r}")

    def __call__(self, error: Any, terminated: Any, error_scale: float) -> Any:
        """The added reward for errors ``x̃1`` [m] after a step; floats or arrays, so that the
        single-env wrapper and the native-vector-env path (:mod:`mt_gym.rl.vec_wrappers`)
        share it."""
        error = abs(error)
        inside = (error < self.band) & ~np.asarray(terminated, dtype=bool)
        return -self.abs_weight * error / error_scale + self.band_bonus * inside


class PrecisionReward(gym.Wrapper):
    """Adds :class:`PrecisionShaping` to the reward of an ``AgonistAntagonist-v0`` env (or a
    wrapper of one), whose ``info["state"]`` it reads; arguments as :class:`PrecisionShaping`."""

    def __init__(self, env: gym.Env, band: float = 1e-3, band_bonus: float = 0.0,
                 abs_weight: float = 0.0) -> None:
        super().__init__(env)
        self.shaping = PrecisionShaping(band, band_bonus, abs_weight)
        self._error_scale = float(env.unwrapped.obs_scale[0])

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        shaping = float(self.shaping(float(info["state"][0]), terminated, self._error_scale))
        info["reward_shaping"] = shaping
        return obs, float(reward) + shaping, terminated, truncated, info


#: Wrappers a hyperparameter file may name in ``env_wrapper`` (zoo-style dotted names).
WRAPPERS: dict[str, type[gym.Wrapper]] = {
    "mt_gym.rl.wrappers.PrecisionReward": PrecisionReward,
    "mt_gym.rl.wrappers.ResidualLQR": ResidualLQR,
    "mt_gym.rl.wrappers.SignedExcitation": SignedExcitation,
    "mt_gym.rl.wrappers.SymmetricExcitation": SymmetricExcitation,
}
#: The action wrappers among :data:`WRAPPERS`: policy action -> excitations.
ACTION_WRAPPERS = {"mt_gym.rl.wrappers.ResidualLQR": ResidualLQR,
                   "mt_gym.rl.wrappers.SignedExcitation": SignedExcitation,
                   "mt_gym.rl.wrappers.SymmetricExcitation": SymmetricExcitation}


def action_map(wrapper_names: list[str] | tuple[str, ...]
               ) -> Callable[[Any, Any], np.ndarray]:
    """The map ``(actions, observations) -> excitations`` that the ``env_wrapper`` entries
    ``wrapper_names`` apply (at most one action wrapper; none: the actions are the
    excitations, clipped to ``[0, 1]`` as the env's action space). Only
    :class:`ResidualLQR` reads the observations (the env's, before normalisation).

    Raises
    ------
    ValueError
        If more than one action wrapper is listed.
    """
    found = [ACTION_WRAPPERS[n] for n in wrapper_names if n in ACTION_WRAPPERS]
    if len(found) > 1:
        raise ValueError(f"env_wrapper lists {len(found)} action wrappers; at most one of "
                         f"{sorted(ACTION_WRAPPERS)} may be used")
    if found and found[0] is ResidualLQR:
        return ResidualLQR.excitations
    if found:
        excitations = found[0].excitations
        return lambda a, obs: excitations(a)
    return lambda a, obs: np.clip(np.asarray(a, dtype=np.float32), 0.0, 1.0)
