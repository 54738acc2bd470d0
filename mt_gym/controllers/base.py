"""The one policy interface of the controllers (:class:`Policy`), SB3's ``predict`` derived
from it once, and the state feedbacks built on it (:class:`StateFeedback`, :class:`LQRBased`).

A controller says two things: what it does with a batch of observations (:meth:`Policy.act`)
and how it starts new episodes (:meth:`Policy.reset`). :meth:`Policy.predict` is the only
place that turns SB3's call (one observation or a batch, ``episode_start`` flags) into those
two, so every controller reads observations, batches and episode starts alike.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..plant import PlantParams
from ..task import from_observation, observation_scale

__all__ = ["Policy", "Predictor", "StateFeedback", "ControlPeriodMismatchWarning", "split_signed",
           "LQRBased", "warn_unless_period"]


@runtime_checkable
class Predictor(Protocol):
    """Anything that maps observations to actions as ``BasePolicy.predict`` does in SB3.

    Analytic controllers (:class:`Policy`) and trained agents both satisfy it, so one
    evaluation function scores them alike.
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


def split_signed(w: Any) -> NDArray[np.float64]:
    """``(u1, u2) = (clip(w, 0, 1), clip(-w, 0, 1))``: a signed excitation ``w`` (...,) split
    over the agonist and the antagonist, (..., 2).

    Every controller and action wrapper with a signed output goes through it, so that their
    excitations agree to the bit.

    >>> split_signed(np.array([0.25, -2.0])).tolist()
    [[0.25, 0.0], [0.0, 1.0]]
    """
    return np.stack((np.clip(w, 0.0, 1.0), np.clip(-w, 0.0, 1.0)), axis=-1)


class Policy:
    """Base of every controller: :meth:`act` and :meth:`reset`, and SB3's :meth:`predict`.

    A subclass defines :meth:`act` (excitations for a batch of env observations) and, if it
    remembers anything of an episode, :meth:`reset` and :attr:`episodes`.
    """

    #: dtype of the actions :meth:`predict` returns (float64 where replays must be exact).
    action_dtype: type = np.float32

    def act(self, observations: NDArray[np.float64]) -> NDArray[Any]:
        """Excitations (n, 2) for a batch of env observations (n, k)."""
        raise NotImplementedError

    def reset(self, n: int = 1, rows: NDArray[np.bool_] | None = None) -> None:
        """Start new episodes in a batch of ``n``: in every row, or only in the rows where
        ``rows`` is true (SB3's per-row ``episode_start``). Nothing to forget by default."""

    @property
    def episodes(self) -> int | None:
        """Rows of the batch whose episodes the policy remembers; ``None`` (the default) for
        a policy without per-row memory. :meth:`predict` starts new episodes in every row when
        a batch of another size comes."""
        return None

    def predict(
        self,
        observation: ArrayLike,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[Any], None]:
        """Actions for env observations (one or a batch), with SB3's ``predict`` signature."""
        obs, single = batched(observation)
        n = len(obs)
        if self.episodes not in (None, n):
            self.reset(n)
        if episode_start is not None and np.any(episode_start):
            # per row only where there is per-row memory: a policy without it starts over
            rows = (None if self.episodes is None
                    else np.broadcast_to(np.asarray(episode_start, bool), (n,)))
            self.reset(n, rows)
        u: NDArray[Any] = np.asarray(self.act(obs)).astype(self.action_dtype)
        return (u[0] if single else u), None


class StateFeedback(Policy):
    """A :class:`Policy` that acts on the physical state: :meth:`act` maps env observations
    back to physical states with the observation scale of :attr:`params` (eq. (14)'s units)
    and returns their :meth:`excitation`."""

    if TYPE_CHECKING:  # a field of some subclasses, a read-only property of others
        @property
        def params(self) -> PlantParams: ...

    def excitation(self, state: ArrayLike) -> NDArray[np.float64]:
        """Excitations ``(u1, u2)`` for physical states, batched: (..., 6) -> (..., 2)."""
        raise NotImplementedError

    def act(self, observations: NDArray[np.float64]) -> NDArray[Any]:
        """:meth:`excitation` of the physical states of env observations (n, 6)."""
        return self.excitation(from_observation(observations, observation_scale(self.params)))


class LQRBased(StateFeedback):
    """A :class:`StateFeedback` built on a :class:`~mt_gym.controllers.SwitchedLQR` (its
    ``lqr`` field): the design plant, control period and undelayed feedback are the LQR's."""

    lqr: Any

    @property
    def params(self) -> PlantParams:
        """Design plant (the LQR's): its observation scale maps observations back to states."""
        return self.lqr.params

    @property
    def control_dt(self) -> float:
        """Design control period [s] (the LQR's)."""
        return self.lqr.control_dt

    def excitation(self, state: ArrayLike) -> NDArray[np.float64]:
        """The LQR's excitation for physical states (..., 6)."""
        return self.lqr.excitation(state)

    def check_control_period(self, control_dt: float) -> None:
        """Warn as :class:`~mt_gym.controllers.SwitchedLQR` does at another period."""
        self.lqr.check_control_period(control_dt)


class ControlPeriodMismatchWarning(UserWarning):
    """A discrete-time controller runs at a control period other than its design period."""


def warn_unless_period(what: str, design_dt: float, control_dt: float, fix: str = "") -> None:
    """Warn with :class:`ControlPeriodMismatchWarning` (``"{what} but the env steps at
    {control_dt} s{fix}"``) unless ``control_dt`` is ``design_dt`` up to round-off."""
    if not math.isclose(control_dt, design_dt, rel_tol=1e-9):
        warnings.warn(f"{what} but the env steps at {control_dt} s{fix}",
                      ControlPeriodMismatchWarning, stacklevel=3)
