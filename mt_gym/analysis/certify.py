r"""A stability certificate for any controller behind ``predict()``, as the paper gives its PD.

The paper linearises its switched loop (18) at the target, checks that both modes (22) are
Hurwitz and finds a common quadratic Lyapunov function (eqs. 20-21, 25). :func:`certify` does
the same for the *sampled* loop of any policy, with one code path for the PD, the LQR and the
learned agents:

1. **Equilibrium.** The discrete closed loop ``F(x) = Φ_h(x, u(x))`` (exact zero-order-hold
   step :class:`mt_gym.plant.ExactStep`, ``u(x)`` the controller's ``predict`` on the scaled
   observation of ``x``) is simulated from rest 1 mm off the target (the edge of the
   benchmark's success band; from the target itself a loop may rest on an unstable
   equilibrium for want of a perturbation), and ``F(x) = x`` is then solved
   from there (or from the target, if the simulation leaves the task's region) by
   :func:`scipy.optimize.root`. With ``u = 0`` eq. (14) rests anywhere along ``x̃1`` (its zero
   eigenvalue), so a policy may hold the mass off target; the offset ``x̃1*`` is reported.
2. **Linearisation.** ``∂F/∂x = Φ_x + Φ_u ∂u/∂x`` at ``x*``. The step is affine in ``x`` for
   fixed ``u``, so ``Φ_x`` is exact (differences of the step at unit states); ``Φ_u`` and the
   policy's derivative are central differences (the policy's through its observation scaling,
   normalisation and action map, i.e. through ``predict``), or the policy's gradient from a
   caller-supplied function (torch autograd for agents), checked against the differences.
   A controller that never co-activates acts through the signed excitation ``w = u1 - u2``
   (``u1 = max(w, 0)``, ``u2 = max(-w, 0)``: the agents' action map, the LQR's split and
   eqs. (16)-(17) with ``w = tanh(PD)``). Its equilibrium lies on the switch ``w = 0`` (rest
   needs ``F1 = F2``, hence ``a1 = a2`` and, without co-activation, ``u = 0``), so there are two
   linear modes, one per side, as in eq. (22):

   .. math:: A_1 = \Phi_x + \Phi_{u,1} \nabla w, \qquad A_2 = \Phi_x - \Phi_{u,2} \nabla w.

3. **Stability.** The spectral radius of each mode, and a common quadratic Lyapunov function
   ``V = (x - x*)ᵀP(x - x*)`` with ``A_iᵀPA_i ≺ ρ²P`` (balanced LMI, ``ρ`` minimised by
   bisection, :func:`mt_gym.analysis.lyapunov.common_discrete_lyapunov`), verified afterwards
   with plain eigenvalues (:func:`mt_gym.analysis.lyapunov.verify_lyapunov`).
4. **Region of attraction (sampled).** The largest level ``c`` such that ``V(F(x)) < V(x)`` at
   every sampled physical state (activations in [0, 1]) of ``{0 < V <= c}``, with the real
   policy (its clipped float32 observations and actions), the exact plant and excitations
   clipped to [0, 1]; sampled on level sets and inside them, bisected, and then attacked by a
   local search for a counterexample (a batched evolution strategy from many starts, then
   Nelder-Mead). It is an estimate, not a proof.

What is proved is only item 3, for the linearisation at ``x*``: every mode is Schur and the
verified ``P`` gives ``V(A_i x) <= e^{-2γh} V(x)`` for both, so ``x*`` is locally exponentially
stable for the switched linear loop with decay ``γ``. Items 1, 2 (the derivatives and the root)
are numerical to round-off, and 4 is sampled.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize, root

from ..plant import PlantParams, exact_step
from ..task import TerminationLimits, observation_bounds, observation_scale, to_observation
from .attraction import ellipsoid_points
from .lyapunov import LyapunovCertificate, common_discrete_lyapunov

__all__ = ["Certificate", "SampledRegion", "certify", "closed_loop_map", "counterexample_search",
           "sampled_region"]

#: Switching structures: ``signed`` (two modes, one per side of ``w = u1 - u2 = 0``) and
#: ``smooth`` (one mode: ``u`` differentiable at the equilibrium).
SIGNED, SMOOTH = "signed", "smooth"
#: Largest ``|w(x*)|`` counted as on the switch: the float32 policies' rounding, far below any
#: excitation that moves the plant.
SWITCH_TOLERANCE = 1e-6
#: Simulated time [s] and start error at rest [m] of the simulation that seeds the root solve.
SETTLE_TIME, SETTLE_FROM = 10.0, 1e-3
#: Largest ``max |F(x*) - x*| / scale`` accepted as an equilibrium: a hundred times the float32
#: policies' rounding.
EQUILIBRIUM_TOLERANCE = 1e-5
#: Largest relative disagreement (max norm, observation units) of a supplied gradient with
#: central differences at the default ``rel_step``, beyond which the linearisation is not
#: proved. The central difference of a step ``h`` (``rel_step = 1e-3`` of each observation's
#: scale) errs by truncation, ``h² |∂³w| / 6``, about 2e-7 of ``|∂w|`` for a network whose
#: observation-unit curvature is of order one, and by the float32 rounding of the policy's
#: output, about ``ε32 s / h`` with ``ε32 = 6e-8`` and ``s`` the size of the network's
#: hidden terms: a few 1e-5 of the gradient (the shipped tanh-network agents agree to 1e-5
#: to 9e-5). A larger disagreement means that the policy is not differentiable within
#: ``±h`` of ``x*`` (a ReLU kink) or that the supplied gradient is wrong; in either case the
#: modes are not those of the loop.
GRADIENT_AGREEMENT = 1e-4

Array = NDArray[np.float64]
GradientFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]


@dataclass(frozen=True)
class SampledRegion:
    """The sampled region-of-attraction estimate of :func:`sampled_region` (not a proof).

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


