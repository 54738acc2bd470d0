r"""A stability certificate for any controller behind ``predict()``, as the paper gives its PD.

The paper linearises its switched loop (18) at the target, checks that both modes (22) are
Hurwitz and finds a common quadratic Lyapunov function (eqs. 20-21, 25). :func:`certify` does
the same for the *sampled* loop of any policy, with one code path for the PD, the LQR and the
learned agents:

1. **Equilibrium** ``x*`` of the discrete closed loop ``F`` (:mod:`mt_gym.analysis.equilibrium`).
2. **Linearisation**: its linear modes ``A_i`` at ``x*``, two for a controller that acts through
   the signed excitation ``w = u1 - u2`` (one per side of the switch, as in eq. (22)), else one
   (:mod:`mt_gym.analysis.equilibrium`).
3. **Stability.** The spectral radius of each mode, and a common quadratic Lyapunov function
   ``V = (x - x*)ᵀP(x - x*)`` with ``A_iᵀPA_i ≺ ρ²P`` (balanced LMI, ``ρ`` minimised by
   bisection, :func:`mt_gym.analysis.lyapunov.common_discrete_lyapunov`), verified afterwards
   with plain eigenvalues (:func:`mt_gym.analysis.lyapunov.verify_lyapunov`).
4. **Region of attraction**, a Monte-Carlo estimate with a counterexample search
   (:mod:`mt_gym.analysis.attraction_discrete`).

What is proved is only item 3, for the linearisation at ``x*``: every mode is Schur and the
verified ``P`` gives ``V(A_i x) <= e^{-2γh} V(x)`` for both, so ``x*`` is locally exponentially
stable for the switched linear loop with decay ``γ``. Items 1, 2 (the derivatives and the root)
are numerical to round-off, and 4 is a Monte-Carlo estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..checks import require_positive
from ..plant import PlantParams
from ..task import TerminationLimits, observation_scale
from .attraction_discrete import MonteCarloRegion, monte_carlo_region
from .equilibrium import (
    EQUILIBRIUM_TOLERANCE,
    GRADIENT_AGREEMENT,
    MEMORY_REASON,
    SETTLE_FROM,
    SETTLE_TIME,
    SMOOTH,
    SWITCH_TOLERANCE,
    Array,
    GradientFn,
    closed_loop_map,
    find_equilibrium,
    linear_modes,
    raw_excitations,
    switching_structure,
)
from .lyapunov import LyapunovCertificate, common_discrete_lyapunov

__all__ = ["Certificate", "certify"]


@dataclass(frozen=True)
class Certificate:
    """The stability certificate of one controller (module docstring), and why not if not.

    What :func:`certify` returns: the checks that were reached, in order (an equilibrium,
    its modes, a common Lyapunov function, a region of attraction), and :attr:`reason` at the
    first that fails.

    Attributes
    ----------
    name : str
        The controller's name in the report.
    control_dt : float
        Control period ``h`` [s] of the sampled loop.
    structure : str
        ``"signed"`` or ``"smooth"`` (:data:`~mt_gym.analysis.equilibrium.SIGNED`,
        :data:`~mt_gym.analysis.equilibrium.SMOOTH`).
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
    region : MonteCarloRegion or None
        The Monte-Carlo region of attraction (only for a verified :attr:`lyapunov`).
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
    region: MonteCarloRegion | None = None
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
        the Monte-Carlo region is named by the rest starts it holds (none, or up to ``E``)."""
        if not self.certified:
            return "not proved"
        if self.region is None:
            return "linearisation proved, region not estimated"
        if self.region.rest_error <= 0.0:
            return "linearisation proved, Monte-Carlo region holds no rest start"
        return (f"linearisation proved, Monte-Carlo region holds rest starts up to "
                f"{self.region.rest_error * 1e3:.3g} mm off target")

    def statement(self) -> str:
        """What is proved and what is only estimated, in words."""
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
            text += (f" MONTE-CARLO only (no proof): with the verified P of decay "
                     f"{self.region_lyapunov.certified_decay_rate:.4g} 1/s, V decreased along "
                     f"the nonlinear loop at every state checked ({r.n_evaluated} steps) of "
                     f"V <= {r.level:.4g}, {held}.")
        return text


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
        One whose ``remembers`` is true (an agent that observes its last excitations) gets
        no certificate: its reason says why.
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
        Also estimate the region of attraction (:func:`monte_carlo_region`).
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
    control_dt = require_positive("certify: control_dt", control_dt)
    if getattr(controller, "remembers", False):
        nothing = (math.nan, math.nan)
        return Certificate(name=name, control_dt=control_dt, structure="", signal=math.nan,
                           equilibrium=np.full(6, math.nan), equilibrium_residual=math.nan,
                           settled=nothing,
                           reason=f"{MEMORY_REASON} (a memory): its closed loop is not a map "
                                  "of the plant's state alone, which is what this "
                                  "certificate covers")
    params = params or getattr(controller, "params", None) or PlantParams()
    limits = limits or TerminationLimits()
    scale = observation_scale(params)
    rng = np.random.default_rng(seed)
    target = np.zeros(6)
    F = closed_loop_map(controller, params, control_dt, limits)
    structure = switching_structure(controller, target, scale, rng)

    def jac(x: Array) -> Array:
        modes, _, _ = linear_modes(controller, x, structure, params, control_dt, None, rel_step)
        w = np.subtract(*raw_excitations(controller, x, scale)[0])
        return modes[0] if w >= 0.0 or len(modes) == 1 else modes[1]

    start = np.array([settle_from, 0.0, 0.0, 0.0, 0.0, 0.0])
    x_star, residual, settled = find_equilibrium(F, jac, start, target, scale,
                                             math.ceil(settle_time / control_dt), params, limits)
    # each finding so far (typed fields, not a dict of objects); every return adds its reason
    base = Certificate(name=name, control_dt=control_dt, structure=structure, equilibrium=x_star,
                       equilibrium_residual=residual, signal=math.nan, settled=settled)
    if not np.all(np.isfinite(x_star)) or residual > EQUILIBRIUM_TOLERANCE:
        return replace(base, reason=f"no equilibrium found near the target (residual "
                                    f"{residual:.2e} in observation units)")
    u_star = np.clip(raw_excitations(controller, x_star, scale)[0], 0.0, 1.0)
    base = replace(base, signal=float(u_star[0] - u_star[1]))
    if structure == SMOOTH and np.any((u_star <= SWITCH_TOLERANCE) | (u_star >= 1 - SWITCH_TOLERANCE)):
        return replace(base, reason="an excitation is at its bound at the equilibrium and "
                                    "the controller co-activates: its switching is not the "
                                    "signed split, which is the one supported")
    modes, method, discrepancy = linear_modes(controller, x_star, structure, params, control_dt,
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
    best: tuple[MonteCarloRegion, LyapunovCertificate] | None = None
    for decay in (None, 0.5 * lyap.certified_decay_rate, 0.0):
        cand = lyap if decay is None else common_discrete_lyapunov(modes, control_dt, decay=decay)
        if not cand.verified:
            continue
        roa = monte_carlo_region(F, x_star, cand, params, limits, n_directions=n_directions,
                             seed=seed)
        if best is None or roa.rest_error > best[0].rest_error:
            best = (roa, cand)
    assert best is not None  # lyap itself is verified
    return replace(base, lyapunov=lyap, region=best[0], region_lyapunov=best[1])
