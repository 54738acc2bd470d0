r"""The switched PD sampled with a zero-order hold: spectral radius versus control period.

Holding ``u`` over a period ``h`` and linearising at the origin, region ``i`` of eq. (22) becomes

.. math::

    x_{k+1} = (\Phi_h + s_i \Gamma_{h,i} K) x_k, \qquad
    \begin{bmatrix} \Phi_h & \Gamma_h \\ 0 & I \end{bmatrix}
    = \exp\!\Big(h \begin{bmatrix} J & J_u \\ 0 & 0 \end{bmatrix}\Big),

with ``K = μ_i (kp, -kv, 0, 0, 0, 0)``, ``s_1 = +1`` (``u1 = μ1 PD``), ``s_2 = -1``
(``u2 = -μ2 PD``) and ``J``, ``J_u`` the Jacobians of eq. (14) at the origin. The sampled loop is
stable in region ``i`` iff the spectral radius ``ρ`` of that matrix is below 1. For identical
actuators and ``μ1 = μ2`` both regions drive ``(x̃1, x2, F1 - F2, a1 - a2)`` identically, so
``max_i ρ_i < 1`` is also sufficient for the switched sampled loop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from ..checks import require_positive
from ..plant import PlantParams, jacobian
from .stability import GainsLike, PDGains

__all__ = ["discretized_closed_loop", "sampled_spectral_radius", "max_stable_period"]


def discretized_closed_loop(
    params: PlantParams, gains: GainsLike, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Zero-order-hold closed-loop matrices of regions 1 and 2 for control period ``dt`` [s].

    Examples
    --------
    >>> from mt_gym.analysis.stability import closed_loop_matrices
    >>> g = PDGains(kp=3e-3, kv=0.24)
    >>> Ad1, _ = discretized_closed_loop(PlantParams(), g, 1e-7)
    >>> A1, _ = closed_loop_matrices(PlantParams(), g)
    >>> bool(np.allclose((Ad1 - np.eye(6)) / 1e-7, A1, rtol=1e-3, atol=1e-2))
    True
    """
    require_positive("dt", dt)
    g = PDGains.of(gains)
    Jx, Ju = jacobian(np.zeros(6), np.zeros(2), params)
    M = np.zeros((8, 8))
    M[:6, :6] = Jx
    M[:6, 6:] = Ju
    E = expm(M * dt)
    Phi, Gamma = E[:6, :6], E[:6, 6:]
    pd_row = np.array([g.kp, -g.kv, 0.0, 0.0, 0.0, 0.0])
    return (
        Phi + g.mu1 * np.outer(Gamma[:, 0], pd_row),
        Phi - g.mu2 * np.outer(Gamma[:, 1], pd_row),
    )


def sampled_spectral_radius(params: PlantParams, gains: GainsLike, dt: float) -> float:
    """``max_i ρ(Φ_h + s_i Γ_{h,i} K)`` [-] at control period ``dt`` [s]; stable below 1."""
    return float(max(np.abs(np.linalg.eigvals(A)).max()
                     for A in discretized_closed_loop(params, gains, dt)))


def max_stable_period(
    params: PlantParams,
    gains: GainsLike,
    *,
    dt_min: float = 1e-5,
    dt_max: float = 0.05,
    n_scan: int = 200,
    rtol: float = 1e-4,
) -> float:
    r"""Largest control period [s] below which the sampled PD is stable, :math:`\rho < 1`.

    ``ρ(h)`` is scanned on a log grid from ``dt_min`` to ``dt_max``; the first crossing of 1 is
    then bisected to relative accuracy ``rtol``. Returns ``dt_min`` if unstable already there
    and ``dt_max`` if stable throughout.

    Examples
    --------
    >>> h = max_stable_period(PlantParams(), PDGains(kp=3e-3, kv=0.24), n_scan=40)
    >>> 1e-3 < h < 5e-3
    True
    """
    hs = np.geomspace(dt_min, dt_max, n_scan)
    stable = np.array([sampled_spectral_radius(params, gains, h) < 1.0 for h in hs])
    if not stable[0]:
        return float(dt_min)
    if stable.all():
        return float(dt_max)
    k = int(np.argmin(stable))
    lo, hi = hs[k - 1], hs[k]
    while hi - lo > rtol * lo:
        mid = 0.5 * (lo + hi)
        if sampled_spectral_radius(params, gains, mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return float(lo)
