"""The paper's analysis in one call, :func:`reproduce`: every number and trajectory behind
``mt-gym reproduce``'s report and Figs. 4-7, returned as a :class:`Reproduction`. It writes
nothing; the report, the figures and the README block are written by
:mod:`mt_gym.cli.paper_report`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..controllers import SwitchedTanhPD
from ..plant import PlantParams
from .attraction import RegionOfAttraction, check_by_simulation, estimate_region_of_attraction
from .centimetres import CentimetreReading, centimetre_reading
from .design import (
    DecayRateMaximum,
    GainDesign,
    design_gains,
    hurwitz_kp_limit,
    maximise_decay_rate,
    position_compliance,
    ridge_point,
)
from .lyapunov import (
    LyapunovCertificate,
    common_lyapunov,
    max_certified_decay,
    paper_lyapunov_matrix,
    verify_lyapunov,
)
from .paper_p import PaperPGains, lyapunov_violation, paper_p_gains
from .root_locus import RootLocus, root_locus
from .sampled import SampledResponse, max_stable_period, past_the_limit, sampled_spectral_radius
from .simulate import SwitchedTrajectory, simulate_linear, simulate_nonlinear
from .stability import PDGains, closed_loop_matrices, decay_rate, difference_form, is_hurwitz, slow_poles

__all__ = ["Reproduction", "reproduce", "RESOLVE_PERTURBATION"]

#: Relative size of the perturbations of A1, A2 in the re-solves of the LMI: far above the
#: double rounding that makes one CPU differ from another (1e-16), so that the spread of the
#: re-solves covers theirs.
RESOLVE_PERTURBATION = 1e-12
#: Re-solves of the LMI.
N_RESOLVES = 6
#: Imaginary parts [1/s] of the slow complex pair at the ridge points the report prints.
RIDGE_OMEGAS = (0.25, 1.0, 4.0)


@dataclass(frozen=True)
class Reproduction:
    """Everything :func:`reproduce` computes, for the default plant and the default PD.

    Attributes
    ----------
    quick : bool
        Short simulations and coarse sampling (a smoke test).
    params : PlantParams
    pd : SwitchedTanhPD
        The default PD; ``gains`` are its :class:`PDGains`.
    design : GainDesign
        :func:`design_gains`.
    A1, A2 : ndarray, shape (6, 6)
        The closed-loop matrices of eq. (22) at the default gains.
    hurwitz, decay : bool, float
        Whether both are Hurwitz, and their worst-case decay rate [1/s].
    cert : LyapunovCertificate
        The common Lyapunov function of the default gains (the design's, else a fresh LMI).
    paper : dict
        P36 sign (-1, +1) -> the check of the paper's P of eq. (26) on the default gains.
    peak : DecayRateMaximum
        The decay rate's maximum over the gains.
    slow_pole_sum : float
        Sum of the three slow poles at the default gains [1/s].
    best_cert : LyapunovCertificate
        The largest certified decay rate (:func:`max_certified_decay`).
    Z1, Z2 : ndarray, shape (6, 6)
        A1, A2 in difference coordinates (:func:`difference_form`).
    p26 : PaperPGains
        The gains the P of eq. (26) points to; ``p26_pd`` the preset ``p26``, with its
        closed-loop matrices' decay rate ``p26_decay`` and its ZOH limit ``p26_h`` [s].
    default_violation, default_violation_relative, preset_violation : float
        :func:`lyapunov_violation` of P (26) at the default gains (absolute, relative) and at
        the preset.
    cm : CentimetreReading
    past : list of SampledResponse
        The sampled PD past its ZOH limit.
    loci : list of RootLocus
        Root loci in kp for regions 1 and 2; ``kp_interval`` the Hurwitz interval of the first.
    h_max : float
        Largest stable ZOH control period [s].
    hs, rhos : ndarray
        Control periods [s] and the spectral radii there; ``rho_ctrl`` at the PD's declared
        ``control_dt``.
    t_final : float
        Length of the simulations ``nl`` (eq. 18) and ``lin`` (eq. 22) from 5 cm [s].
    roa : RegionOfAttraction
        The region-of-attraction estimate, ``sim`` its check by simulation.
    kp_limit : float
        Largest ``kp`` [1/m] with A1, A2 Hurwitz at the default ``kv``
        (:func:`~mt_gym.analysis.design.hurwitz_kp_limit`); they are for every smaller
        ``kp > 0``.
    compliance : tuple of float
        Steady-state ``|x̃1|`` per newton on the mass [m/N] at the decay-rate maximum and at
        the default gains (:func:`~mt_gym.analysis.design.position_compliance`).
    ridge : list of (PDGains, float)
        Points of the decay-rate ridge above the maximum (:func:`~mt_gym.analysis.design.ridge_point`
        at the imaginary parts :data:`RIDGE_OMEGAS`) and their rates [1/s].
    cert_resolves : list of LyapunovCertificate
        The LMI of ``cert`` solved again with A1, A2 perturbed at :data:`RESOLVE_PERTURBATION`
        relative: the interior-point solver's answer moves with rounding (and so from one CPU
        to another), and the report prints its numbers only to the digits these solves share.
    """

    quick: bool
    params: PlantParams
    pd: SwitchedTanhPD
    gains: PDGains
    design: GainDesign
    A1: np.ndarray
    A2: np.ndarray
    hurwitz: bool
    decay: float
    cert: LyapunovCertificate
    paper: dict[float, LyapunovCertificate]
    peak: DecayRateMaximum
    slow_pole_sum: float
    best_cert: LyapunovCertificate
    Z1: np.ndarray
    Z2: np.ndarray
    p26: PaperPGains
    p26_pd: SwitchedTanhPD
    p26_decay: float
    p26_h: float
    default_violation: float
    default_violation_relative: float
    preset_violation: float
    cm: CentimetreReading
    past: list[SampledResponse]
    loci: list[RootLocus]
    kp_interval: tuple[float, float] | None
    h_max: float
    hs: np.ndarray
    rhos: list[float]
    rho_ctrl: float
    t_final: float
    nl: SwitchedTrajectory
    lin: SwitchedTrajectory
    roa: RegionOfAttraction
    sim: dict
    kp_limit: float
    compliance: tuple[float, float]
    ridge: list[tuple[PDGains, float]]
    cert_resolves: list[LyapunovCertificate]


def reproduce(quick: bool = False) -> Reproduction:
    """Run the paper's analysis on the default plant and PD (module docstring).

    Parameters
    ----------
    quick : bool
        Short simulations and coarse sampling: a smoke test, not the reported numbers.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        return _reproduce(quick)


