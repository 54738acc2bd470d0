r"""A Monte-Carlo estimate of the region of attraction of a policy's sampled closed loop, the
last step of its stability certificate (:mod:`mt_gym.analysis.certificate`); the continuous
loop's estimate for the paper's PD is :mod:`mt_gym.analysis.attraction`.

The largest level ``c`` such that ``V(F(x)) < V(x)`` at every sampled physical state
(activations in [0, 1]) of ``{0 < V <= c}``, with the real policy (its clipped float32
observations and actions), the exact plant and excitations clipped to [0, 1]; sampled on level
sets and inside them, bisected, and then attacked by a local search for a counterexample (a
batched evolution strategy from many starts, then Nelder-Mead). It is an estimate, not a proof.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from ..plant import PlantParams
from ..task import TerminationLimits, observation_scale
from .attraction import ellipsoid_points
from .lyapunov import LyapunovCertificate

__all__ = ["MonteCarloRegion", "counterexample_search", "monte_carlo_region"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MonteCarloRegion:
    """The Monte-Carlo region-of-attraction estimate of :func:`monte_carlo_region` (not a proof).

    Attributes
    ----------
    level : float
        Largest level ``c`` of ``V`` on which no sampled or searched state had
        ``V(F(x)) >= V(x)`` [-]; 0 if even the smallest level tried failed.
    rest_error : float
        Largest ``E`` [m] such that every start at rest with ``|x̃1(0)| <= E`` lies in
        ``{V <= c}`` (0 if the target itself does not).
    rest_radius : float
        Largest ``r`` [m] such that every start at rest with ``|x̃1(0) - x̃1*| <= r`` lies in
        ``{V <= c}`` (about ``sqrt(c / P11)``).
    max_error : float
        Largest ``|x̃1 - x̃1*|`` [m] in ``{V <= c}``: ``sqrt(c (P^{-1})_{11})``.
    counterexample : ndarray, shape (6,) or None
        A physical state with ``V(F(x)) >= V(x)`` just above :attr:`level` (``None`` if the
        level stopped at :attr:`cap` instead).
    counterexample_ratio : float
        ``V(F(x)) / V(x)`` there (``nan`` without one).
    cap : float
        Largest level whose ellipsoid stays in the task's non-terminal region; the search
        stops there.
    n_evaluated : int
        Closed-loop steps evaluated (samples and search).
    """

    level: float
    rest_error: float
    rest_radius: float
    max_error: float
    counterexample: Array | None
    counterexample_ratio: float
    cap: float
    n_evaluated: int



def rest_interval(P: Array, x_star: Array, level: float) -> tuple[float, float]:
    """``(E, r)`` of :class:`MonteCarloRegion`: the rest starts ``(e, 0, ..., 0)`` in ``V <= c``."""
    # V along them: P11 e² - 2 e (P x*)_1 + x*ᵀPx* = c, an interval [lo, hi] of e.
    a, b, c = P[0, 0], -2.0 * (P @ x_star)[0], float(x_star @ P @ x_star) - level
    disc = b * b - 4.0 * a * c
    if level <= 0.0 or disc <= 0.0:
        return 0.0, 0.0
    lo, hi = (-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)
    return float(max(0.0, min(-lo, hi))), float(0.5 * (hi - lo))


class _LevelSets:
    """Sampling and searching the level sets of ``V = (x - x*)ᵀP(x - x*)`` for states where
    the closed loop ``F`` does not decrease it (:func:`monte_carlo_region`)."""

    def __init__(self, F: Callable[[ArrayLike], Array], x_star: Array,
                 lyapunov: LyapunovCertificate, scale: Array, floor: float,
                 unchecked_extent: float, n_directions: int, rng: np.random.Generator) -> None:
        self.F, self.x_star, self.P, self.D = F, x_star, lyapunov.P, lyapunov.scale
        self.scale, self.floor, self.unchecked_extent = scale, floor, unchecked_extent
        self.n_directions, self.rng, self.count = n_directions, rng, 0

    def V(self, X: Array) -> Array:
        d = X - self.x_star
        return np.einsum("...i,ij,...j->...", d, self.P, d)

    def ratios(self, X: Array) -> Array:
        """``V(F(x)) / V(x)``, infinite where the step is not finite."""
        self.count += len(X)
        with np.errstate(all="ignore"):
            v = self.V(X)
            r = self.V(self.F(X)) / v
        return np.where(np.isfinite(r), r, np.where(v > 0.0, np.inf, 0.0))

    def checked(self, X: Array) -> NDArray[np.bool_]:
        """Physical states (activations in [0, 1]) far enough from ``x*`` for the dynamics,
        not rounding, to decide (:func:`monte_carlo_region`)."""
        far = np.abs((X - self.x_star) / self.scale).max(axis=1) >= self.unchecked_extent
        return far & np.all((X[:, 4:] >= 0.0) & (X[:, 4:] <= 1.0), axis=1)

    def to_x(self, c: float, Y: Array) -> Array:
        """Unit-ball coordinates ``Y`` -> states in the shell ``floor <= V <= c``."""
        norm = np.linalg.norm(Y, axis=1, keepdims=True)
        radius = np.clip(norm, min(1.0, math.sqrt(self.floor / c)), 1.0)
        return ellipsoid_points(self.P, self.D, c, Y * radius / np.maximum(norm, 1e-300),
                                self.x_star)

    def sample(self, c: float) -> Array:
        """Up to ``n_directions`` checked states on ``V = c`` and as many inside."""
        n = self.n_directions
        w = self.rng.standard_normal((4 * n, 6))
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        inside = w * self.rng.uniform(0.0, 1.0, (len(w), 1)) ** (1.0 / 6.0)
        X = self.to_x(c, np.vstack((w, inside)))
        ok = self.checked(X)
        surface, solid = X[: len(w)][ok[: len(w)]], X[len(w):][ok[len(w):]]
        return np.vstack((surface[:n], solid[:n]))

    def violation(self, c: float) -> tuple[Array, float] | None:
        """The worst sampled state of ``{V <= c}`` if it does not decrease ``V``."""
        X = self.sample(c)
        if len(X) == 0:
            return None
        r = self.ratios(X)
        k = int(np.argmax(r))
        return (X[k], float(r[k])) if r[k] >= 1.0 else None

    def search(self, c: float, n_starts: int, n_iterations: int) -> tuple[Array, float] | None:
        """A state of ``{V <= c}`` with ``V(F(x)) >= V(x)`` found by local search, or None:
        a batched (1+1) evolution strategy from the ``n_starts`` worst sampled states, then
        Nelder-Mead from its two best."""
        X = self.sample(c)
        if len(X) == 0:
            return None
        r = self.ratios(X)
        L = np.linalg.cholesky(self.D[:, None] * self.P * self.D[None, :])
        worst = np.argsort(r)[::-1][:n_starts]
        Y = (L.T @ ((X[worst] - self.x_star) / self.D).T).T / math.sqrt(c)
        best = r[worst]
        sigma = np.full((len(Y), 1), 0.1)

        def score(Yc: Array) -> tuple[Array, Array]:
            Xc = self.to_x(c, Yc)
            ok = self.checked(Xc)
            out = np.full(len(Xc), -np.inf)
            if ok.any():
                out[ok] = self.ratios(Xc[ok])
            return Xc, out

        for _ in range(n_iterations):
            cand = Y + sigma * self.rng.standard_normal(Y.shape)
            Xc, rc = score(cand)
            k = int(np.argmax(rc))
            if rc[k] >= 1.0:
                return Xc[k], float(rc[k])
            better = rc > best
            Y[better], best[better] = cand[better], rc[better]
            sigma = np.where(better[:, None], sigma * 1.5, sigma * 0.9)

        class Found(Exception):
            pass

        def objective(y: Array) -> float:
            Xc, rc = score(y[None])
            if rc[0] >= 1.0:
                raise Found(Xc[0], float(rc[0]))
            return -float(rc[0]) if np.isfinite(rc[0]) else 1e3

        for k in np.argsort(best)[::-1][:2]:
            try:
                minimize(objective, Y[k], method="Nelder-Mead",
                         options={"maxiter": 300, "xatol": 1e-7, "fatol": 1e-10})
            except Found as hit:
                return hit.args[0], hit.args[1]
        return None


def counterexample_search(
    F: Callable[[ArrayLike], Array],
    x_star: Array,
    lyapunov: LyapunovCertificate,
    level: float,
    params: PlantParams,
    *,
    n_directions: int = 2000,
    n_starts: int = 32,
    n_iterations: int = 150,
    unchecked_extent: float = 1e-5,
    seed: int = 0,
) -> tuple[Array, float] | None:
    """A checked state of ``{V <= level}`` where ``F`` does not decrease ``V``, by the local
    search of :func:`monte_carlo_region` alone: ``(state, V(F(x)) / V(x))``, or ``None``."""
    scale = observation_scale(params)
    unit = float(np.min(scale**2 / np.diag(np.linalg.inv(lyapunov.P))))
    sets = _LevelSets(F, x_star, lyapunov, scale, unit * unchecked_extent**2, unchecked_extent,
                      n_directions, np.random.default_rng(seed))
    return sets.search(float(level), n_starts, n_iterations)


def monte_carlo_region(
    F: Callable[[ArrayLike], Array],
    x_star: Array,
    lyapunov: LyapunovCertificate,
    params: PlantParams,
    limits: TerminationLimits | None = None,
    *,
    n_directions: int = 2000,
    n_levels: int = 36,
    n_bisect: int = 8,
    n_starts: int = 32,
    n_iterations: int = 150,
    max_rounds: int = 12,
    shrink: float = 0.7,
    smallest_extent: float = 1e-4,
    unchecked_extent: float = 1e-5,
    seed: int = 0,
) -> MonteCarloRegion:
    """Largest level of ``V`` on which ``F`` decreased it at every state tried (module docstring).

    Sizes are measured by the extent ``max_j sqrt(c (P^{-1})_{jj}) / scale_j`` of the
    ellipsoid ``{V <= c}`` in observation units. Levels log-spaced from an extent of
    ``smallest_extent`` up to the task's non-terminal region are checked upwards, each on
    ``n_directions`` states on ``V = c`` and as many inside (only physical ones: activations in
    [0, 1]); the first failing level is bisected (in ``log c``). The accepted level is then
    attacked by a local search for a counterexample, maximising ``V(F(x)) / V(x)`` over the
    solid ellipsoid: a batched (1+1) evolution strategy from the ``n_starts`` worst states of
    a fresh sample, then Nelder-Mead from its two best. A counterexample at level ``v`` lowers
    the level to ``shrink · v`` and the search repeats, at most ``max_rounds`` times (level 0
    if none passes). States inside an extent of ``unchecked_extent`` are not checked: there
    the float32 rounding of observations and network outputs, not the dynamics, decides the
    sign of ``V(F(x)) - V(x)``; the linearisation's certificate speaks for them.

    Parameters
    ----------
    F : callable
        The closed loop, :func:`closed_loop_map`.
    x_star : ndarray, shape (6,)
    lyapunov : LyapunovCertificate
        Verified; ``V(x) = (x - x*)ᵀP(x - x*)``.
    params : PlantParams
    limits : TerminationLimits, optional
        The task's limits; the level is capped where the ellipsoid would leave them.

    Returns
    -------
    MonteCarloRegion
    """
    if not lyapunov.verified:
        raise ValueError("lyapunov must be verified to estimate a region of attraction")
    limits = limits or TerminationLimits()
    P = lyapunov.P
    P_inv_diag = np.diag(np.linalg.inv(P))
    scale = observation_scale(params)
    lo_err, hi_err = params.error_range
    room = np.array([min(x_star[0] - lo_err, hi_err - x_star[0]), limits.max_speed,
                     limits.max_force_ratio * params.muscle1.max_isometric_force - abs(x_star[2]),
                     limits.max_force_ratio * params.muscle2.max_isometric_force - abs(x_star[3])])
    cap = float(np.min(room**2 / P_inv_diag[:4]))
    unit = float(np.min(scale**2 / P_inv_diag))  # level of extent 1
    floor = unit * unchecked_extent**2
    sets = _LevelSets(F, x_star, lyapunov, scale, floor, unchecked_extent, n_directions,
                      np.random.default_rng(seed))
    V, violation = sets.V, sets.violation

    def search(c: float) -> tuple[Array, float] | None:
        return sets.search(c, n_starts, n_iterations)

    ladder = [c for c in unit * np.geomspace(smallest_extent, 2.0, n_levels) ** 2 if c < cap]
    ladder.append(cap)
    good, bad, found = 0.0, None, None
    for c in ladder:
        hit = violation(float(c))
        if hit is not None:
            bad, found = float(c), hit
            break
        good = float(c)
    if bad is not None and good > 0.0:
        for _ in range(n_bisect):
            mid = math.sqrt(good * bad)
            hit = violation(mid)
            if hit is None:
                good = mid
            else:
                bad, found = mid, hit
    for _ in range(max_rounds):
        hit = search(good) if good > 0.0 else None
        if hit is None:
            break
        # The search beat the sampling: the counterexample's level bounds the region.
        found, bad = hit, float(V(hit[0]))
        good = shrink * min(good, bad)
        if good < ladder[0]:
            good = 0.0
            break
    else:
        good = 0.0  # no level passed the search
    level = good
    rest = rest_interval(P, x_star, level)
    return MonteCarloRegion(
        level=level,
        rest_error=rest[0],
        rest_radius=rest[1],
        max_error=float(math.sqrt(level * P_inv_diag[0])),
        counterexample=None if found is None else found[0],
        counterexample_ratio=math.nan if found is None else found[1],
        cap=cap,
        n_evaluated=sets.count,
    )

