r"""A switched LQR with reference feed-forward, for the tracking variant.

With a moving target ``xd(t) = xd + r(t)`` the error ``x̃1 = xd(t) - x1`` of the difference
model of :mod:`mt_gym.controllers.lqr` gains the reference's increment over each period
(:mod:`mt_gym.variants.reference`), exactly:

.. math:: z_{k+1} = A_d z_k + B_d w_k + e_1 (r_{k+1} - r_k).

The reference is modelled as the state ``v = (r, ṙ)`` of an exosystem ``v_{k+1} = S v_k``: a
sinusoid of a design frequency ``ω`` (``S`` the exact rotation over ``h``), or for ``ω = 0`` a
constant-rate ramp (``S = [[1, h], [0, 1]]``). The tracking env observes ``v`` itself (entries
6 and 7: ``r/e_s`` and ``ṙ``). :class:`AccelerationTrackingLQR` models it as a parabola,
``v = (r, ṙ, r̈)`` of constant ``r̈`` (``S = [[1, h, h²/2], [0, 1, h], [0, 0, 1]]``), with ``r̈``
estimated from the observed rate's last increment; :class:`JerkTrackingLQR` as a cubic,
``v = (r, ṙ, r̈, r⃛)``, with ``r̈`` and ``r⃛`` from its last two increments. The regulator
equations (Francis; discrete time)

.. math:: \Pi S = A_d \Pi + B_d \Gamma + e_1 c (S - I), \qquad e_1^\top \Pi = 0,
          \qquad c = (1, 0, \dots),

give the steady motion ``z = Π v``, ``w = Γ v`` along which the error stays exactly zero, and
the controller is the LQR around it,

.. math:: w = \Gamma v - K (z - \Pi v) = -K z + (\Gamma + K \Pi) v,

split into ``u1 = clip(w, 0, 1)``, ``u2 = clip(-w, 0, 1)`` as :class:`SwitchedLQR` does. On the
linear model a reference of the design kind is tracked with an error that decays with the LQR's
closed-loop eigenvalues; any other one with the error of the closed loop's response to the
part of ``Δr`` the exosystem does not predict (``tests/test_tracking.py`` checks both against the
env). On a 6-entry observation (no reference) it is :class:`SwitchedLQR`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import portable
from ..checks import require_non_negative
from ..task import VELOCITY_SCALE, from_observation, observation_scale
from .base import LQRBased, split_signed
from .lqr import SwitchedLQR, difference_model

__all__ = ["AccelerationTrackingLQR", "JerkTrackingLQR", "TrackingLQR", "exosystem",
           "observed_reference", "parabola_exosystem", "polynomial_exosystem", "regulator_gains"]


def exosystem(frequency: float, control_dt: float) -> NDArray[np.float64]:
    r"""``S`` with ``(r, ṙ)_{k+1} = S (r, ṙ)_k`` for ``r = A sin(ω t + φ)``, ``ω = 2π f``:

    .. math:: S = \begin{bmatrix} \cos ωh & \sin(ωh)/ω \\ -ω \sin ωh & \cos ωh \end{bmatrix},

    and its limit ``[[1, h], [0, 1]]`` (a ramp) for ``f = 0``."""
    w, h = 2.0 * math.pi * frequency, control_dt
    if w == 0.0:
        return np.array([[1.0, h], [0.0, 1.0]])
    c, s = float(portable.cos(w * h)), float(portable.sin(w * h))
    return np.array([[c, s / w], [-w * s, c]])


def polynomial_exosystem(control_dt: float, degree: int) -> NDArray[np.float64]:
    """``S`` with ``v_{k+1} = S v_k`` for ``v = (r, ṙ, …, r⁽ᵈ⁾)`` of a polynomial ``r`` of
    degree ``d``: ``S_ij = h^(j-i) / (j-i)!`` for ``j >= i`` (exact: the Taylor series ends at
    ``h^d``)."""
    h, m = control_dt, degree + 1
    powers = [1.0]
    for _ in range(m):  # products, not pow(): the C library's pow has CPU-dependent versions
        powers.append(powers[-1] * h)
    return np.array([[powers[j - i] / math.factorial(j - i) if j >= i else 0.0
                      for j in range(m)] for i in range(m)])


def parabola_exosystem(control_dt: float) -> NDArray[np.float64]:
    """``S`` with ``(r, ṙ, r̈)_{k+1} = S (r, ṙ, r̈)_k`` for a constant acceleration ``r̈``:
    :func:`polynomial_exosystem` of degree 2."""
    return polynomial_exosystem(control_dt, 2)


def regulator_gains(Ad: NDArray[np.float64], Bd: NDArray[np.float64],
                    S: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``Π`` (4, m) and ``Γ`` (1, m) solving the regulator equations of the module docstring
    for an exosystem ``S`` (m, m) whose first entry is ``r``.

    Raises
    ------
    ValueError
        If they have no unique solution (an exosystem mode at a transmission zero).
    """
    m = S.shape[0]
    rhs = np.zeros((4, m))
    rhs[0] = (S - np.eye(m))[0]
    # unknowns: Π rows 1..3 (its row 0 is zero: no error) and Γ, 4 m in all
    columns = []
    for j in range(4 * m):
        theta = np.zeros(4 * m)
        theta[j] = 1.0
        Pi = np.vstack((np.zeros((1, m)), theta[:3 * m].reshape(3, m)))
        Gamma = theta[3 * m:].reshape(1, m)
        columns.append((portable.matmul(Pi, S) - portable.matmul(Ad, Pi)
                        - portable.matmul(Bd, Gamma)).ravel())
    M = np.array(columns).T
    if np.linalg.cond(M) > 1e12:
        raise ValueError("the regulator equations have no unique solution for this exosystem")
    theta = portable.solve(M, rhs.ravel())
    Pi = np.vstack((np.zeros((1, m)), theta[:3 * m].reshape(3, m)))
    return Pi, theta[3 * m:].reshape(1, m)