@dataclass(frozen=True)
class Certificate:
    """The stability certificate of one controller (module docstring), and why not if not.

    Attributes
    ----------
    name : str
    control_dt : float
        Control period ``h`` [s] of the sampled loop.
    structure : str
        ``"signed"`` or ``"smooth"`` (:data:`SIGNED`, :data:`SMOOTH`).
    equilibrium : ndarray, shape (6,)
        ``x*`` with ``F(x*) = x*`` [SI units], or NaN if none was found.
    equilibrium_residual : float
        ``max |F(x*) - x*| / scale`` [-] (observation units).
    settled : tuple of float
        Range of ``x̃1`` [m] over the last tenth of the simulation from rest at ``settle_from``
        (NaN if it left the task's region): a point where the loop rests, an interval where it
        oscillates.
    signal : float
        ``w(x*) = u1 - u2`` at the equilibrium [-].
    modes : tuple of ndarray, shape (6, 6)
        The discrete linear modes ``A_i`` (two for ``signed`` on the switch, else one).
    spectral_radii : tuple of float
        ``ρ(A_i)`` [-].
    gradient_method : str
        How ``∂u/∂x`` was obtained (``"central differences"`` or the supplied gradient's
        name with its agreement).
    gradient_discrepancy : float
        Relative disagreement of the supplied gradient with central differences (``nan``
        when none was supplied).
    lyapunov : LyapunovCertificate or None
        The common quadratic function of the modes with the largest certified decay (``dt``
        set), verified or not.
    region : SampledRegion or None
        The sampled region of attraction (only for a verified :attr:`lyapunov`).
    region_lyapunov : LyapunovCertificate or None
        The verified function whose level set :attr:`region` is: the fastest one makes ``P``
        ill-conditioned (its ellipsoids are thin along ``x̃1``), so the region is estimated for
        it and for the LMI's ``P`` at half that decay and at zero decay, and the largest
        region in rest error is kept.
    reason : str
        Why the certificate cannot be given (``""`` when :attr:`certified`).
    """

    name: str
    control_dt: float
    structure: str
    equilibrium: Array
    equilibrium_residual: float
    signal: float
    settled: tuple[float, float]
    modes: tuple[Array, ...] = ()
    spectral_radii: tuple[float, ...] = ()
    gradient_method: str = ""
    gradient_discrepancy: float = math.nan
    lyapunov: LyapunovCertificate | None = None
    region: SampledRegion | None = None
    region_lyapunov: LyapunovCertificate | None = None
    reason: str = ""

    @property
    def offset(self) -> float:
        """``x̃1*`` [m]: how far from the target the controller rests."""
        return float(self.equilibrium[0])

    @property
    def stable(self) -> bool:
        """Every linear mode is Schur (spectral radius below 1)."""
        return bool(self.spectral_radii) and max(self.spectral_radii) < 1.0

    @property
    def certified(self) -> bool:
        """A verified common quadratic Lyapunov function of the modes exists: the
        linearisation about ``x*`` is proved stable (nothing about the region)."""
        return not self.reason and self.lyapunov is not None and self.lyapunov.verified

    @property
    def decay_rate(self) -> float:
        """Certified decay rate ``γ`` [1/s] of ``|x - x*|`` (``nan`` when not certified)."""
        lyap = self.lyapunov  # not None when certified
        return lyap.certified_decay_rate if lyap is not None and self.certified else math.nan

    @property
    def status(self) -> str:
        """What holds, in a few words: the proof covers only the linearisation about ``x*``;
        the sampled region is named by the rest starts it holds (none, or up to ``E``)."""
        if not self.certified:
            return "not proved"
        if self.region is None:
            return "linearisation proved, region not sampled"
        if self.region.rest_error <= 0.0:
            return "linearisation proved, sampled region holds no rest start"
        return (f"linearisation proved, sampled region holds rest starts up to "
                f"{self.region.rest_error * 1e3:.3g} mm off target")

    def statement(self) -> str:
        """What is proved and what is only sampled, in words."""
        if not self.certified:
            return f"{self.name}: no proof: {self.reason}"
        text = (f"{self.name}: LINEARISATION PROVED (eigenvalue-verified): the "
                f"{len(self.modes)} computed linear mode(s) of the sampled loop at h = "
                f"{self.control_dt:g} s about its equilibrium x*, x̃1* = "
                f"{self.offset * 1e3:.4f} mm from the target, are Schur (ρ = "
                f"{', '.join(f'{r:.6f}' for r in self.spectral_radii)}) and share V = "
                f"(x - x*)ᵀP(x - x*) with V(A_i x) <= e^(-2γh) V(x), γ = "
                f"{self.decay_rate:.4g} 1/s: the switched linearisation is exponentially "
                f"stable under any switching (gradient: {self.gradient_method}).")
        if self.region is not None and self.region_lyapunov is not None:
            r = self.region
            held = (f"which holds rest starts |x̃1(0)| <= {r.rest_error * 1e3:.4g} mm"
                    if r.rest_error > 0.0 else
                    f"which holds no rest start (about x*, rest starts within "
                    f"{r.rest_radius * 1e3:.3g} mm of x̃1*, which is farther from the target)")
            text += (f" SAMPLED only (no proof): with the verified P of decay "
                     f"{self.region_lyapunov.certified_decay_rate:.4g} 1/s, V decreased along "
                     f"the nonlinear loop at every state checked ({r.n_evaluated} steps) of "
                     f"V <= {r.level:.4g}, {held}.")
        return text


