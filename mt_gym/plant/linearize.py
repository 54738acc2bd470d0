r"""Jacobians of eq. (14) and the paper's linearised switched closed loop, eq. (22)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import activation_rates, mechanical_matrices
from .params import PlantParams

__all__ = ["jacobian", "pd_linearization"]


def jacobian(
    x: ArrayLike, u: ArrayLike, params: PlantParams
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Analytic Jacobians ``∂f/∂x`` (6x6) and ``∂f/∂u`` (6x2) of eq. (14) at one point.

    Examples
    --------
    >>> Jx, Ju = jacobian(np.zeros(6), np.zeros(2), PlantParams())
    >>> Ju[4:].round(4).tolist()
    [[66.6667, 0.0], [0.0, 66.6667]]
    """
    x = np.asarray(x, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    A, B = mechanical_matrices(params)
    c1, c2, c3 = activation_rates(params)
    Jx = np.zeros((6, 6))
    Jx[:4, :4] = A
    Jx[:4, 4:] = B
    Jx[4:, 4:] = np.diag(-c1 - c2 * u)
    Ju = np.zeros((6, 2))
    Ju[4:, :] = np.diag(c3 - c2 * x[4:])
    return Jx, Ju


def pd_linearization(
    params: PlantParams, *, kp: float, kv: float, mu1: float = 1.0, mu2: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""``A1``, ``A2`` of eq. (22): the switched tanh-PD closed loop linearised at the origin.

    In region 1 (``PD >= 0``) ``u1 = tanh(μ1 PD) ≈ μ1 (kp x̃1 - kv x2)`` and ``u2 = 0``; in region
    2 ``u2 = -tanh(μ2 PD) ≈ -μ2 (kp x̃1 - kv x2)`` and ``u1 = 0``. Hence

    .. math::

        A_1 = J_x + c_{31} e_5 \mu_1 (k_p, -k_v, 0, 0, 0, 0), \qquad
        A_2 = J_x - c_{32} e_6 \mu_2 (k_p, -k_v, 0, 0, 0, 0),

    with ``J_x`` the open-loop Jacobian at ``x = 0, u = 0``. Only the products ``μ kp`` and
    ``μ kv`` enter.

    Parameters
    ----------
    params : PlantParams
    kp : float
        Proportional gain [1/m].
    kv : float
        Derivative gain [s/m].
    mu1, mu2 : float
        Slopes of the two ``tanh`` saturations [-].

    Returns
    -------
    A1, A2 : ndarray, shape (6, 6)

    Examples
    --------
    >>> A1, A2 = pd_linearization(PlantParams(), kp=0.0045, kv=0.25)
    >>> A1[4, :2].round(4).tolist(), A2[5, :2].round(4).tolist()
    ([0.3, -16.6667], [-0.3, 16.6667])
    """
    Jx, _ = jacobian(np.zeros(6), np.zeros(2), params)
    c3 = activation_rates(params)[2]
    pd_row = np.array([kp, -kv, 0.0, 0.0, 0.0, 0.0])
    A1 = Jx.copy()
    A1[4] += c3[0] * mu1 * pd_row
    A2 = Jx.copy()
    A2[5] -= c3[1] * mu2 * pd_row
    return A1, A2