def observed_reference(observations: NDArray[np.float64], scale: NDArray[np.float64]
                       ) -> NDArray[np.float64]:
    """``v = (r [m], ṙ [m/s])`` (..., 2) from the reference's entries 6 and 7 of tracking
    observations (..., 8), ``scale`` the observation scale of their task."""
    return np.stack((observations[..., 6] * scale[0], observations[..., 7] * VELOCITY_SCALE),
                    axis=-1)


class _ReferenceFeedforward(LQRBased):
    """What the trackers share: the design of :meth:`design_exosystem` (the regulator equations
    of the module docstring), and the LQR plus its feed-forward of the reference vector that
    :meth:`reference` reads from a tracking observation (8 entries); with 6, the LQR."""

    lqr: SwitchedLQR
    feedforward: NDArray[np.float64]

    def design_exosystem(self) -> NDArray[np.float64]:
        """``S`` of the reference model (m, m), ``r`` its first entry."""
        raise NotImplementedError

    def reference(self, observations: NDArray[np.float64], scale: NDArray[np.float64]
                  ) -> NDArray[np.float64]:
        """The reference vector ``v`` (n, m) of a batch of tracking observations (n, 8)."""
        raise NotImplementedError

    def regulator(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``Π`` (4, m), ``Γ`` (1, m) of the design (:func:`regulator_gains`)."""
        Ad, Bd = difference_model(self.lqr.params, self.lqr.control_dt)
        return regulator_gains(Ad, Bd, self.design_exosystem())

    def _designed_feedforward(self) -> NDArray[np.float64]:
        """``Γ + K Π`` (m,), read-only, for ``__post_init__``; checks ``lqr`` first."""
        if not isinstance(self.lqr, SwitchedLQR):
            raise ValueError(f"{type(self).__name__}.lqr must be a SwitchedLQR, got {self.lqr!r}")
        Pi, Gamma = self.regulator()
        ff = (Gamma + portable.matmul(self.lqr.gain, Pi))[0]
        ff.setflags(write=False)
        return ff

    def signed_excitation(self, state: ArrayLike, reference: ArrayLike) -> NDArray[np.float64]:
        """``w = -K z + (Γ + KΠ) v`` for physical states (..., 6) and reference vectors ``v``
        (..., m): ``(r [m], ṙ [m/s])``, then ``r̈ [m/s²]`` and ``r⃛ [m/s³]`` for the
        polynomial designs; remembers nothing."""
        return self.lqr.signed_excitation(state) + portable.dot(reference, self.feedforward)

    def act(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """Excitations for env observations: with the reference's entries (8), the LQR plus the
        feed-forward of :meth:`reference`; with 6, the plain LQR."""
        if observations.shape[1] < 8:
            return super().act(observations)
        scale = observation_scale(self.lqr.params)
        x = from_observation(observations[:, :6], scale)
        return split_signed(self.signed_excitation(x, self.reference(observations, scale)))


@dataclass(frozen=True)
class TrackingLQR(_ReferenceFeedforward):
    """:class:`SwitchedLQR` with the reference feed-forward of the module docstring.

    A :class:`~mt_gym.controllers.StateFeedback` whose :meth:`excitation` is the LQR's (no
    reference); :meth:`act` adds the feed-forward where the observation carries the reference
    (8 entries).

    Parameters
    ----------
    frequency : float
        Design frequency ``f`` [Hz] of the reference model, non-negative; 0 (the default)
        models the reference as a ramp at its observed rate, which needs no knowledge of the
        reference beyond ``(r, ṙ)``.
    lqr : SwitchedLQR
        The feedback, its plant and control period.

    Attributes
    ----------
    feedforward : ndarray, shape (2,)
        ``Γ + K Π``, ``w`` per unit of ``(r [m], ṙ [m/s])``.

    Examples
    --------
    >>> ctrl = TrackingLQR()
    >>> still = [0, 0, 0, 0, 0, 0]
    >>> float(ctrl.predict(np.array(still + [0.0, 0.0]))[0][0])   # on target, target at rest
    0.0
    >>> bool(ctrl.predict(np.array(still + [0.0, 0.05]))[0][0] > 0)   # target moving away
    True
    """

    frequency: float = 0.0
    lqr: SwitchedLQR = field(default_factory=SwitchedLQR)
    feedforward: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "frequency",
                           require_non_negative("TrackingLQR.frequency", self.frequency))
        object.__setattr__(self, "feedforward", self._designed_feedforward())

    def design_exosystem(self) -> NDArray[np.float64]:
        """:func:`exosystem` of :attr:`frequency` (a ramp for 0)."""
        return exosystem(self.frequency, self.lqr.control_dt)

    def reference(self, observations: NDArray[np.float64], scale: NDArray[np.float64]
                  ) -> NDArray[np.float64]:
        """``(r, ṙ)`` as observed (:func:`observed_reference`)."""
        return observed_reference(observations, scale)


@dataclass
class _RateMemory(_ReferenceFeedforward):
    """A tracker that remembers each row's last :attr:`RATES` observed rates ``ṙ`` (newest
    first; NaN where an episode has not had them yet): SB3's per-row ``episode_start`` clears
    those rows (:meth:`reset`)."""

    RATES: ClassVar[int] = 1
    lqr: SwitchedLQR = field(default_factory=SwitchedLQR)
    feedforward: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _rates: NDArray[np.float64] = field(default_factory=lambda: np.full((0, 1), np.nan),
                                        init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.feedforward = self._designed_feedforward()

    def reset(self, n: int = 1, rows: NDArray[np.bool_] | None = None) -> None:
        """Forget the last rates of ``n`` episodes, or of the true ``rows`` only."""
        if rows is None or len(self._rates) != n:
            self._rates = np.full((n, self.RATES), np.nan)
        else:
            self._rates[rows] = np.nan

    @property
    def episodes(self) -> int:
        """Rows of rates held (0 before the first call)."""
        return len(self._rates)

    def _remember(self, rate: NDArray[np.float64]) -> None:
        """Keep this call's observed rates, newest first."""
        self._rates = np.column_stack((rate, self._rates[:, :-1]))