def closed_loop_map(
    controller: Any,
    params: PlantParams,
    control_dt: float,
    limits: TerminationLimits | None = None,
) -> Callable[[ArrayLike], Array]:
    """``F(x) = Φ_h(x, clip(u(x), 0, 1))``: one env step of ``controller``, batched (..., 6).

    ``u(x)`` is ``controller.predict`` on the env's observation of ``x`` (scaled, clipped into
    the observation space, float32: :func:`mt_gym.task.to_observation`).
    """
    stepper = exact_step(params, float(control_dt))
    scale = observation_scale(params)
    high = observation_bounds(limits or TerminationLimits())

    def F(x: ArrayLike) -> Array:
        x = np.asarray(x, dtype=np.float64)
        u, _ = controller.predict(to_observation(x, scale, high), deterministic=True)
        return stepper(x, np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0))

    return F


def _raw_excitations(controller: Any, x: Array, scale: Array) -> Array:
    # Unclipped observations: at the activation bound a = 0 a central difference must see the
    # policy's smooth extension (its one-sided derivative from a >= 0), not the clip.
    u, _ = controller.predict((np.atleast_2d(x) / scale).astype(np.float32), deterministic=True)
    return np.asarray(u, dtype=np.float64).reshape(-1, 2)


def _central_differences(fn: Callable[[Array], Array], x: Array, steps: Array) -> Array:
    """``∂fn/∂x`` (rows of fn's output, columns of x) by central differences, one batch."""
    n = x.size
    E = np.diag(steps)
    out = fn(np.vstack((x + E, x - E)))
    return ((out[:n] - out[n:]) / (2.0 * steps[:, None])).T


