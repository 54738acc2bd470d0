r"""Wrappers of the training pipeline only; the env itself and the benchmark never use them.

* :func:`rescale_action`: Gymnasium's ``RescaleAction`` to ``[-1, 1]²``, the range SB3's
  Gaussian (PPO) and squashed-Gaussian (SAC) policies are built for. The env's action space
  stays ``[0, 1]²``; :class:`mt_gym.rl.agent.TrainedAgent` maps the policy's actions back, so
  a shipped agent acts on the plain env.
* :class:`SignedExcitation`: an optional one-dimensional action ``w ∈ [-1, 1]``, the signed
  excitation of the switched controllers, ``u1 = max(w, 0)``, ``u2 = max(-w, 0)``: the centre
  of the action space is "both muscles off" (the rest equilibrium) instead of ``u1 = u2 = 0.5``,
  and the policy cannot co-activate (which costs effort and, in this model, buys nothing).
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
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import RescaleAction

__all__ = ["PrecisionReward", "PrecisionShaping", "SignedExcitation", "rescale_action"]


def rescale_action(env: gym.Env) -> RescaleAction:
    """``env`` with actions in ``[-1, 1]²`` mapped affinely onto its ``[0, 1]²``."""
    low = np.full(env.action_space.shape, -1.0, dtype=np.float32)
    return RescaleAction(env, low, -low)


class SignedExcitation(gym.ActionWrapper):
    """Action ``w ∈ [-1, 1]`` -> excitations ``(max(w, 0), max(-w, 0))``.

    Applied over :func:`rescale_action`, so it returns the ``[-1, 1]²`` action that wrapper maps
    onto ``[0, 1]²``; :meth:`excitations` is the composite map that
    :class:`mt_gym.rl.agent.TrainedAgent` applies to a trained policy's actions.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    @staticmethod
    def excitations(w: Any) -> np.ndarray:
        """``(u1, u2) = (clip(w, 0, 1), clip(-w, 0, 1))``, batched over leading axes."""
        w = np.asarray(w, dtype=np.float64)[..., 0]
        return np.stack((np.clip(w, 0.0, 1.0), np.clip(-w, 0.0, 1.0)), axis=-1)

    def action(self, action: Any) -> np.ndarray:
        return (2.0 * self.excitations(action) - 1.0).astype(np.float32)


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
    "mt_gym.rl.wrappers.SignedExcitation": SignedExcitation,
}
