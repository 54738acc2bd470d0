"""One rollout function for every policy: analytic controllers and trained agents alike."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from .controllers.base import Predictor
from .task import integral_squared_error, settling_time

__all__ = ["Trajectory", "rollout"]


@runtime_checkable
class _Plant(Protocol):
    """What :func:`rollout` reads of the env under the wrappers: an mt_gym env's period and
    the excitations it applied."""

    @property
    def control_dt(self) -> float: ...
    @property
    def last_action(self) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class Trajectory:
    """One episode in physical units.

    Attributes
    ----------
    times : ndarray, shape (n + 1,)
        Sample instants [s].
    states : ndarray, shape (n + 1, 6)
        Physical states ``info["state"]`` at those instants.
    actions : ndarray, shape (n, 2)
        Excitations applied (after the env's clipping) over each control period.
    rewards : ndarray, shape (n,)
    terminated, truncated : bool
    """

    times: NDArray[np.float64]
    states: NDArray[np.float64]
    actions: NDArray[np.float64]
    rewards: NDArray[np.float64]
    terminated: bool
    truncated: bool

    @property
    def control_dt(self) -> float:
        return float(self.times[1] - self.times[0])

    def settling_time(self, band: float = 1e-3) -> float:
        """First time [s] after which ``|x̃1| <= band`` for the rest of the episode (``inf`` if
        it ends outside the band)."""
        return settling_time(self.times, self.states[:, 0], band)

    def ise(self, until: float | None = None) -> float:
        """``∫ x̃1² dt`` [m² s], trapezoidal on the samples, up to ``until`` seconds."""
        return integral_squared_error(self.times, self.states[:, 0], until)


def rollout(
    env: gym.Env,
    policy: Predictor,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
) -> Trajectory:
    """Run ``policy.predict`` (deterministic) in ``env`` for one episode.

    A policy that declares the control period it needs (``check_control_period``) is told the
    env's, and warns if the env is coarser. The first ``predict`` call gets
    ``episode_start=[True]`` and the others ``[False]`` (SB3's convention), so that a stateful
    controller such as :class:`mt_gym.controllers.DelayCompensatedLQR` starts afresh.
    """
    base = env.unwrapped
    if not isinstance(base, _Plant):
        raise TypeError(f"rollout: expected an mt_gym env (possibly wrapped), got "
                        f"{type(base).__name__}")
    control_dt = float(base.control_dt)
    check = getattr(policy, "check_control_period", None)
    if check is not None:
        check(control_dt)
    obs, info = env.reset(seed=seed, options=options)
    states: list[NDArray[np.float64]] = [info["state"]]
    actions: list[NDArray[np.float64]] = []
    rewards: list[float] = []
    terminated = truncated = False
    while not (terminated or truncated) and (max_steps is None or len(actions) < max_steps):
        start = np.array([not actions])
        action, _ = policy.predict(obs, episode_start=start, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        states.append(info["state"])
        actions.append(base.last_action.copy())
        rewards.append(float(reward))
    n = len(actions)
    return Trajectory(
        times=control_dt * np.arange(n + 1, dtype=np.float64),
        states=np.array(states),
        actions=np.array(actions).reshape(n, 2),
        rewards=np.array(rewards, dtype=np.float64),
        terminated=bool(terminated),
        truncated=bool(truncated),
    )
