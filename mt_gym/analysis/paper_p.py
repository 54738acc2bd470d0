r"""What the damaged ``P`` of eq. (26) says about the paper's lost gains.

The gain table of the paper is lost, but its Lyapunov matrix (26) survives, damaged. Read with
the entries that the mirror symmetry of the two identical actuators forces
(:func:`mt_gym.analysis.paper_lyapunov_matrix`), ``P`` is positive definite, and the Lyapunov
decrease condition (21) for the ``V = xᵀPx`` of eq. (25) is *linear* in the gains: ``A_i`` is
affine in ``(μkp, μkv)``, so

.. math::

    \lambda(k_p, k_v) = \max_{i=1,2} \lambda_{\max}\big(A_i^\top P + P A_i\big)

is the largest eigenvalue of an affine family of symmetric matrices, a convex function of the
gains. Its minimum says which gains ``P`` was computed for: ``λ < 0`` would certify them. For
the paper's ``P`` no gains reach ``λ <= 0``; the minimiser marks a narrow band of gains that
``P`` comes closest to certifying, far closer than for the default design. Eigenvalues are
those of the physical-coordinate matrix ``A_iᵀP + PA_i`` as printed; :attr:`PaperPGains.relative`
gives the scale-free ``λmax / ‖A_iᵀP + PA_i‖₂`` as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize, minimize_scalar

from ..plant import PlantParams
from .lyapunov import paper_lyapunov_matrix
from .stability import GainsLike, PDGains, closed_loop_matrices

__all__ = ["PaperPGains", "lyapunov_violation", "paper_p_gains", "BAND_FACTOR"]

#: The band of :func:`paper_p_gains`: gains whose violation is at most this multiple of the least.
BAND_FACTOR = 2.0


def lyapunov_violation(params: PlantParams, gains: GainsLike, P: ArrayLike,
                       relative: bool = False) -> float:
    """``max_i λmax(A_iᵀP + PA_i)`` [1/s in the units of ``P``] for the gains of eq. (22);
    negative iff ``P`` certifies them. With ``relative``, each eigenvalue is divided by the
    spectral norm of its matrix [-].

    Examples
    --------
    >>> P = paper_lyapunov_matrix()
    >>> lyapunov_violation(PlantParams(), PDGains(kp=2e-3, kv=0.23), P) > 0
    True
    """
    P = np.asarray(P, dtype=np.float64)
    worst = -np.inf
    for A in closed_loop_matrices(params, gains):
        q = np.linalg.eigvalsh(A.T @ P + P @ A)
        worst = max(worst, float(q[-1] / np.abs(q).max()) if relative else float(q[-1]))
    return worst


@dataclass(frozen=True)
class PaperPGains:
    """Result of :func:`paper_p_gains`.

    Attributes
    ----------
    P : ndarray, shape (6, 6)
        The matrix examined.
    p_eigenvalues : ndarray, shape (6,)
        Its eigenvalues, ascending; all positive means ``P ≻ 0``.
    gains : PDGains
        The centre of the band: ``μkp`` the geometric mean of :attr:`kp_band`, ``μkv`` the
        minimiser of ``λ`` at that ``μkp`` (``μ1 = μ2 = 1``).
    violation : float
        ``λ`` at :attr:`gains`; positive: ``P`` does not certify them.
    least_violation : float
        The minimum of ``λ`` over all gains; positive: no gains satisfy the condition.
    relative : float
        The same, each eigenvalue divided by its matrix's spectral norm [-].
    kp_band : (float, float)
        ``μkp`` [1/m] over which ``λ`` stays within :data:`BAND_FACTOR` of its minimum, along
        the line through the minimiser at its ``kv``.
    kv_band : (float, float)
        ``μkv`` [s/m] over which ``λ`` stays within :data:`BAND_FACTOR` of its minimum at
        :attr:`gains`'s ``kp``.
    """

    P: NDArray[np.float64]
    p_eigenvalues: NDArray[np.float64]
    gains: PDGains
    violation: float
    least_violation: float
    relative: float
    kp_band: tuple[float, float]
    kv_band: tuple[float, float]


def _band_edge(f, x_best: float, x_far: float, level: float) -> float:
    """The ``x`` between ``x_best`` (``f <= level``) and ``x_far`` where ``f`` crosses ``level``
    (bisection; ``f`` is convex along the segment, so the crossing is unique)."""
    lo, hi = x_best, x_far
    if f(hi) <= level:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if f(mid) <= level:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def paper_p_gains(
    params: PlantParams | None = None,
    P: ArrayLike | None = None,
    *,
    start: tuple[float, float] = (2e-3, 0.23),
) -> PaperPGains:
    r"""Gains that ``P`` comes closest to certifying: the minimiser of the violation ``λ``.

    ``λ`` is convex in ``(μkp, μkv)`` (module docstring); it is minimised by a simplex search
    in ``(μkp / 1e-3, μkv)``, so that both unknowns are O(1), from ``start``. The band is found
    by bisection along each gain (convexity makes each edge unique).

    Parameters
    ----------
    params : PlantParams, optional
    P : array_like, shape (6, 6), optional
        ``P`` of eq. (26) as :func:`~mt_gym.analysis.paper_lyapunov_matrix` reads it by default.
    start : (float, float)
        Starting ``(μkp [1/m], μkv [s/m])``.

    Returns
    -------
    PaperPGains
    """
    params = PlantParams() if params is None else params
    P = paper_lyapunov_matrix() if P is None else np.asarray(P, dtype=np.float64)
    kp_unit = 1e-3

    def violation(kp: float, kv: float) -> float:
        if kp <= 0.0 or kv <= 0.0:
            return np.inf
        return lyapunov_violation(params, PDGains(kp=kp, kv=kv), P)

    res = minimize(lambda z: violation(z[0] * kp_unit, z[1]), [start[0] / kp_unit, start[1]],
                   method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-16,
                                                  "maxiter": 4000})
    kp, kv = float(res.x[0] * kp_unit), float(res.x[1])
    best = float(res.fun)
    level = BAND_FACTOR * best

    def along_kp(u: float) -> float:
        return violation(float(np.exp(u)), kv)

    kp_band = (float(np.exp(_band_edge(along_kp, np.log(kp), np.log(kp) - 5.0, level))),
               float(np.exp(_band_edge(along_kp, np.log(kp), np.log(kp) + 5.0, level))))
    # λ is flat along kp at the floor of its valley, so the minimiser in kp depends on where
    # the search starts; the geometric centre of the band does not, and is reported instead,
    # with the kv (the sharp direction) that minimises λ there.
    kp = float(np.sqrt(kp_band[0] * kp_band[1]))
    line = minimize_scalar(lambda v: violation(kp, v), bounds=(kv - 1e-3, kv + 1e-3),
                           method="bounded", options={"xatol": 1e-10})
    kv = float(line.x)
    kv_band = (_band_edge(lambda v: violation(kp, v), kv, kv - 0.1, level),
               _band_edge(lambda v: violation(kp, v), kv, kv + 0.1, level))
    gains = PDGains(kp=kp, kv=kv)
    return PaperPGains(P, np.asarray(np.linalg.eigvalsh(P), dtype=np.float64), gains, violation(kp, kv), best,
                       lyapunov_violation(params, gains, P, relative=True), kp_band, kv_band)
