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

Past the limit the linearisation diverges, but the nonlinear sampled loop need not:
:func:`sampled_response` runs the PD on eq. (14) through the exact zero-order-hold step and
shows that just above the limit it settles onto a bounded oscillation, and that it leaves the
feasible range only at much longer periods. A finite simulation from a large error can therefore
look stable (the error still shrinks) somewhat above the limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from ..checks import require_positive
from ..plant import PlantParams, exact_step, jacobian
from .stability import GainsLike, PDGains

__all__ = ["SampledResponse", "discretized_closed_loop", "max_stable_period", "past_the_limit",
           "sampled_response", "sampled_spectral_radius"]

#: ``(control period [s], simulated time [s], quick simulated time [s])`` of
#: :func:`past_the_limit`: just above the limit, up to where the loop starts to diverge
#: (between 2.5 and 2.75 ms for the default gains), and beyond.
PAST_LIMIT_RUNS = ((1.5e-3, 900.0, 30.0), (2e-3, 300.0, 30.0), (2.5e-3, 300.0, 30.0),
                   (2.75e-3, 300.0, 30.0), (3e-3, 300.0, 60.0), (5e-3, 60.0, 20.0),
                   (1e-2, 60.0, 20.0))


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


@dataclass(frozen=True)
class SampledResponse:
    """Result of :func:`sampled_response`: the sampled PD on eq. (14) from several starts.

    Attributes
    ----------
    dt : float
        Control period [s].
    initial_errors : ndarray, shape (m,)
        ``x̃1(0)`` [m] of each start (at rest otherwise).
    t_final : float
        Simulated time [s].
    exit_time : ndarray, shape (m,)
        First sample time [s] at which ``x̃1`` left the feasible range (``inf`` if never).
    tail_amplitude : ndarray, shape (m,)
        ``max |x̃1|`` [m] over the last :attr:`tail` seconds (``nan`` after an exit).
    tail : float
        Length of that final window [s].
    """

    dt: float
    initial_errors: NDArray[np.float64]
    t_final: float
    exit_time: NDArray[np.float64]
    tail_amplitude: NDArray[np.float64]
    tail: float


def sampled_response(
    params: PlantParams,
    gains: GainsLike,
    dt: float,
    initial_errors: tuple[float, ...] = (1e-3, 0.05),
    t_final: float = 300.0,
    tail: float = 30.0,
) -> SampledResponse:
    r"""Run the switched tanh-PD, eqs. (15)-(17), on eq. (14) with a zero-order hold of ``dt``.

    The excitation is computed from the sampled state and held for ``dt``; the plant advances
    by its exact step (:class:`mt_gym.plant.ExactStep`), all starts at once, column-wise. A
    start is stopped when ``x̃1`` leaves the feasible range ``params.error_range`` (where the
    env terminates).

    Parameters
    ----------
    params : PlantParams
    gains : GainsLike
    dt : float
        Control period [s].
    initial_errors : tuple of float
        ``x̃1(0)`` [m] of the starts, each at rest with no force or activation.
    t_final : float
        Simulated time [s].
    tail : float
        Window [s] at the end over which the oscillation amplitude is measured.

    Returns
    -------
    SampledResponse

    Examples
    --------
    >>> r = sampled_response(PlantParams(), PDGains(kp=2.844e-3, kv=0.2377), 0.01, (0.05,), 10.0,
    ...                      tail=1.0)
    >>> bool(3.0 < r.exit_time[0] < 5.0)
    True
    """
    if not np.isfinite(t_final) or t_final <= 0.0 or not 0.0 < tail <= t_final:
        raise ValueError(f"need 0 < tail <= t_final, got tail={tail!r}, t_final={t_final!r}")
    g = PDGains.of(gains)
    step = exact_step(params, float(dt))
    lo, hi = params.error_range
    m = len(initial_errors)
    x = np.zeros((6, m))
    x[0] = initial_errors
    n = int(round(t_final / dt))
    n_tail = max(int(round(tail / dt)), 1)
    exit_time = np.full(m, np.inf)
    amplitude = np.zeros(m)
    alive = np.ones(m, dtype=bool)
    u = np.zeros((2, m))
    for k in range(n):
        pd = g.kp * x[0] - g.kv * x[1]
        u[0] = np.where(pd >= 0.0, np.tanh(g.mu1 * pd), 0.0)
        u[1] = np.where(pd >= 0.0, 0.0, -np.tanh(g.mu2 * pd))
        x = step.advance_columns(x, u)
        out = alive & ~((x[0] >= lo) & (x[0] <= hi))
        if out.any():
            exit_time[out] = (k + 1) * dt
            alive &= ~out
            x[:, ~alive] = 0.0  # parked at the origin so that nothing overflows
            if not alive.any():
                break
        if k >= n - n_tail:
            amplitude = np.maximum(amplitude, np.abs(x[0]))
    amplitude[~alive] = np.nan
    return SampledResponse(float(dt), np.asarray(initial_errors, dtype=np.float64),
                           float(t_final), exit_time, amplitude, float(tail))


def past_the_limit(params: PlantParams, gains: GainsLike, *, quick: bool = False,
                   initial_errors: tuple[float, ...] = (1e-3, 0.05)) -> list[SampledResponse]:
    """:func:`sampled_response` at each period of :data:`PAST_LIMIT_RUNS`, over its simulated
    time (the short one with ``quick``), the amplitude measured over the last tenth."""
    runs = []
    for dt, t_full, t_quick in PAST_LIMIT_RUNS:
        t_final = t_quick if quick else t_full
        runs.append(sampled_response(params, gains, dt, initial_errors, t_final, t_final / 10))
    return runs
