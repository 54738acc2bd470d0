"""The one policy interface, stable-baselines3's ``predict``, and the one ``predict`` of every
controller that acts on the physical state (:class:`StateFeedback`)."""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..plant import PlantParams
from ..task import from_observation, observation_scale

__all__ = ["Policy", "StateFeedback", "ControlPeriodMismatchWarning"]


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


class StateFeedback:
    """Base of the controllers that act on the physical state: one :meth:`predict` for all.

    :meth:`predict` maps env observations back to physical states with the observation scale
    of :attr:`params` (eq. (14)'s units), and returns :meth:`feedback` of that batch in
    :attr:`action_dtype`; ``episode_start`` true calls :meth:`reset`. A subclass defines
    :meth:`excitation` (a pure state feedback: the switched PD, the LQR) or overrides
    :meth:`feedback` (a controller with memory: the NMPC).
    """

    #: dtype of the actions :meth:`predict` returns (float64 where replays must be exact).
    action_dtype: type = np.float32

    if TYPE_CHECKING:  # a field of some subclasses, a read-only property of others
        @property
        def params(self) -> PlantParams: ...

    def excitation(self, state: ArrayLike) -> NDArray[np.float64]:
        """Excitations ``(u1, u2)`` for physical states, batched: (..., 6) -> (..., 2)."""
        raise NotImplementedError

    def feedback(self, states: NDArray[np.float64], single: bool) -> NDArray[np.floating[Any]]:
        """Excitations for a batch of physical states (shape (n, 6)); ``single`` says the batch
        is one observation of one episode."""
        return self.excitation(states)

    def reset(self) -> None:
        """Forget what the controller remembers of an episode (nothing by default)."""

    def start_episodes(self, episode_start: NDArray[np.bool_] | None, n: int) -> None:
        """SB3's ``episode_start`` (one flag per row of a batch of ``n``, or None): by default
        any true flag calls :meth:`reset`; a controller with per-row memory clears those rows."""
        if episode_start is not None and np.any(episode_start):
            self.reset()

    def act(self, observations: NDArray[np.float64], single: bool) -> NDArray[Any]:
        """Excitations for a batch of env observations (n, 6): :meth:`feedback` of the physical
        states; a controller that reads more of the observation (a reference) overrides it."""
        return self.feedback(from_observation(observations, observation_scale(self.params)),
                             single)

    def predict(
        self,
        observation: ArrayLike,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[Any], None]:
        """Actions for env observations (one or a batch), with SB3's ``predict`` signature."""
        obs, single = batched(observation)
        self.start_episodes(None if episode_start is None else np.asarray(episode_start, bool),
                            len(obs))
        u: NDArray[Any] = np.asarray(self.act(obs, single)).astype(self.action_dtype)
        return (u[0] if single else u), None


class LQRVariant(StateFeedback):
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