def _modes(controller: Any, x: Array, structure: str, params: PlantParams, control_dt: float,
           gradient: GradientFn | None, rel_step: float,
           ) -> tuple[list[Array], str, float]:
    """Linear modes at ``x`` (module docstring, item 2), the gradient's source and discrepancy."""
    stepper = exact_step(params, control_dt)
    scale = observation_scale(params)
    u = np.clip(_raw_excitations(controller, x, scale)[0], 0.0, 1.0)
    # Affine in x for fixed u: the unit-state differences are the exact Jacobian.
    base = stepper(np.zeros(6), u)
    Phi_x = (stepper(np.eye(6), u) - base).T
    du = 1e-6
    Phi_u = _central_differences(lambda U: stepper(np.broadcast_to(x, (len(U), 6)), U), u,
                                 np.full(2, du))
    steps = rel_step * scale
    method, discrepancy = "central differences", math.nan
    if structure == SIGNED:
        grad = _central_differences(
            lambda X: (lambda U: U[:, :1] - U[:, 1:])(_raw_excitations(controller, X, scale)),
            x, steps)[0]
        if gradient is not None:
            exact = np.asarray(gradient((x / scale).astype(np.float32)), dtype=np.float64) / scale
            # compared in observation units, where all entries are commensurate
            discrepancy = float(np.abs((exact - grad) * scale).max()
                                / max(np.abs(exact * scale).max(), 1e-300))
            method = f"{getattr(gradient, '__name__', 'supplied gradient')} " \
                     f"(central differences agree to {discrepancy:.1e})"
            grad = exact
        w = u[0] - u[1]
        if abs(w) <= SWITCH_TOLERANCE:
            modes = [Phi_x + np.outer(Phi_u[:, 0], grad), Phi_x - np.outer(Phi_u[:, 1], grad)]
        else:
            side = 0 if w > 0 else 1
            modes = [Phi_x + (1 - 2 * side) * np.outer(Phi_u[:, side], grad)]
        return modes, method, discrepancy
    Ju = _central_differences(lambda X: _raw_excitations(controller, X, scale), x, steps)
    return [Phi_x + Phi_u @ Ju], method, discrepancy


def _structure(controller: Any, x: Array, scale: Array, rng: np.random.Generator) -> str:
    """``signed`` if the controller never co-activates near ``x`` (nor at it)."""
    cloud = x + scale * rng.normal(0.0, 0.05, (256, 6))
    cloud[:, 4:] = np.abs(cloud[:, 4:])
    u = _raw_excitations(controller, np.vstack((x, cloud)), scale)
    return SIGNED if np.all(u[:, 0] * u[:, 1] == 0.0) else SMOOTH


