r"""The paper's switched tanh-PD, eqs. (15)-(17)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import require_positive_fields
from ..plant import PlantParams
from .base import StateFeedback

__all__ = ["SwitchedTanhPD", "CoarseControlPeriodWarning"]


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
    linearisation (22), so ``μ1 = μ2 = 1``. The default ``kp``, ``kv`` are what
    :func:`mt_gym.analysis.design_gains` returns (``tests/test_analysis.py`` re-runs it): the
    paper's procedure of Hurwitz ``A1``, ``A2`` with the largest worst-case decay rate ``α``,
    then a verified common quadratic Lyapunov function. Because ``α`` is nearly flat along its
    ridge and its supremum (about 0.160 1/s) is approached only as ``μkp → 0``, where ``kv``
    cancels the plant's negative damping and the position loop has no stiffness, the design
    takes the largest ``μkp`` whose best ``α`` is within 5 % of that supremum, rounded to four
    digits: ``α ≈ 0.152 1/s``, and the loop settles to 1 mm from ``x̃1(0) = 0.05 m`` in about
    26 s (``mt-gym reproduce`` prints the eigenvalues and margins).

    The controller is designed in continuous time; sampled with a zero-order hold it is stable
    only for short control periods (about 1 ms), which :attr:`control_dt` declares.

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

    kp: float = 0.002844
    kv: float = 0.2377
    mu1: float = 1.0
    mu2: float = 1.0
    control_dt: float = 1e-3
    params: PlantParams = field(default_factory=PlantParams)

    def __post_init__(self) -> None:
        require_positive_fields(self)

    def excitation(self, state: ArrayLike) -> NDArray[np.float64]:
        """Continuous-time feedback ``u(x)`` on the physical state, batched: (..., 6) -> (..., 2)."""
        x = np.asarray(state, dtype=np.float64)
        pd = self.kp * x[..., 0] - self.kv * x[..., 1]
        u1 = np.where(pd >= 0.0, np.tanh(self.mu1 * pd), 0.0)
        u2 = np.where(pd >= 0.0, 0.0, -np.tanh(self.mu2 * pd))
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
