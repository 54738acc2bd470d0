r"""The tracking LQR with integral action, and a predictor for trackers under observation delay.

**Integral action.** The difference model of :mod:`mt_gym.controllers.lqr` is augmented with
the integral of the error, ``q_{k+1} = q_k + h x̃1_k``,

.. math::

    \begin{bmatrix} z \\ q \end{bmatrix}_{k+1} =
    \begin{bmatrix} A_d & 0 \\ h e_1^\top & 1 \end{bmatrix}
    \begin{bmatrix} z \\ q \end{bmatrix}_k + \begin{bmatrix} B_d \\ 0 \end{bmatrix} w_k,

and the LQR of that model (the switched LQR's weights, plus ``q_i (q / (e_s · 1 s))²`` on the
integral) gives ``K = (K_z, k_q)``. With the ramp feed-forward of
:class:`~mt_gym.controllers.TrackingLQR` (``Π``, ``Γ`` of the regulator equations for the
design model),

.. math:: w = -K_z z - k_q q + (\Gamma + K_z \Pi) v.

On the design model the integral stays at zero; on another plant (a weakened muscle, a heavier
mass) it removes the error the feed-forward leaves at low frequencies, which is what tracking
under mismatch asks of an analytic controller given the same observation as a learned one.
**Anti-windup** by conditional integration: a row whose excitation is saturated (``|w| > 1``)
does not integrate where the integration would drive it deeper into saturation.

**Prediction.** :class:`PredictedObservation` puts any controller of tracking observations
behind the Smith predictor of :class:`~mt_gym.controllers.DelayCompensatedLQR`: it replays its
own last excitations through the exact step (eq. 14) from the delayed state, and moves the
reference forward by the design model of the trackers (a ramp at the observed rate), so the
tracker acts on the observation it would have had without the delay.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import portable
from ..checks import require_non_negative_int, require_positive
from ..plant import exact_step
from ..task import VELOCITY_SCALE, from_observation, observation_scale
from .base import LQRBased, Policy, split_signed
from .lqr import SwitchedLQR, difference_coordinates, difference_model
from .tracking import exosystem, observed_reference, regulator_gains

__all__ = ["IntegralTrackingLQR", "PredictedObservation", "integral_gain"]


def integral_gain(lqr: SwitchedLQR, integral: float) -> NDArray[np.float64]:
    """``K = (K_z, k_q)`` (1, 5) of the integral-augmented difference model (module docstring)
    for the weights of ``lqr`` and the integral weight ``q_i = integral``.

    Raises
    ------
    ValueError
        If the Riccati solution does not stabilise the augmented model.
    """
    h = lqr.control_dt
    Ad, Bd = difference_model(lqr.params, h)
    Q, R = lqr.weights.matrices(lqr.params)
    A = np.zeros((5, 5))
    A[:4, :4], A[4, 0], A[4, 4] = Ad, h, 1.0
    B = np.vstack((Bd, np.zeros((1, 1))))
    e_s = observation_scale(lqr.params)[0]
    Qa = np.zeros((5, 5))
    Qa[:4, :4], Qa[4, 4] = Q, integral / e_s**2
    P = portable.dare(A, B, Qa, R)
    BP = portable.matmul(B.T, P)
    K = portable.solve(R + portable.matmul(BP, B), portable.matmul(BP, A))
    # The error states keep the switched LQR's own gain (tuned to converge from far starts, where
    # the augmented design's stiffer one saturates and diverges); the integral takes the
    # augmented design's gain, and the pair must still be stable on the model.
    K = np.hstack((lqr.gain, K[:, 4:]))
    if np.abs(np.linalg.eigvals(A - B @ K)).max() >= 1.0:
        raise ValueError(f"integral: the integral LQR for integral={integral} does not "
                         "stabilise the model; choose a smaller weight")
    return K


@dataclass
class IntegralTrackingLQR(LQRBased):
    r"""The tracking LQR with integral action and anti-windup (module docstring).

    A :class:`~mt_gym.controllers.Policy` that remembers each row's error integral; SB3's
    per-row ``episode_start`` clears those rows. On a 6-entry observation (no reference) it is
    the switched LQR with integral action.

    Parameters
    ----------
    integral : float
        ``q_i``, the weight on the normalised error integral ``q / (e_s · 1 s)``, positive. The
        defaults of both settings were chosen on the selection cases
        (``baselines/tune_integral.py``, ``results/lqr/tune_integral.md``).
    band : float
        ``|x̃1|`` [m] beyond which the error is not integrated (integral separation: the
        transient from a far start is the proportional part's, and would wind the integral
        up), positive.
    lqr : SwitchedLQR
        The weights, plant and control period of the design.

    Attributes
    ----------
    gain : ndarray, shape (1, 5)
        ``(K_z, k_q)``.
    feedforward : ndarray, shape (2,)
        ``Γ + K_z Π``, ``w`` per unit of ``(r [m], ṙ [m/s])``.

    Examples
    --------
    >>> ctrl = IntegralTrackingLQR()
    >>> off = np.array([0.01, 0, 0, 0, 0, 0])
    >>> u0, _ = ctrl.predict(off, episode_start=np.array([True]))
    >>> u1, _ = ctrl.predict(off)   # the same error a period later: the integral adds to it
    >>> bool(u1[0] > u0[0] > 0)
    True
    """

    integral: float = 10.0
    band: float = 0.002
    lqr: SwitchedLQR = field(default_factory=SwitchedLQR)
    gain: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    feedforward: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _q: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), init=False,
                                    repr=False, compare=False)

    def __post_init__(self) -> None:
        self.integral = require_positive("IntegralTrackingLQR.integral", self.integral)
        self.band = require_positive("IntegralTrackingLQR.band", self.band)
        if not isinstance(self.lqr, SwitchedLQR):
            raise ValueError(f"IntegralTrackingLQR.lqr must be a SwitchedLQR, got {self.lqr!r}")
        self.gain = integral_gain(self.lqr, self.integral)
        Ad, Bd = difference_model(self.lqr.params, self.lqr.control_dt)
        Pi, Gamma = regulator_gains(Ad, Bd, exosystem(0.0, self.lqr.control_dt))
        self.feedforward = (Gamma + portable.matmul(self.gain[:, :4], Pi))[0]

    def reset(self, n: int = 1, rows: NDArray[np.bool_] | None = None) -> None:
        """Zero the error integral of ``n`` episodes, or of the true ``rows`` only."""
        if rows is None or len(self._q) != n:
            self._q = np.zeros(n)
        else:
            self._q[rows] = 0.0

    @property
    def episodes(self) -> int:
        """Rows of integrals held (0 before the first call)."""
        return len(self._q)

    def signed_excitation(self, state: NDArray[np.float64], reference: NDArray[np.float64]
                          ) -> NDArray[np.float64]:
        """``w`` for physical states (n, 6) and references ``(r, ṙ)`` (n, 2); integrates each
        row's error, except where that would deepen a saturation."""
        z = difference_coordinates(state)
        w = (-portable.dot(z, self.gain[0, :4]) - self.gain[0, 4] * self._q
             + portable.dot(reference, self.feedforward))
        step = self.lqr.control_dt * z[:, 0]
        deeper = (np.abs(w) > 1.0) & (np.sign(w) == np.sign(-self.gain[0, 4] * step))
        far = np.abs(z[:, 0]) > self.band
        self._q = np.where(deeper | far, self._q, self._q + step)
        return w

    def act(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """Excitations for env observations: with the reference's entries (8), its ramp
        feed-forward; with 6, none."""
        scale = observation_scale(self.lqr.params)
        x = from_observation(observations[:, :6], scale)
        v = (observed_reference(observations, scale) if observations.shape[1] >= 8
             else np.zeros((len(x), 2)))
        return split_signed(self.signed_excitation(x, v))


@dataclass
class PredictedObservation(LQRBased):
    """``controller`` on the observation predicted over ``delay`` periods (module docstring).

    A :class:`~mt_gym.controllers.Policy` that remembers each row's last ``delay``
    excitations besides whatever ``controller`` remembers; SB3's per-row ``episode_start``
    clears both. The reference entries (if any) are moved forward as a ramp at the observed
    rate, the trackers' design model.

    Parameters
    ----------
    controller : Policy
        A controller of env observations (6 or 8 entries) with an ``lqr`` (its design plant
        and control period), e.g. :class:`IntegralTrackingLQR` or
        :class:`~mt_gym.controllers.TrackingLQR`.
    delay : int
        ``d``, the observation delay in control periods, non-negative.
    """

    controller: Any = field(default_factory=IntegralTrackingLQR)
    delay: int = 1
    _history: list[list[NDArray[np.float64]]] = field(default_factory=list, init=False,
                                                       repr=False, compare=False)

    def __post_init__(self) -> None:
        self.delay = require_non_negative_int("PredictedObservation.delay", self.delay)
        if not isinstance(self.controller, Policy) or not hasattr(self.controller, "lqr"):
            raise ValueError("PredictedObservation.controller must be a controller with an lqr "
                             f"(e.g. IntegralTrackingLQR()), got {self.controller!r}")
        self._step = exact_step(self.lqr.params, self.lqr.control_dt)
        self._scale = observation_scale(self.lqr.params)

    @property
    def lqr(self) -> SwitchedLQR:
        """The controller's LQR: the design plant and period of the prediction."""
        return self.controller.lqr

    def reset(self, n: int = 1, rows: NDArray[np.bool_] | None = None) -> None:
        """Forget the past excitations of ``n`` episodes, or of the true ``rows`` only, and
        start the controller's episodes alike."""
        if rows is None or len(self._history) != n:
            self._history = [[] for _ in range(n)]
        else:
            for i in np.flatnonzero(rows):
                self._history[i] = []
        self.controller.reset(n, rows)

    @property
    def episodes(self) -> int:
        """Rows of history held (0 before the first call)."""
        return len(self._history)

    def predicted(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """The observations (n, 6 or 8) predicted ``len(history)`` periods ahead."""
        x = from_observation(observations[:, :6], self._scale)
        out = observations.copy()
        h = self.lqr.control_dt
        for i, past in enumerate(self._history):
            xi = x[i]
            for u in past:
                xi = self._step(xi, u)
            if observations.shape[1] >= 8:
                # the target moves on while the plant is replayed: x̃1 gains its increment
                rate = observations[i, 7] * VELOCITY_SCALE
                ahead = len(past) * h * rate
                xi = xi.copy()
                xi[0] += ahead
                out[i, 6] = observations[i, 6] + ahead / self._scale[0]
            out[i, :6] = xi / self._scale
        return out

    def act(self, observations: NDArray[np.float64]) -> NDArray[np.float32]:
        """The controller's excitations on the predicted observations; each row's excitation
        joins its history."""
        if len(self._history) != len(observations):
            raise ValueError(f"the controller holds {len(self._history)} episodes but got "
                             f"{len(observations)} observations; pass episode_start on the "
                             "first step")
        u = np.asarray(self.controller.act(self.predicted(observations)), dtype=np.float32)
        if self.delay:
            for i, past in enumerate(self._history):
                past.append(u[i].astype(np.float64))  # what the env applies (float32, in [0, 1])
                del past[:-self.delay]
        return u
