r"""A switched LQR behind a predictor over a known observation delay.

With ``observation_delay = d`` whole control periods the env observes, at step ``k``, the state
of step ``max(k - d, 0)`` (before the first ``d`` steps it repeats the start state). The
controller knows what it applied since, so it replays those excitations through the exact
zero-order-hold step of its design plant (:class:`mt_gym.plant.ExactStep`, eq. 14),

.. math:: \hat x_k = \Phi_h(\cdots\Phi_h(x_{k-d}, u_{k-d})\cdots, u_{k-1}),

and applies the undelayed feedback :meth:`SwitchedLQR.excitation` to ``x̂_k``. On the design
plant without noise ``x̂_k = x_k`` up to the float32 rounding of the observation, so the
delayed loop reproduces the undelayed one (``tests/test_predictor.py``); under plant mismatch the
prediction is the design model's. This is a Smith predictor with the plant's exact step as its
model.

The controller is stateful (its past actions); :func:`mt_gym.evaluation.rollout` marks the first
step of every episode with ``episode_start``, SB3's convention, which clears that history.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import require_non_negative_int
from ..plant import exact_step
from ..task import from_observation, observation_scale
from .base import LQRBased, batched
from .lqr import SwitchedLQR

__all__ = ["DelayCompensatedLQR"]


@dataclass
class DelayCompensatedLQR(LQRBased):
    """:class:`SwitchedLQR` on the state predicted over ``delay`` periods (module docstring).

    A :class:`~mt_gym.controllers.Policy` that remembers the actions of each episode of the
    batch; SB3's per-row ``episode_start`` clears the history of those rows only
    (:meth:`reset`).

    Parameters
    ----------
    delay : int
        ``d``, the observation delay in control periods (``observation_delay`` of the env),
        non-negative; 0 makes it the plain :class:`SwitchedLQR`.
    lqr : SwitchedLQR
        The feedback, and the design plant and control period of the predictor.

    Examples
    --------
    >>> ctrl = DelayCompensatedLQR(delay=1)
    >>> u0, _ = ctrl.predict(np.array([0.3, 0, 0, 0, 0, 0]), episode_start=np.array([True]))
    >>> u1, _ = ctrl.predict(np.array([0.3, 0, 0, 0, 0, 0]))   # still the start state, 1 step ago
    >>> bool(u0[0] > 0 and u1[0] != u0[0])
    True
    """

    delay: int = 1
    lqr: SwitchedLQR = field(default_factory=SwitchedLQR)
    _history: list[list[NDArray[np.float64]]] = field(default_factory=list, init=False,
                                                       repr=False, compare=False)

    def __post_init__(self) -> None:
        self.delay = require_non_negative_int("DelayCompensatedLQR.delay", self.delay)
        if not isinstance(self.lqr, SwitchedLQR):
            raise ValueError(f"DelayCompensatedLQR.lqr must be a SwitchedLQR, got {self.lqr!r}")
        self._step = exact_step(self.lqr.params, self.lqr.control_dt)
        self._scale = observation_scale(self.lqr.params)

    def reset(self, n: int = 1, rows: NDArray[np.bool_] | None = None) -> None:
        """Forget the past actions of ``n`` episodes, or of the true ``rows`` only."""
        if rows is None or len(self._history) != n:
            self._history = [[] for _ in range(n)]
        else:
            for i in np.flatnonzero(rows):
                self._history[i] = []

    @property
    def episodes(self) -> int:
        """Rows of history held (0 before the first call)."""
        return len(self._history)

    def _predicted(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``x̂_k`` from the observed physical states ``x_{k-d}`` (n, 6) and the history."""
        if len(self._history) != len(x):
            raise ValueError(f"the controller holds {len(self._history)} episodes but got "
                             f"{len(x)} observations; pass episode_start on the first step")
        if self.delay == 0:
            return x
        out = x.copy()
        for i, past in enumerate(self._history):
            for u in past:
                out[i] = self._step(out[i], u)
        return out

    def predicted_state(self, observation: ArrayLike) -> NDArray[np.float64]:
        """``x̂_k`` for a batch of observations (the first six entries), from the stored
        actions; does not store anything."""
        obs, _ = batched(observation)
        return self._predicted(from_observation(obs[:, :6], self._scale))

    def act(self, observations: NDArray[np.float64]) -> NDArray[np.float32]:
        """:meth:`excitation` of the predicted states; each row's action joins its history."""
        states = from_observation(observations, self._scale)
        u = self.excitation(self._predicted(states)).astype(np.float32)
        if self.delay:
            for i, past in enumerate(self._history):
                past.append(u[i].astype(np.float64))  # what the env applies (float32, in [0, 1])
                del past[:-self.delay]
        return u
