r"""A region-of-attraction estimate of the nonlinear switched loop (18), beyond the paper.

The paper proves only local stability. With the common Lyapunov function ``V = xᵀPx`` of (22),
every sublevel set :math:`\Omega_c = \{x : V(x) \le c\}` on which

.. math:: \dot V(x) = 2 x^\top P f_i(x) < 0 \quad \forall x \in \Omega_c \setminus \{0\},

(``f_i`` the nonlinear field of eq. (18) in the region of ``x``) is positively invariant and
contained in the region of attraction. The largest such ``c`` is estimated by dense sampling:
points ``x = √c D L^{-⊤} w`` with ``P̃ = D P D = L L^⊤`` and ``w`` on the unit sphere lie exactly
on ``V = c``, and a log-spaced ladder of levels covers the interior. A sampled estimate is not a
proof; it is therefore checked by simulation from points inside and just outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from ..plant import PlantParams, dynamics
from .lyapunov import LyapunovCertificate
from .simulate import simulate_nonlinear
from .stability import GainsLike, PDGains

__all__ = ["RegionOfAttraction", "check_by_simulation", "estimate_region_of_attraction",
           "lyapunov_rate"]


@dataclass(frozen=True)
class RegionOfAttraction:
    """Result of :func:`estimate_region_of_attraction`.

    Attributes
    ----------
    level : float
        Largest sampled level ``c`` with ``V̇ < 0`` on ``{V <= c}`` [-].
    first_violation : ndarray, shape (6,) or None
        A sampled state with ``V̇ >= 0`` just above :attr:`level` (``None`` if none was found
        up to the largest level tried).
    max_error : float
        Largest ``|x̃1|`` [m] in ``{V <= level}``: ``sqrt(level (P^{-1})_{11})``.
    n_samples : int
        Directions sampled on each level set.
    """

    level: float
    first_violation: NDArray[np.float64] | None
    max_error: float
    n_samples: int


def ellipsoid_points(
    P: NDArray[np.float64],
    scale: NDArray[np.float64],
    level: float,
    directions: NDArray[np.float64],
    center: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    r"""States ``x = x* + √c D L^{-⊤} w`` with ``V(x - x*) = (x - x*)ᵀP(x - x*) = c |w|²``.

    ``P̃ = D P D = L Lᵀ`` (Cholesky in the balanced coordinates, which keeps it well
    conditioned), so unit ``w`` land exactly on the level set ``V = c`` and ``|w| < 1`` inside.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        Positive definite.
    scale : ndarray, shape (n,)
        Diagonal balancing ``D``.
    level : float
        ``c``.
    directions : ndarray, shape (m, n) or (n,)
        ``w``.
    center : ndarray, shape (n,), optional
        ``x*``; the origin by default.

    Returns
    -------
    ndarray, shape (m, n)
    """
    L = np.linalg.cholesky(scale[:, None] * P * scale[None, :])
    x = np.sqrt(level) * np.linalg.solve(L.T, np.atleast_2d(directions).T).T * scale[None, :]
    return x if center is None else x + center


def lyapunov_rate(
    params: PlantParams, gains: GainsLike, P: NDArray[np.float64], x: NDArray[np.float64]
) -> NDArray[np.float64]:
    r"""``V̇(x) = 2 xᵀ P f(x, u(x))`` along eq. (18) [1/s], batched over leading axes."""
    g = PDGains.of(gains)
    pd = g.kp * x[..., 0] - g.kv * x[..., 1]
    u = np.stack((np.where(pd >= 0, np.tanh(g.mu1 * pd), 0.0),
                  np.where(pd >= 0, 0.0, -np.tanh(g.mu2 * pd))), axis=-1)
    return 2.0 * np.einsum("...i,ij,...j->...", x, P, dynamics(x, u, params))


def estimate_region_of_attraction(
    params: PlantParams,
    gains: GainsLike,
    certificate: LyapunovCertificate,
    *,
    n_directions: int = 4000,
    levels: NDArray[np.float64] | None = None,
    n_refine: int = 4,
    n_bisect: int = 8,
    seed: int = 0,
) -> RegionOfAttraction:
    """Largest level of ``V`` on which ``V̇ < 0`` at every sampled state of eq. (18).

    Parameters
    ----------
    params : PlantParams
    gains : GainsLike
    certificate : LyapunovCertificate
        Verified common Lyapunov function of the linearisation (22).
    n_directions : int
        Directions sampled on each level set.
    levels : ndarray, optional
        Increasing levels that bracket the answer; by default 33 log-spaced levels spanning 16
        decades around ``V`` of the paper's initial state ``x̃1 = 0.05 m``.
    n_refine : int
        Worst sampled directions per level refined by a local (Nelder-Mead) search.
    n_bisect : int
        Bisection steps (in ``log c``) between the last good and the first bad level.
    seed : int
        Seed of the direction sampler.

    Returns
    -------
    RegionOfAttraction

    Raises
    ------
    ValueError
        If the certificate is not verified.
    """
    if not certificate.verified:
        raise ValueError("certificate must be verified to estimate a region of attraction")
    P, D = certificate.P, certificate.scale
    if levels is None:
        v0 = float(P[0, 0]) * 0.05**2
        levels = v0 * np.geomspace(1e-8, 1e8, 33)
    rng = np.random.default_rng(seed)
    w = rng.standard_normal((n_directions, 6))
    w /= np.linalg.norm(w, axis=1, keepdims=True)

    def to_state(c: float, w: NDArray[np.float64]) -> NDArray[np.float64]:
        return ellipsoid_points(P, D, c, w)

    def violation(c: float) -> NDArray[np.float64] | None:
        # Random directions miss thin sets where V̇ >= 0, so the worst ones are also pushed
        # uphill by a local search on the sphere before the level is accepted.
        rates = lyapunov_rate(params, gains, P, to_state(c, w)) / c
        for k in np.argsort(rates)[::-1][:n_refine]:
            if rates[k] >= 0.0:
                return to_state(c, w[k])[0]
            res = minimize(lambda v: -float(lyapunov_rate(params, gains, P, to_state(
                c, v / np.linalg.norm(v)))[0]) / c, w[k], method="Nelder-Mead",
                options={"maxiter": 600, "xatol": 1e-6, "fatol": 1e-9})
            if -res.fun >= 0.0:
                return to_state(c, res.x / np.linalg.norm(res.x))[0]
        return None

    level, bad_state, bad_level = 0.0, None, None
    for c in levels:
        found = violation(float(c))
        if found is not None:
            bad_state, bad_level = found, float(c)
            break
        level = float(c)
    if bad_level is not None and level > 0.0:
        for _ in range(n_bisect):
            mid = float(np.sqrt(level * bad_level))
            found = violation(mid)
            if found is None:
                level = mid
            else:
                bad_state, bad_level = found, mid
    violation_state = bad_state
    max_error = float(np.sqrt(level * np.linalg.inv(P)[0, 0]))
    return RegionOfAttraction(level, violation_state, max_error, n_directions)


def check_by_simulation(
    params: PlantParams,
    gains: GainsLike,
    certificate: LyapunovCertificate,
    roa: RegionOfAttraction,
    *,
    n_inside: int = 3,
    t_final: float = 30.0,
    seed: int = 1,
) -> dict[str, object]:
    """Simulate eq. (18) from states on ``V = 0.9 c`` and from ``1.1 ×`` the violating state.

    Returns a dict: ``inside_monotone`` (V never increased, list of bool), ``inside_ratio``
    (``V(t_final)/V(0)``), ``outside_initial_rate`` (``V̇/V`` at the outside state [1/s]),
    ``outside_ratio`` (``V(t_final)/V(0)`` from it; the estimate is conservative, so this may
    still be below 1).
    """
    rng = np.random.default_rng(seed)
    w = rng.standard_normal((n_inside, 6))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    starts = ellipsoid_points(certificate.P, certificate.scale, 0.9 * roa.level, w)
    monotone, ratios = [], []
    for x0 in starts:
        tr = simulate_nonlinear(params, gains, x0, t_final, n_samples=601)
        V = certificate.V(tr.x)
        monotone.append(bool(np.all(np.diff(V) <= 1e-9 * V[0])))
        ratios.append(float(V[-1] / V[0]))
    out: dict[str, object] = {"inside_monotone": monotone, "inside_ratio": ratios}
    if roa.first_violation is not None:
        x0 = 1.1 * roa.first_violation
        V0 = float(certificate.V(x0))
        out["outside_initial_rate"] = float(lyapunov_rate(params, gains, certificate.P, x0) / V0)
        tr = simulate_nonlinear(params, gains, x0, t_final, n_samples=601)
        out["outside_ratio"] = float(certificate.V(tr.x[-1]) / V0)
    return out
