"""The one policy interface: stable-baselines3's ``predict``."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy"]


@runtime_checkable
class Policy(Protocol):
    """Anything that maps observations to actions as ``BasePolicy.predict`` does in SB3.

    Analytic controllers and trained agents both satisfy it, so one evaluation function scores
    them alike.
    """

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions for a batch of observations (or one), and the recurrent state (``None``)."""
        ...


def batched(observation: Any) -> tuple[np.ndarray, bool]:
    """``observation`` as a 2-D float64 batch, and whether it was a single observation."""
    obs = np.asarray(observation, dtype=np.float64)
    single = obs.ndim == 1
    return (obs[None] if single else obs), single
