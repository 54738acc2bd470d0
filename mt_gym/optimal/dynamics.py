r"""The exact zero-order-hold step of eq. (14), :class:`mt_gym.plant.ExactStep`, in CasADi.

The closed form and its precomputed eigen-decomposition are taken from the numpy
:class:`~mt_gym.plant.ExactStep`, not re-derived, so the two cannot drift apart
(``tests/test_optimal.py`` checks them against each other to 1e-9). With ``μ = c1 + c2 u``,
``a∞ = c3 u / μ`` per muscle and ``A = V Λ V^{-1}``, ``β = V^{-1} B``:

.. math::

    a(h) &= a_\infty + (a_0 - a_\infty)\, e^{-\mu h}, \\
    \xi_i(h) &= e^{\lambda_i h} \xi_i(0)
        + \sum_j \beta_{ij} \Big[ a_{\infty j}\, h\, \mathrm{exprel}(\lambda_i h)
        + (a_{0j} - a_{\infty j})\, h\, e^{\max(\lambda_i, -\mu_j) h}\,
          \mathrm{exprel}(-|\lambda_i + \mu_j| h) \Big].
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.special import exprel

from ..plant import PlantParams, exact_step

__all__ = ["casadi_step"]

#: Below this ``|z|`` the series ``1 + z/2 + z²/6`` replaces ``expm1(z)/z`` (error < z³/24).
_EXPREL_SERIES = 1e-6


def _exprel(z: ca.SX) -> ca.SX:
    """``(e^z - 1)/z`` with its removable singularity handled, derivatives included: the
    division sees a safe argument so that neither branch of ``if_else`` produces NaN."""
    small = ca.fabs(z) < _EXPREL_SERIES
    z_safe = ca.if_else(small, 1.0, z)
    return ca.if_else(small, 1.0 + z / 2.0 + z * z / 6.0, ca.expm1(z_safe) / z_safe)


def casadi_step(params: PlantParams, dt: float) -> ca.Function:
    """``x_next = F(x, u)``: one exact hold period ``dt`` [s] of eq. (14).

    Parameters
    ----------
    params : PlantParams
    dt : float
        Hold period [s].

    Returns
    -------
    casadi.Function
        ``F(x[6], u[2]) -> x_next[6]``, SX-based (cheap to evaluate and to differentiate);
        ``F.map(n)`` applies it column-wise.

    Examples
    --------
    >>> import numpy as np
    >>> F = casadi_step(PlantParams(), 0.01)
    >>> x = np.array([0.05, 0.1, 3.0, 1.0, 0.2, 0.1]); u = np.array([0.7, 0.1])
    >>> ref = exact_step(PlantParams(), 0.01)(x, u)
    >>> bool(np.allclose(np.array(F(x, u)).ravel(), ref, rtol=1e-12, atol=1e-12))
    True
    """
    st = exact_step(params, float(dt))
    h = st.dt
    lam, V, V_inv, beta = st.eigenvalues, st.eigenvectors, st.eigenvectors_inv, st.modal_input
    exp_lam = np.exp(lam * h)
    phi_lam = h * exprel(lam * h)
    c1, c2, c3 = st.activation_rates

    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 2)
    a0 = x[4:6]
    mu = [c1[j] + c2[j] * u[j] for j in range(2)]
    a_inf = [c3[j] * u[j] / mu[j] for j in range(2)]
    a_gap = [a0[j] - a_inf[j] for j in range(2)]
    a_new = [a_inf[j] + a_gap[j] * ca.exp(-mu[j] * h) for j in range(2)]

    xi0 = ca.mtimes(V_inv, x[0:4])
    modes = []
    for i in range(4):
        mode = exp_lam[i] * xi0[i]
        for j in range(2):
            psi = h * ca.exp(ca.fmax(lam[i], -mu[j]) * h) * _exprel(-ca.fabs(lam[i] + mu[j]) * h)
            mode += beta[i, j] * (a_inf[j] * phi_lam[i] + a_gap[j] * psi)
        modes.append(mode)
    y_new = ca.mtimes(V, ca.vertcat(*modes))
    return ca.Function(
        "exact_step", [x, u], [ca.vertcat(y_new, *a_new)], ["x", "u"], ["x_next"]
    )
