r"""Gain design by the paper's procedure: Hurwitz ``A1``, ``A2`` (eq. 24) of largest worst-case
decay rate, then a verified common Lyapunov function (eq. 25).

Only the products ``μ1 kp``, ``μ1 kv`` (and ``μ2 kp``, ``μ2 kv``) enter eq. (22), so the design
fixes ``μ1 = μ2 = 1`` and searches ``(kp, kv)``. The criterion is the worst-case decay rate

.. math:: \alpha(k_p, k_v) = -\max_{i=1,2} \max_j \Re\,\lambda_j(A_i(k_p, k_v)).

Maximising ``α`` alone is a poor design rule here, although ``α`` has a true maximum. The
trace of ``A1`` does not depend on the gains and the three fast poles move by tenths of 1/s
only, so the three slow poles sum to nearly the same number whatever the gains (between about
``-0.51`` and ``-0.38`` 1/s for ``μkv`` from 0.2 to 0.3 s/m, ``-0.48`` near the peak); hence
``α <= -sum / 3``, with equality only when the three slow poles share one real part.
:func:`maximise_decay_rate` finds that maximum, about 0.1602 1/s at ``μkp`` near 1e-5 1/m; the
peak is sharp in ``μkv`` (to be tuned to better than 1e-6 s/m) and flat in ``μkp``, so its
location is ill-determined and its value is not. Below it ``α`` falls to 0 as ``μkp → 0``: the
product of the slow poles is proportional to ``μkp``, and ``α³`` is at most that product (0.07
1/s at ``μkp = 1e-6``, 0.02 at 1e-7). At the peak the
position stiffness is so weak that a 1 mN force disturbance would hold the mass centimetres off
target. So the design takes the *largest* ``μkp`` whose ridge decay rate ``α*(kp) =
max_kv α(kp, kv)`` is within :data:`DECAY_TOLERANCE` of the best, with its best ``kv``: a
near-optimal decay rate and the stiffest position loop. The result is rounded to
:data:`SIGNIFICANT_DIGITS` digits, as a printed gain table would be, and kept only if a common
quadratic Lyapunov function is verified for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, minimize, minimize_scalar

from ..plant import PlantParams
from .lyapunov import LyapunovCertificate, common_lyapunov
from .stability import PDGains, closed_loop_matrices, slow_poles, spectral_abscissa

__all__ = ["GainDesign", "DecayRateMaximum", "design_gains", "maximise_decay_rate",
           "ridge_decay_rate"]

#: Fraction of the best worst-case decay rate that the design may give up for stiffness.
DECAY_TOLERANCE = 0.05
#: Digits kept in the designed gains.
SIGNIFICANT_DIGITS = 4


@dataclass(frozen=True)
class GainDesign:
    """Result of :func:`design_gains`.

    Attributes
    ----------
    gains : PDGains
        The designed gains (``μ1 = μ2 = 1``).
    decay_rate : float
        Worst-case decay rate ``α`` of ``A1``, ``A2`` at :attr:`gains` [1/s].
    best_decay_rate : float
        Largest ``α`` found anywhere in the search box [1/s]: the maximum of ``α``, attained
        inside the box (see :func:`maximise_decay_rate`).
    best_gains : PDGains
        Where :attr:`best_decay_rate` is attained (not rounded).
    certificate : LyapunovCertificate
        The verified common Lyapunov function for :attr:`gains`.
    kp_grid : ndarray
        ``μkp`` grid [1/m].
    ridge_kv : ndarray
        Best ``μkv`` [s/m] for each ``kp_grid`` entry.
    ridge_rate : ndarray
        ``α*`` [1/s] for each ``kp_grid`` entry (negative: not Hurwitz for any ``kv``).
    """

    gains: PDGains
    decay_rate: float
    best_decay_rate: float
    best_gains: PDGains
    certificate: LyapunovCertificate
    kp_grid: NDArray[np.float64]
    ridge_kv: NDArray[np.float64]
    ridge_rate: NDArray[np.float64]


def _round_sig(x: float, digits: int = SIGNIFICANT_DIGITS) -> float:
    return float(f"{x:.{digits - 1}e}")


def _rate(params: PlantParams, kp: float, kv: float) -> float:
    return -spectral_abscissa(closed_loop_matrices(params, PDGains(kp=kp, kv=kv)))


def ridge_decay_rate(
    params: PlantParams, kp: float, kv_range: tuple[float, float], n_kv: int = 41
) -> tuple[float, float]:
    """``(kv*, α*)``: the ``μkv`` [s/m] of largest worst-case decay rate for this ``μkp`` and that
    rate [1/s], by a grid over ``kv_range`` refined with bounded Brent search.

    Examples
    --------
    >>> kv, rate = ridge_decay_rate(PlantParams(), 3e-3, (0.1, 0.8))
    >>> 0.2 < kv < 0.3 and 0.1 < rate < 0.2
    True
    """
    kvs = np.linspace(*kv_range, n_kv)
    rates = np.array([_rate(params, kp, kv) for kv in kvs])
    j = int(np.argmax(rates))
    lo, hi = kvs[max(j - 1, 0)], kvs[min(j + 1, n_kv - 1)]
    res = minimize_scalar(lambda kv: -_rate(params, kp, kv), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-7})
    if -res.fun > rates[j]:
        return float(res.x), float(-res.fun)
    return float(kvs[j]), float(rates[j])


@dataclass(frozen=True)
class DecayRateMaximum:
    """Result of :func:`maximise_decay_rate`.

    Attributes
    ----------
    gains : PDGains
        Where the worst-case decay rate of ``A1``, ``A2`` is largest (``μ1 = μ2 = 1``).
    decay_rate : float
        That largest rate ``α`` [1/s].
    slow_pole_sum : float
        Sum of the three slow poles of ``A1`` at :attr:`gains` [1/s]; ``α <= -sum / 3``.
    kp_probe : ndarray
        ``μkp`` values [1/m] below (and at) the maximiser where the ridge is evaluated.
    ridge_rate : ndarray
        ``α*(kp) = max_kv α(kp, kv)`` [1/s] at each :attr:`kp_probe`.
    slow_pole_product : ndarray
        ``|λ1 λ2 λ3|`` of the slow poles [1/s³] on the ridge at each :attr:`kp_probe`;
        ``α³ <= |λ1 λ2 λ3|``, so ``α → 0`` as the product does.
    """

    gains: PDGains
    decay_rate: float
    slow_pole_sum: float
    kp_probe: NDArray[np.float64]
    ridge_rate: NDArray[np.float64]
    slow_pole_product: NDArray[np.float64]


def maximise_decay_rate(
    params: PlantParams | None = None,
    *,
    kp_range: tuple[float, float] = (1e-8, 1e-2),
    kv_range: tuple[float, float] = (0.1, 0.8),
    n_kp: int = 41,
    kp_probe: tuple[float, ...] = (1e-8, 1e-7, 1e-6),
) -> DecayRateMaximum:
    r"""The maximum over ``(μkp, μkv)`` of the worst-case decay rate ``α`` of ``A1``, ``A2``.

    ``α*(kp) = max_kv α(kp, kv)`` (:func:`ridge_decay_rate`) is evaluated on a log grid of
    ``n_kp`` points over ``kp_range`` and refined with bounded Brent search in ``log kp`` around
    the best grid point. The maximum is interior: ``α*`` falls to 0 at both ends (module
    docstring).

    Parameters
    ----------
    params : PlantParams, optional
    kp_range, kv_range : (float, float)
        Search box [1/m], [s/m].
    n_kp : int
        Grid points in ``kp``.
    kp_probe : tuple of float
        Small ``μkp`` [1/m] at which the ridge is reported, to show the fall to 0.

    Returns
    -------
    DecayRateMaximum

    Raises
    ------
    ValueError
        If the maximum lies on the edge of ``kp_range`` (widen it).
    """
    params = PlantParams() if params is None else params
    kp_grid = np.geomspace(*kp_range, n_kp)
    rates = np.array([ridge_decay_rate(params, kp, kv_range)[1] for kp in kp_grid])
    i = int(np.argmax(rates))
    if i in (0, n_kp - 1):
        raise ValueError(f"the decay rate is largest at the edge of kp_range={kp_range!r}")
    res = minimize_scalar(lambda u: -ridge_decay_rate(params, float(np.exp(u)), kv_range)[1],
                          bounds=(np.log(kp_grid[i - 1]), np.log(kp_grid[i + 1])),
                          method="bounded", options={"xatol": 1e-5})
    kp = float(np.exp(res.x)) if -res.fun > rates[i] else float(kp_grid[i])
    kv, rate = ridge_decay_rate(params, kp, kv_range)
    # α is not smooth at the peak (three real parts meet there), so the nested 1-D searches
    # stop a little short; a joint simplex search from their answer polishes it.
    polish = minimize(lambda z: -_rate(params, float(np.exp(z[0])), float(z[1])),
                      [np.log(kp), kv], method="Nelder-Mead",
                      options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 2000})
    if -polish.fun > rate:
        kp, kv, rate = float(np.exp(polish.x[0])), float(polish.x[1]), float(-polish.fun)
    gains = PDGains(kp=kp, kv=kv)
    probe = np.array([*kp_probe, kp])
    ridge = [ridge_decay_rate(params, float(k), kv_range) for k in probe]
    products = [float(np.abs(np.prod(slow_poles(params, PDGains(kp=float(k), kv=v)))))
                for k, (v, _) in zip(probe, ridge, strict=True)]
    return DecayRateMaximum(gains, rate, float(slow_poles(params, gains).real.sum()), probe,
                            np.array([r for _, r in ridge]), np.array(products))


def design_gains(
    params: PlantParams | None = None,
    *,
    kp_range: tuple[float, float] = (1e-6, 0.1),
    kv_range: tuple[float, float] = (0.1, 0.8),
    n_kp: int = 31,
    tolerance: float = DECAY_TOLERANCE,
) -> GainDesign:
    r"""Gains of (near-)largest worst-case decay rate with ``A1``, ``A2`` Hurwitz and a CLF.

    Parameters
    ----------
    params : PlantParams, optional
        Plant; the paper's by default.
    kp_range : (float, float)
        Search range of ``μ kp`` [1/m], positive; sampled log-uniformly.
    kv_range : (float, float)
        Search range of ``μ kv`` [s/m], positive.
    n_kp : int
        Grid points along ``kp`` before refinement.
    tolerance : float
        Fraction in [0, 1) of the best decay rate given up for a stiffer position loop [-];
        0 is the paper's pure maximisation (up to grid resolution).

    Returns
    -------
    GainDesign

    Raises
    ------
    ValueError
        If a range is not positive and increasing, ``tolerance`` is not in [0, 1), no gains in
        the box make ``A1`` and ``A2`` Hurwitz, or no common Lyapunov function is verified.

    Examples
    --------
    >>> d = design_gains(n_kp=9)
    >>> d.certificate.verified, d.decay_rate >= 0.9 * d.best_decay_rate
    (True, True)
    """
    params = PlantParams() if params is None else params
    for name, (lo, hi) in (("kp_range", kp_range), ("kv_range", kv_range)):
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise ValueError(f"{name} must be positive and increasing, got {(lo, hi)!r}")
    if not 0.0 <= tolerance < 1.0:
        raise ValueError(f"tolerance must lie in [0, 1), got {tolerance!r}")
    kp_grid = np.geomspace(*kp_range, n_kp)
    ridge = np.array([ridge_decay_rate(params, kp, kv_range) for kp in kp_grid])
    i = int(np.argmax(ridge[:, 1]))
    if ridge[i, 1] <= 0.0:
        raise ValueError(f"no gains in kp_range={kp_range!r}, kv_range={kv_range!r} make A1, A2 "
                         "Hurwitz")
    lo_i, hi_i = max(i - 1, 0), min(i + 1, n_kp - 1)
    res = minimize_scalar(lambda u: -ridge_decay_rate(params, float(np.exp(u)), kv_range)[1],
                          bounds=(np.log(kp_grid[lo_i]), np.log(kp_grid[hi_i])), method="bounded",
                          options={"xatol": 1e-4})
    best_kp = float(np.exp(res.x)) if -res.fun > ridge[i, 1] else float(kp_grid[i])
    best_kv, best_rate = ridge_decay_rate(params, best_kp, kv_range)
    target = (1.0 - tolerance) * best_rate
    above = np.flatnonzero(ridge[:, 1] >= target)
    k = int(above.max())
    if tolerance > 0.0 and k < n_kp - 1:
        # The ridge rate falls through the target between kp_grid[k] and kp_grid[k + 1].
        u = brentq(lambda u: ridge_decay_rate(params, float(np.exp(u)), kv_range)[1] - target,
                   np.log(max(kp_grid[k], best_kp)), np.log(kp_grid[k + 1]), xtol=1e-6)
        kp = float(np.exp(u))
    else:
        kp = best_kp
    kv = ridge_decay_rate(params, kp, kv_range)[0]
    gains = PDGains(kp=_round_sig(kp), kv=_round_sig(kv))
    As = closed_loop_matrices(params, gains)
    cert = common_lyapunov(As)
    if not cert.verified:
        raise ValueError(f"no common Lyapunov function verified for the designed gains {gains}")
    return GainDesign(gains, -spectral_abscissa(As), best_rate, PDGains(kp=best_kp, kv=best_kv),
                      cert, kp_grid, ridge[:, 0], ridge[:, 1])