@dataclass
class AccelerationTrackingLQR(_RateMemory):
    r""":class:`TrackingLQR`'s design on the parabola exosystem, ``v = (r, ṙ, r̈)``, with ``r̈``
    estimated from the observed rate's last increment,

    .. math:: \hat{\ddot r}_k = (\dot r_k - \dot r_{k-1}) / h,

    (0 on an episode's first step), so that it needs nothing a controller that remembers its
    last observation does not have. The feed-forward of ``(r, ṙ)`` is the ramp design's; the
    third entry feeds the acceleration forward, which is what the ramp design leaves as its
    tracking error (``tests/test_tracking.py``). Exact for a constant acceleration; for a
    smooth reference the estimate lags by half a period.

    A :class:`~mt_gym.controllers.StateFeedback` with memory of each row's last ``ṙ``: SB3's
    per-row ``episode_start`` clears those rows (:meth:`reset`). On a 6-entry
    observation (no reference) it is :class:`SwitchedLQR`.

    Parameters
    ----------
    lqr : SwitchedLQR
        The feedback, its plant and control period (``h``).

    Attributes
    ----------
    feedforward : ndarray, shape (3,)
        ``Γ + K Π``, ``w`` per unit of ``(r [m], ṙ [m/s], r̈ [m/s²])``.

    Examples
    --------
    >>> ctrl = AccelerationTrackingLQR()
    >>> still = [0, 0, 0, 0, 0, 0]
    >>> u0, _ = ctrl.predict(np.array(still + [0.0, 0.05]), episode_start=np.array([True]))
    >>> u1, _ = ctrl.predict(np.array(still + [0.0, 0.06]))   # the target speeds up
    >>> bool(u1[0] > u0[0] > 0)
    True
    """

    def design_exosystem(self) -> NDArray[np.float64]:
        """:func:`parabola_exosystem`."""
        return parabola_exosystem(self.lqr.control_dt)

    def reference(self, observations: NDArray[np.float64], scale: NDArray[np.float64]
                  ) -> NDArray[np.float64]:
        """``(r, ṙ)`` as observed and the estimated ``r̈`` (0 where a row has no last rate);
        remembers each row's ``ṙ`` for the next call."""
        v = observed_reference(observations, scale)
        with np.errstate(invalid="ignore"):
            acceleration = np.nan_to_num((v[:, 1] - self._rates[:, 0]) / self.lqr.control_dt,
                                         nan=0.0)
        self._remember(v[:, 1])
        return np.column_stack((v, acceleration))


