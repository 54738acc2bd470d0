r"""A controller designed on the linear model, with the activation's bilinear term undone.

Zajac's activation dynamics (eq. 1, in the rates of eq. 14) are bilinear in the excitation and
the activation,

.. math:: \dot a_j = -(c_1 + c_2 u_j)\, a_j + c_3 u_j = -c_1 a_j + (c_3 - c_2 a_j)\, u_j,

while the linear designs (:mod:`mt_gym.controllers.lqr`, :mod:`mt_gym.controllers.tracking`)
take them at ``a = 0``, ``\dot a_j = -c_1 a_j + c_3 u_j``. Exciting muscle ``j`` with

.. math:: u_j = \mathrm{clip}\Big(\frac{c_3\, v_j}{c_3 - c_2 a_j},\ 0,\ 1\Big)

for the design's excitation ``v_j`` makes the activation's rate the linear model's at the
observed activation (``c_3 - c_2 a_j >= c_3 β > 0`` for ``a_j`` in [0, 1]). Over a hold period
the activation moves, so the compensation is exact to first order in ``h`` only; for the pair
``τact = τdact`` (``c2 = 0``) it changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..plant import PlantParams
from ..plant.dynamics import activation_rates
from ..task import from_observation, observation_scale
from .base import StateFeedback

__all__ = ["ActivationCompensated"]


@dataclass
class ActivationCompensated(StateFeedback):
    """``controller``'s excitations with the activation's bilinear term undone (module
    docstring), from the activations it observes.

    Parameters
    ----------
    controller : StateFeedback
        A controller designed on the linear model (:class:`~mt_gym.controllers.SwitchedLQR`, a
        tracker of :mod:`mt_gym.controllers.tracking`): its plant (``params``), control period
        and memory are this one's.

    Examples
    --------
    >>> from mt_gym.controllers import SwitchedLQR
    >>> ctrl = ActivationCompensated(SwitchedLQR())
    >>> obs = np.array([0.2, 0.0, 0.0, 0.0, 0.1, 0.0])   # 2.7 cm short, muscle 1 at 0.1
    >>> ctrl.predict(obs)[0], SwitchedLQR().predict(obs)[0]
    (array([0.12327576, 0.        ], dtype=float32), array([0.11464646, 0.        ], dtype=float32))
    """

    controller: StateFeedback

    def __post_init__(self) -> None:
        if not isinstance(self.controller, StateFeedback):
            raise ValueError("ActivationCompensated.controller must be a StateFeedback "
                             f"(an analytic controller of mt_gym.controllers), got "
                             f"{self.controller!r}")

    @property
    def params(self) -> PlantParams:
        """Design plant (the controller's): its activation rates and observation scale."""
        return self.controller.params

    @property
    def control_dt(self) -> float:
        """Design control period [s] (the controller's)."""
        return float(self.controller.control_dt)  # type: ignore[attr-defined]

    def check_control_period(self, control_dt: float) -> None:
        """As the controller does."""
        check = getattr(self.controller, "check_control_period", None)
        if check is not None:
            check(control_dt)

    def reset(self, n: int = 1, rows: NDArray[np.bool_] | None = None) -> None:
        """The controller's (its per-row memory, if any)."""
        self.controller.reset(n, rows)

    @property
    def episodes(self) -> int | None:
        """The controller's."""
        return self.controller.episodes

    def compensate(self, excitations: NDArray[Any], activations: NDArray[np.float64]
                   ) -> NDArray[np.float64]:
        """``clip(c3 v / (c3 - c2 a), 0, 1)`` per muscle, for design excitations ``v``
        (..., 2) at activations ``a`` (..., 2)."""
        _, c2, c3 = activation_rates(self.params)
        return np.clip(np.asarray(excitations, np.float64) * c3 / (c3 - c2 * activations),
                       0.0, 1.0)

    def act(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """The controller's excitations for env observations, compensated at their observed
        activations (entries 4 and 5)."""
        v = self.controller.act(observations)
        state = from_observation(observations[:, :6], observation_scale(self.params))
        return self.compensate(v, state[:, 4:6])