def _equilibrium(F: Callable[[ArrayLike], Array], jac: Callable[[Array], Array],
                 start: Array, target: Array, scale: Array, n_steps: int, params: PlantParams,
                 limits: TerminationLimits, n_newton: int = 8,
                 ) -> tuple[Array, float, tuple[float, float]]:
    """Fixed point of ``F`` (module docstring, item 1), its residual in observation units and
    the range of ``x̃1`` over the last tenth of the simulation (NaN if it left the task)."""
    from ..task import is_terminated

    x = start.copy()
    tail: list[float] = []
    for k in range(n_steps):
        nxt = F(x)
        if not np.all(np.isfinite(nxt)) or is_terminated(nxt, params, limits):
            tail = [math.nan]
            break
        x = nxt
        if k >= n_steps - max(1, n_steps // 10):
            tail.append(float(x[0]))
    best, best_res = np.full(6, np.nan), math.inf
    for guess in (x, target):
        def G(y: Array) -> tuple[Array, Array]:
            xs = y * scale
            return (F(xs) - xs) / scale, (jac(xs) - np.eye(6)) * scale[None, :] / scale[:, None]

        y = root(G, guess / scale, jac=True, method="hybr", options={"xtol": 1e-13}).x
        # hybr can stall at the switch; Newton steps on the active mode finish the job (to the
        # float32 policies' rounding, about 1e-7 in observation units).
        for _ in range(n_newton):
            if not np.all(np.isfinite(y)):
                break
            g, J = G(y)
            res = float(np.abs(g).max())
            if res < best_res:
                best, best_res = y * scale, res
            try:
                y = y - np.linalg.solve(J, g)
            except np.linalg.LinAlgError:  # a singular Jacobian (a mode's fixed-point set)
                break
        if best_res < 1e-9:
            break
    return best, best_res, (min(tail), max(tail))


def _rest_interval(P: Array, x_star: Array, level: float) -> tuple[float, float]:
    """``(E, r)`` of :class:`SampledRegion`: the rest starts ``(e, 0, ..., 0)`` in ``V <= c``."""
    # V along them: P11 e² - 2 e (P x*)_1 + x*ᵀPx* = c, an interval [lo, hi] of e.
    a, b, c = P[0, 0], -2.0 * (P @ x_star)[0], float(x_star @ P @ x_star) - level
    disc = b * b - 4.0 * a * c
    if level <= 0.0 or disc <= 0.0:
        return 0.0, 0.0
    lo, hi = (-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)
    return float(max(0.0, min(-lo, hi))), float(0.5 * (hi - lo))


class _LevelSets:
    """Sampling and searching the level sets of ``V = (x - x*)ᵀP(x - x*)`` for states where
    the closed loop ``F`` does not decrease it (:func:`sampled_region`)."""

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
        not rounding, to decide (:func:`sampled_region`)."""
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
    search of :func:`sampled_region` alone: ``(state, V(F(x)) / V(x))``, or ``None``."""
    scale = observation_scale(params)
    unit = float(np.min(scale**2 / np.diag(np.linalg.inv(lyapunov.P))))
    sets = _LevelSets(F, x_star, lyapunov, scale, unit * unchecked_extent**2, unchecked_extent,
                      n_directions, np.random.default_rng(seed))
    return sets.search(float(level), n_starts, n_iterations)


def sampled_region(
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
) -> SampledRegion:
    """Largest sampled level of ``V`` on which ``F`` decreases it (module docstring, item 4).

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
    SampledRegion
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
    rest = _rest_interval(P, x_star, level)
    return SampledRegion(
        level=level,
        rest_error=rest[0],
        rest_radius=rest[1],
        max_error=float(math.sqrt(level * P_inv_diag[0])),
        counterexample=None if found is None else found[0],
        counterexample_ratio=math.nan if found is None else found[1],
        cap=cap,
        n_evaluated=sets.count,
    )


def certify(
    controller: Any,
    *,
    control_dt: float | None = None,
    params: PlantParams | None = None,
    name: str = "controller",
    gradient: GradientFn | None = None,
    region: bool = True,
    limits: TerminationLimits | None = None,
    settle_time: float = SETTLE_TIME,
    settle_from: float = SETTLE_FROM,
    rel_step: float = 1e-3,
    n_directions: int = 2000,
    seed: int = 0,
) -> Certificate:
    """Certify the sampled closed loop of ``controller`` about its equilibrium ``x*``, which may
    lie off the target (module docstring).

    Parameters
    ----------
    controller : object with ``predict``
        Maps env observations (batched, float32) to excitations in [0, 1]² (SB3's protocol).
    control_dt : float, optional
        Control period [s]; by default ``controller.control_dt``.
    params : PlantParams, optional
        The plant (and observation scaling); by default ``controller.params`` or the paper's.
    name : str
        Label of the certificate.
    gradient : callable, optional
        ``obs (6,) float32 -> ∂w/∂obs (6,)``, the exact gradient of the signed excitation
        ``w = u1 - u2`` in observation units (torch autograd for an agent); used instead of
        central differences after checking they agree to :data:`GRADIENT_AGREEMENT` (a larger
        disagreement gives no proof).
    region : bool
        Also estimate the sampled region of attraction (:func:`sampled_region`).
    limits : TerminationLimits, optional
        The task's limits (observation clipping, non-terminal region).
    settle_time : float
        Simulated time [s] before the root solve.
    settle_from : float
        Start error [m] of that simulation, from rest.
    rel_step : float
        Central-difference step, a fraction of each state's observation scale [-].
    n_directions : int
        States sampled on (and inside) each level set.
    seed : int
        Seed of the sampling.

    Returns
    -------
    Certificate

    Raises
    ------
    ValueError
        If no control period is given and the controller declares none.
    """
    if control_dt is None:
        control_dt = getattr(controller, "control_dt", None)
        if control_dt is None:
            raise ValueError("certify: control_dt is required for a controller without a "
                             "control_dt attribute (pass control_dt=seconds)")
    control_dt = float(control_dt)
    if not math.isfinite(control_dt) or control_dt <= 0.0:
        raise ValueError(f"certify: control_dt must be positive and finite, got {control_dt!r}")
    params = params or getattr(controller, "params", None) or PlantParams()
    limits = limits or TerminationLimits()
    scale = observation_scale(params)
    rng = np.random.default_rng(seed)
    target = np.zeros(6)
    F = closed_loop_map(controller, params, control_dt, limits)
    structure = _structure(controller, target, scale, rng)

    def jac(x: Array) -> Array:
        modes, _, _ = _modes(controller, x, structure, params, control_dt, None, rel_step)
        w = np.subtract(*_raw_excitations(controller, x, scale)[0])
        return modes[0] if w >= 0.0 or len(modes) == 1 else modes[1]

    start = np.array([settle_from, 0.0, 0.0, 0.0, 0.0, 0.0])
    x_star, residual, settled = _equilibrium(F, jac, start, target, scale,
                                             math.ceil(settle_time / control_dt), params, limits)
    # each finding so far (typed fields, not a dict of objects); every return adds its reason
    base = Certificate(name=name, control_dt=control_dt, structure=structure, equilibrium=x_star,
                       equilibrium_residual=residual, signal=math.nan, settled=settled)
    if not np.all(np.isfinite(x_star)) or residual > EQUILIBRIUM_TOLERANCE:
        return replace(base, reason=f"no equilibrium found near the target (residual "
                                    f"{residual:.2e} in observation units)")
    u_star = np.clip(_raw_excitations(controller, x_star, scale)[0], 0.0, 1.0)
    base = replace(base, signal=float(u_star[0] - u_star[1]))
    if structure == SMOOTH and np.any((u_star <= SWITCH_TOLERANCE) | (u_star >= 1 - SWITCH_TOLERANCE)):
        return replace(base, reason="an excitation is at its bound at the equilibrium and "
                                    "the controller co-activates: its switching is not the "
                                    "signed split, which is the one supported")
    modes, method, discrepancy = _modes(controller, x_star, structure, params, control_dt,
                                        gradient, rel_step)
    radii = tuple(float(np.abs(np.linalg.eigvals(A)).max()) for A in modes)
    base = replace(base, modes=tuple(modes), spectral_radii=radii, gradient_method=method,
                   gradient_discrepancy=discrepancy)
    if not discrepancy <= GRADIENT_AGREEMENT and gradient is not None:
        return replace(base, reason=f"the supplied gradient and central differences "
                                    f"disagree by {discrepancy:.2e} (more than "
                                    f"{GRADIENT_AGREEMENT:.0e}): the policy is not "
                                    f"differentiable within the difference step of x*, "
                                    f"so its linear modes are not determined")
    if max(radii) >= 1.0:
        worst = int(np.argmax(radii))
        lo, hi = settled
        after = ("it leaves the task's region" if not math.isfinite(lo) else
                 f"it rests at x̃1 = {lo * 1e3:.4g} mm" if hi - lo <= 1e-9 else
                 f"it oscillates in x̃1 in [{lo * 1e3:.4g}, {hi * 1e3:.4g}] mm")
        return replace(base, reason=f"the equilibrium at x̃1* = {x_star[0] * 1e3:.4f} mm "
                           f"is unstable (mode {worst + 1}: spectral radius {radii[worst]:.6g} "
                           f">= 1); simulated from rest at x̃1 = {settle_from * 1e3:g} mm, {after}")
    lyap = common_discrete_lyapunov(modes, control_dt)
    if not lyap.verified:
        return replace(base, lyapunov=lyap, reason="the modes are Schur, but no common "
                           f"quadratic Lyapunov function was found: the discrete LMI is "
                           f"{lyap.solver_status} (the switched loop may still be stable; "
                           "a quadratic V cannot show it)")
    if not region:
        return replace(base, lyapunov=lyap)
    best: tuple[SampledRegion, LyapunovCertificate] | None = None
    for decay in (None, 0.5 * lyap.certified_decay_rate, 0.0):
        cand = lyap if decay is None else common_discrete_lyapunov(modes, control_dt, decay=decay)
        if not cand.verified:
            continue
        roa = sampled_region(F, x_star, cand, params, limits, n_directions=n_directions,
                             seed=seed)
        if best is None or roa.rest_error > best[0].rest_error:
            best = (roa, cand)
    assert best is not None  # lyap itself is verified
    return replace(base, lyapunov=lyap, region=best[0], region_lyapunov=best[1])