def _reproduce(quick: bool) -> Reproduction:
    # In the order of the first version, which wrote as it went: the report it fed must not
    # change by a bit.
    params = PlantParams()
    pd = SwitchedTanhPD(params=params)
    gains = PDGains.of(pd)
    design = design_gains(params)
    A1, A2 = closed_loop_matrices(params, gains)
    cert = design.certificate if design.gains == gains else None
    if cert is None:
        cert = common_lyapunov([A1, A2])
    paper = {s: verify_lyapunov(paper_lyapunov_matrix(s), [A1, A2]) for s in (-1.0, 1.0)}
    peak = maximise_decay_rate(params)
    best_cert = max_certified_decay([A1, A2])
    Z1, Z2 = difference_form(A1), difference_form(A2)
    p26 = paper_p_gains(params)
    p26_pd = SwitchedTanhPD.from_preset("p26", params=params)
    p26_As = closed_loop_matrices(params, p26_pd)
    p26_h = max_stable_period(params, p26_pd)
    cm = centimetre_reading(params)
    past = past_the_limit(params, gains, quick=quick)
    loci = [root_locus(params, gains, region=r, gain="kp") for r in (1, 2)]
    h_max = max_stable_period(params, gains)
    hs = np.geomspace(2e-4, 5e-3, 40 if quick else 120)
    rhos = [sampled_spectral_radius(params, gains, h) for h in hs]
    rho_ctrl = sampled_spectral_radius(params, gains, pd.control_dt)
    t_final = 10.0 if quick else 60.0
    n = 501 if quick else 3001
    nl = simulate_nonlinear(params, gains, t_final=t_final, n_samples=n)
    lin = simulate_linear(params, gains, t_final=t_final, n_samples=n)
    roa_quick: dict[str, Any] = {"n_directions": 200, "n_refine": 1, "n_bisect": 2}
    roa = estimate_region_of_attraction(params, gains, cert, **(roa_quick if quick else {}))
    rng = np.random.default_rng(0)
    resolves = [common_lyapunov([A * (1.0 + RESOLVE_PERTURBATION * rng.standard_normal(A.shape))
                                 for A in (A1, A2)]) for _ in range(N_RESOLVES)]
    sim_sizes: dict[str, Any] = ({"n_inside": 1, "t_final": 3.0} if quick else
                                 {"n_inside": 3, "t_final": 30.0})
    sim = check_by_simulation(params, gains, cert, roa, **sim_sizes)
    return Reproduction(
        quick=quick, params=params, pd=pd, gains=gains, design=design, A1=A1, A2=A2,
        hurwitz=is_hurwitz([A1, A2]), decay=decay_rate([A1, A2]), cert=cert, paper=paper,
        peak=peak, slow_pole_sum=slow_poles(params, gains).real.sum(), best_cert=best_cert,
        Z1=Z1, Z2=Z2, p26=p26, p26_pd=p26_pd, p26_decay=decay_rate(p26_As), p26_h=p26_h,
        default_violation=lyapunov_violation(params, gains, p26.P),
        default_violation_relative=lyapunov_violation(params, gains, p26.P, relative=True),
        preset_violation=lyapunov_violation(params, p26_pd, p26.P), cm=cm, past=past,
        loci=loci, kp_interval=loci[0].hurwitz_interval(), h_max=h_max, hs=hs, rhos=rhos,
        rho_ctrl=rho_ctrl, t_final=t_final, nl=nl, lin=lin, roa=roa, sim=sim,
        kp_limit=hurwitz_kp_limit(params, gains.kv),
        compliance=(position_compliance(params, peak.gains), position_compliance(params, gains)),
        ridge=[ridge_point(params, w) for w in RIDGE_OMEGAS], cert_resolves=resolves,
    )
