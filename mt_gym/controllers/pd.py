r"""The paper's switched tanh-PD law, eqs. (15)-(17), with gains of mt_gym's design (the paper's
gain table is missing from its text)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import portable
from ..checks import require_positive_fields
from ..plant import PlantParams
from .base import StateFeedback

__all__ = ["SwitchedTanhPD", "CoarseControlPeriodWarning", "PRESETS"]

#: Named ``(kp [1/m], kv [s/m])`` of the switched tanh-PD (``μ1 = μ2 = 1``); see
#: :class:`SwitchedTanhPD`. ``tests/test_analysis.py`` re-derives each from its analysis.
PRESETS: dict[str, tuple[float, float]] = {
    "design": (0.002844, 0.2377),
    "p26": (0.001971, 0.2300),
}


class CoarseControlPeriodWarning(UserWarning):
    """A controller runs at a longer control period than the one its stability needs."""


@dataclass(frozen=True)
class SwitchedTanhPD(StateFeedback):
    r"""Switched saturated PD on the neural excitations, eqs. (15)-(17).

    .. math::

        PD = k_p \tilde x_1 - k_v x_2, \qquad
        (u_1, u_2) = \begin{cases} (\tanh(\mu_1 PD),\ 0) & PD \ge 0 \\
                                   (0,\ -\tanh(\mu_2 PD)) & PD < 0 \end{cases}

    so that ``u1, u2`` lie in [0, 1] by construction.

    The paper's gain table is missing from the seed text and only ``μ kp``, ``μ kv`` enter the
    linearisation (22), so ``μ1 = μ2 = 1``. Two gain sets are shipped in :data:`PRESETS`
    (:meth:`from_preset`):

    * ``"design"`` (the default): what :func:`mt_gym.analysis.design_gains` returns
      (``tests/test_analysis.py`` re-runs it), the paper's procedure of Hurwitz ``A1``, ``A2``
      with a large worst-case decay rate ``α``, then a verified common quadratic Lyapunov
      function. ``α`` has a true maximum, 0.160248 1/s at ``μkp = 2.3431e-6`` 1/m,
      ``μkv = 0.2190661`` s/m, where the three slow poles form one triple root
      (:func:`mt_gym.analysis.maximise_decay_rate`); above that ``μkp`` the ridge is so flat
      (0.16023 1/s at ``μkp = 8.5e-6``) that the maximum buys almost no decay for a position
      loop with no stiffness, and below it ``α`` collapses to 0 as ``μkp → 0``. So the design
      takes the largest ``μkp`` whose best ``α`` is within 5 % of the best rate its ``kp``
      grid finds (0.160236 1/s), rounded to four digits: ``α = 0.1521 1/s``, 5.08 % below the
      maximum, and the loop of eq. (18) settles to 1 mm from ``x̃1(0) = 0.05 m`` in 25.12 s.
    * ``"p26"``: the gains that the paper's own Lyapunov matrix ``P`` of eq. (26) comes closest
      to certifying (:func:`mt_gym.analysis.paper_p.paper_p_gains`, the centre of the narrow
      band it points to, rounded to four digits): probably near the lost gains.

    ``mt-gym reproduce`` prints the eigenvalues and margins of both.

    The gains are mt_gym's, not the paper's (its table is lost), and so is the period: the
    controller is designed in continuous time, and sampled with a zero-order hold at the
    default gains it is stable up to a control period of 1.458 ms; :attr:`control_dt`
    declares 1 ms. ``mt-gym reproduce`` computes each of these figures.

    Parameters
    ----------
    kp : float
        Proportional gain [1/m].
    kv : float
        Derivative gain [s/m].
    mu1, mu2 : float
        ``tanh`` slopes of actuators 1 and 2 [-].
    control_dt : float
        Control period [s] at which the sampled controller is stable.
    params : PlantParams
        Plant whose observation scaling :meth:`predict` inverts.

    Examples
    --------
    >>> pd = SwitchedTanhPD()
    >>> pd.excitation([0.05, 0, 0, 0, 0, 0]).round(6).tolist()
    [0.000142, 0.0]
    """

    kp: float = PRESETS["design"][0]
    kv: float = PRESETS["design"][1]
    mu1: float = 1.0
    mu2: float = 1.0
    control_dt: float = 1e-3
    params: PlantParams = field(default_factory=PlantParams)

    def __post_init__(self) -> None:
        require_positive_fields(self)

    @classmethod
    def from_preset(cls, name: str, **kwargs: object) -> SwitchedTanhPD:
        """The controller with the gains of :data:`PRESETS` ``[name]``; other fields from
        ``kwargs``.

        Examples
        --------
        >>> SwitchedTanhPD.from_preset("p26").kv
        0.23
        >>> SwitchedTanhPD.from_preset("best")
        Traceback (most recent call last):
        ...
        ValueError: unknown SwitchedTanhPD preset 'best'; choose one of ['design', 'p26']
        """
        if name not in PRESETS:
            raise ValueError(f"unknown SwitchedTanhPD preset {name!r}; choose one of "
                             f"{sorted(PRESETS)}")
        kp, kv = PRESETS[name]
        return cls(kp=kp, kv=kv, **kwargs)  # type: ignore[arg-type]

    def excitation(self, state: ArrayLike) -> NDArray[np.float64]:
        """Continuous-time feedback ``u(x)`` on the physical state, batched: (..., 6) -> (..., 2)."""
        x = np.asarray(state, dtype=np.float64)
        pd = self.kp * x[..., 0] - self.kv * x[..., 1]
        u1 = np.where(pd >= 0.0, portable.tanh(self.mu1 * pd), 0.0)
        u2 = np.where(pd >= 0.0, 0.0, -portable.tanh(self.mu2 * pd))
        return np.stack((u1, u2), axis=-1)

    def region(self, state: ArrayLike) -> NDArray[np.int_]:
        """Switching region of eq. (18): 1 where ``PD >= 0``, else 2."""
        x = np.asarray(state, dtype=np.float64)
        return np.where(self.kp * x[..., 0] - self.kv * x[..., 1] >= 0.0, 1, 2)

    def check_control_period(self, control_dt: float) -> None:
        """Warn with :class:`CoarseControlPeriodWarning` if ``control_dt`` exceeds
        :attr:`control_dt` by more than round-off."""
        if control_dt > self.control_dt * (1.0 + 1e-9):
            warnings.warn(
                f"SwitchedTanhPD needs a control period of at most {self.control_dt} s to stay "
                f"stable when sampled; the env steps at {control_dt} s and the closed loop may "
                "diverge (create the env with control_dt=policy.control_dt)",
                CoarseControlPeriodWarning,
                stacklevel=2,
            )
