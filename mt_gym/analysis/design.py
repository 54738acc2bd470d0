r"""Gain design by the paper's procedure: Hurwitz ``A1``, ``A2`` (eq. (24)) of largest worst-case
decay rate, then a verified common Lyapunov function (eq. (25)).

Only the products ``μ1 kp``, ``μ1 kv`` (and ``μ2 kp``, ``μ2 kv``) enter eq. (22), so the design
fixes ``μ1 = μ2 = 1`` and searches ``(kp, kv)``. The criterion is the worst-case decay rate

.. math:: \alpha(k_p, k_v) = -\max_{i=1,2} \max_j \Re\,\lambda_j(A_i(k_p, k_v)).

Maximising ``α`` alone is a poor design rule here, although ``α`` has a true maximum. In
difference coordinates the slow part of ``A1`` and ``A2`` is one 4-state block whose
characteristic polynomial has two coefficients fixed by the plant, so no gains give
``α`` above the smaller root of ``6α² - 3 a3 α + a2 = 0``, 0.160248 1/s; the gains
``μkp = 2.3431e-6`` 1/m, ``μkv = 0.2190661`` s/m attain it, with the three slow poles at one
triple root (:func:`maximise_decay_rate`). Above that ``μkp`` the ridge ``α*(kp) = max_kv α``
is flat (0.16023 1/s at ``μkp = 8.5e-6``, 0.16000 at 9.3e-5, :func:`ridge_point`); below it
the ridge collapses and ``α`` falls to 0 as ``μkp → 0``: the product of the slow poles is
proportional to ``μkp`` and ``α³`` is at most that product (0.072 1/s at ``μkp = 1e-6``,
0.020 at 1e-7). At the maximum the position loop has almost no stiffness: a constant 1 mN
force on the mass holds it 1.26 m off target in the linearisation (:func:`position_compliance`),
1.04 mm at the shipped gains. So the design takes the *largest* ``μkp`` whose ridge decay rate
is within :data:`DECAY_TOLERANCE` of the best rate its ``kp`` grid finds, with its best ``kv``:
a near-optimal decay rate and the stiffest position loop. The result is rounded to
:data:`SIGNIFICANT_DIGITS` digits, as a printed gain table would be, and kept only if a common
quadratic Lyapunov function is verified for it. The shipped gains (``kp = 0.002844`` 1/m,
``kv = 0.2377`` s/m) are this design; they give up 5.08 % of the maximum (``mt-gym
reproduce`` prints both rates).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, minimize_scalar

from ..plant import PlantParams
from .lyapunov import LyapunovCertificate, common_lyapunov
from .stability import GainsLike, PDGains, closed_loop_matrices, reduced_model, slow_poles, spectral_abscissa

__all__ = ["GainDesign", "DecayRateMaximum", "design_gains", "maximise_decay_rate",
           "position_compliance", "ridge_decay_rate", "ridge_point", "DECAY_TOLERANCE",
           "hurwitz_kp_limit"]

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
        Largest ``α`` the design's search finds on its ``kp`` grid [1/s], the reference of
        :data:`DECAY_TOLERANCE`; a little below the exact maximum of
        :func:`maximise_decay_rate`.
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


def _difference_polynomial(params: PlantParams) -> tuple[NDArray[np.float64], float, float]:
    r"""Coefficients of the characteristic polynomial of eq. (22)'s difference block.

    ``det(λI - A_z - b K) = λ⁴ + a3 λ³ + a2 λ² + a1 λ + a0`` with ``K = (kp, -kv, 0, 0)``
    (:func:`mt_gym.analysis.stability.reduced_model`, ``μ = 1``). The coefficients are sums of
    principal minors, hence affine in ``(kp, kv)``: ``a3``, ``a2`` do not depend on the gains,
    ``a1 = a1(0) + s_v kv`` and ``a0 = a0(0) + s_p kp``.

    Returns
    -------
    coefficients : ndarray, shape (4,)
        ``(a3, a2, a1, a0)`` at ``kp = kv = 0``.
    s_p, s_v : float
        ``∂a0/∂kp``, ``∂a1/∂kv``.
    """
    from itertools import combinations

    A, b = reduced_model(params)

    def coefficients(kp: float, kv: float) -> NDArray[np.float64]:
        M = A + np.outer(b, [kp, -kv, 0.0, 0.0])
        return np.array([(-1) ** k * sum(np.linalg.det(M[np.ix_(i, i)])
                                          for i in combinations(range(4), k))
                         for k in range(1, 5)])

    c0 = coefficients(0.0, 0.0)
    dp, dv = coefficients(1.0, 0.0) - c0, coefficients(0.0, 1.0) - c0
    # The PD's loops through x̃1 and x2 have length 4 and 3, so they reach a0 and a1 only; a
    # plant where they reached a2 or a3 would need another derivation.
    scale = np.abs(c0) + 1.0
    if np.any(np.abs(dp[:3]) > 1e-9 * scale[:3]) or np.any(np.abs(dv[[0, 1, 3]])
                                                           > 1e-9 * scale[[0, 1, 3]]):
        raise ValueError("the PD gains enter more than a1, a0 of the difference block")
    return c0, float(dp[3]), float(dv[2])


def maximise_decay_rate(
    params: PlantParams | None = None,
    *,
    kv_range: tuple[float, float] = (0.1, 0.8),
    kp_probe: tuple[float, ...] = (1e-8, 1e-7, 1e-6),
) -> DecayRateMaximum:
    r"""The maximum over all ``(μkp, μkv)`` of the worst-case decay rate ``α`` of ``A1``, ``A2``.

    In difference coordinates ``A1`` and ``A2`` share one 4-state block ``A_z`` (plus the sums'
    poles ``-c1``, ``-b``), whose characteristic polynomial
    ``λ⁴ + a3 λ³ + a2 λ² + a1 λ + a0`` has ``a3``, ``a2`` fixed by the plant and ``a1``, ``a0``
    affine in ``kv``, ``kp``. Every root has real part ``<= -α`` only if the shifted polynomial
    ``p(μ - α)`` is Hurwitz, and then its coefficient of ``μ²``, ``6α² - 3 a3 α + a2``, is
    positive. So, whatever the gains,

    .. math:: lpha \le lpha^* = rac{2 a_2}{3 a_3 + \sqrt{9 a_3^2 - 24 a_2}},

    the smaller root of ``6α² - 3 a3 α + a2 = 0``. It is attained: with ``r = -α*`` and
    ``f = -a3 - 3r``, the gains that make the polynomial ``(λ - f)(λ - r)³`` (matched through
    ``a1`` and ``a0``) put the three slow poles at one triple root ``-α*``. Along the ridge
    ``α*(kp) = max_kv α`` the slow poles are a real pole and a complex pair of equal real
    part ``r(ω)``, the smaller root of ``6r² + 3 a3 r + a2 - ω² = 0``, which falls as the pair's
    imaginary part ``ω`` grows with ``kp``; below the triple point the ridge collapses.

    Eigenvalue routines lose about a third of the digits at a triple root (an error of
    ``ε^{1/3}`` relative), so the maximum is computed from the polynomial, not by searching
    over eigenvalues.

    Parameters
    ----------
    params : PlantParams, optional
        Plant with identical actuators (the difference block exists); the paper's by default.
    kv_range : (float, float)
        ``μkv`` range [s/m] of the ridge search at the probes.
    kp_probe : tuple of float
        Small ``μkp`` [1/m] at which the ridge is reported, to show the fall to 0.

    Returns
    -------
    DecayRateMaximum

    Examples
    --------
    >>> peak = maximise_decay_rate()
    >>> round(peak.decay_rate, 6), f"{peak.gains.kp:.4e}", round(peak.gains.kv, 7)
    (0.160248, '2.3431e-06', 0.2190661)
    """
    params = PlantParams() if params is None else params
    (a3, a2, a1, a0), s_p, s_v = _difference_polynomial(params)
    rate = 2.0 * a2 / (3.0 * a3 + np.sqrt(9.0 * a3 * a3 - 24.0 * a2))
    r, f = -rate, -a3 + 3.0 * rate
    target = np.poly([f, r, r, r])[1:]
    gains = PDGains(kp=float((target[3] - a0) / s_p), kv=float((target[2] - a1) / s_v))
    probe = np.array([*kp_probe, gains.kp])
    ridge = [ridge_decay_rate(params, float(k), kv_range) for k in probe[:-1]]
    ridge.append((gains.kv, float(rate)))
    products = [float(np.abs(np.prod(slow_poles(params, PDGains(kp=float(k), kv=v)))))
                for k, (v, _) in zip(probe, ridge, strict=True)]
    return DecayRateMaximum(gains, float(rate), 3.0 * r, probe,
                            np.array([x for _, x in ridge]), np.array(products))


def position_compliance(params: PlantParams, gains: GainsLike) -> float:
    r"""Steady-state ``|x̃1|`` per newton of constant force on the mass, in eq. (22) [m/N].

    Solves ``A_z z + e_2 / M = 0`` on the closed-loop difference block: the force the tendons
    must hold, ``F1 - F2``, needs an activation difference that only ``kp x̃1`` supplies, so the
    compliance is ``c1 b / (g c3 μ kp)``.
    """
    A, b = reduced_model(params)
    g = PDGains.of(gains)
    if g.mu1 != g.mu2:
        raise ValueError("the difference block needs mu1 == mu2")
    z = np.linalg.solve(A + np.outer(b, [g.mu1 * g.kp, -g.mu1 * g.kv, 0.0, 0.0]),
                        -np.array([0.0, 1.0 / params.mass, 0.0, 0.0]))
    return float(abs(z[0]))


def ridge_point(params: PlantParams, omega: float) -> tuple[PDGains, float]:
    r"""The point of the ridge where the slow poles are ``r`` and ``r ± iω``.

    ``r`` is the smaller root of ``6r² + 3 a3 r + a2 - ω² = 0`` (:func:`maximise_decay_rate`),
    the fast pole ``f = -a3 - 3r``, and the gains match ``(λ - f)(λ - r)((λ - r)² + ω²)``
    through ``a1``, ``a0``. ``ω = 0`` is the maximum.

    Parameters
    ----------
    params : PlantParams
    omega : float
        Imaginary part of the slow complex pair [1/s], ``>= 0``.

    Returns
    -------
    gains : PDGains
    rate : float
        ``α = -r`` [1/s] at those gains.
    """
    if not omega >= 0.0:
        raise ValueError(f"omega must be >= 0, got {omega!r}")
    (a3, a2, a1, a0), s_p, s_v = _difference_polynomial(params)
    c = a2 - omega * omega
    rate = 2.0 * c / (3.0 * a3 + np.sqrt(9.0 * a3 * a3 - 24.0 * c))
    r, f = -rate, -a3 + 3.0 * rate
    target = np.polymul([1.0, -f], np.polymul([1.0, -r], [1.0, -2.0 * r, r * r + omega ** 2]))
    return (PDGains(kp=float((target[4] - a0) / s_p), kv=float((target[3] - a1) / s_v)),
            float(rate))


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
        Fraction in [0, 1) of the best decay rate on the ``kp`` grid given up for a stiffer
        position loop [-]; 0 is the paper's pure maximisation (up to grid resolution; the
        exact maximum is :func:`maximise_decay_rate`).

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


def hurwitz_kp_limit(params: PlantParams, kv: float) -> float:
    r"""Largest ``μkp`` [1/m] with ``A1``, ``A2`` Hurwitz at this ``μkv`` [s/m]: they are Hurwitz
    for every ``μkp`` in ``(0, limit)`` and for none outside it.

    The sums' poles (``-c1``, ``-b``) do not depend on the gains, so only the difference block
    counts. Its polynomial ``λ⁴ + a3 λ³ + a2 λ² + a1 λ + a0`` (``a0 = s_p kp``) is Hurwitz if
    and only if every coefficient is positive, ``a3 a2 > a1`` and
    ``a3 a2 a1 > a1² + a3² a0`` (Routh–Hurwitz), which for ``kp > 0`` reads
    ``kp < a1 (a3 a2 - a1) / (a3² s_p)``; at ``kp = 0`` the position is a pole at 0.

    Raises
    ------
    ValueError
        If no ``μkp > 0`` makes them Hurwitz at this ``μkv``.
    """
    (a3, a2, a1, _), s_p, s_v = _difference_polynomial(params)
    a1 = a1 + s_v * kv
    limit = a1 * (a3 * a2 - a1) / (a3 * a3 * s_p)
    if not (a1 > 0.0 and a3 > 0.0 and a2 > 0.0 and s_p > 0.0 and limit > 0.0):
        raise ValueError(f"no kp > 0 makes A1, A2 Hurwitz at kv={kv!r}")
    return float(limit)