@dataclass
class JerkTrackingLQR(_RateMemory):
    r""":class:`TrackingLQR`'s design on the cubic exosystem, ``v = (r, ṙ, r̈, r⃛)``
    (:func:`polynomial_exosystem` of degree 3), with ``r̈`` and ``r⃛`` estimated at the current
    step from the observed rate's last two increments:

    .. math:: a_k = (\dot r_k - \dot r_{k-1}) / h, \qquad
              \hat{\dddot r}_k = (a_k - a_{k-1}) / h, \qquad
              \hat{\ddot r}_k = a_k + \hat{\dddot r}_k \, h / 2

    (``a_k`` is the acceleration half a period back; the jerk carries it to the present). Where
    rates are missing the estimates are 0: both on an episode's first step, the jerk on its
    second (the acceleration then :class:`AccelerationTrackingLQR`'s). Exact for a cubic; it
    needs nothing that a controller remembering its last two observations does not have.

    Its parameter (``lqr``), its memory (each row's last two ``ṙ``, cleared by SB3's per-row
    ``episode_start``) and its plain-LQR behaviour on a 6-entry observation are those of
    :class:`AccelerationTrackingLQR`; its :attr:`feedforward` (4,) is ``w`` per unit of
    ``(r [m], ṙ [m/s], r̈ [m/s²], r⃛ [m/s³])``.
    """

    RATES: ClassVar[int] = 2

    def design_exosystem(self) -> NDArray[np.float64]:
        """:func:`polynomial_exosystem` of degree 3."""
        return polynomial_exosystem(self.lqr.control_dt, 3)

    def reference(self, observations: NDArray[np.float64], scale: NDArray[np.float64]
                  ) -> NDArray[np.float64]:
        """``(r, ṙ)`` as observed and the estimated ``r̈``, ``r⃛`` (the class docstring);
        remembers each row's ``ṙ`` for the next two calls."""
        v = observed_reference(observations, scale)
        h = self.lqr.control_dt
        with np.errstate(invalid="ignore"):
            now = (v[:, 1] - self._rates[:, 0]) / h
            before = (self._rates[:, 0] - self._rates[:, 1]) / h
            jerk = np.nan_to_num((now - before) / h, nan=0.0)
            acceleration = np.nan_to_num(now + jerk * (h / 2), nan=0.0)
        self._remember(v[:, 1])
        return np.column_stack((v, acceleration, jerk))
