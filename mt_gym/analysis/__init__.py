"""Analysis of the paper's switched tanh-PD loop (the ``analysis`` extra).

Linearisation and Hurwitz tests (eq. 22-24), root locus of eq. (23), gain design and the
decay-rate maximum, a common quadratic Lyapunov function (eqs. 20-21, 25) and the largest decay
it certifies, what the damaged P of eq. (26) says about the gains, the sampled-data limit and
the loop past it, the lengths read in cm, a region-of-attraction estimate of eq. (18), and the
simulations behind Figs. 4-7. ``mt-gym reproduce`` runs it all.
:func:`~mt_gym.analysis.certificate.certify` gives the same kind of certificate (sampled loop,
discrete-time Lyapunov function) for any controller behind ``predict()``; ``mt-gym certify``
runs it on every shipped controller.

It computes and returns data, and writes nothing (no files, no figures):
:func:`~mt_gym.analysis.reproduce.reproduce` returns every number of the paper's reproduction and
:mod:`mt_gym.cli.paper_report` writes the report and the figures. Importing :mod:`mt_gym` never
imports this package; python-control and cvxpy are imported only by the functions that need
them.
"""

from .attraction import RegionOfAttraction, check_by_simulation, estimate_region_of_attraction
from .attraction_discrete import MonteCarloRegion
from .centimetres import CentimetreReading, centimetre_reading
from .certificate import Certificate
from .design import DecayRateMaximum, GainDesign, design_gains, maximise_decay_rate
from .lyapunov import (
    LyapunovCertificate,
    common_discrete_lyapunov,
    common_lyapunov,
    max_certified_decay,
    paper_lyapunov_matrix,
    verify_lyapunov,
)
from .paper_p import PaperPGains, lyapunov_violation, paper_p_gains
from .root_locus import RootLocus, root_locus
from .sampled import (
    SampledResponse,
    discretized_closed_loop,
    max_stable_period,
    past_the_limit,
    sampled_response,
    sampled_spectral_radius,
)
from .simulate import SwitchedTrajectory, simulate_linear, simulate_nonlinear
from .stability import (
    PDGains,
    closed_loop_matrices,
    decay_rate,
    difference_form,
    is_hurwitz,
    reduced_model,
    slow_poles,
    spectral_abscissa,
)

__all__ = [
    "CentimetreReading",
    "DecayRateMaximum",
    "PaperPGains",
    "SampledResponse",
    "centimetre_reading",
    "difference_form",
    "lyapunov_violation",
    "max_certified_decay",
    "maximise_decay_rate",
    "paper_p_gains",
    "past_the_limit",
    "reduced_model",
    "sampled_response",
    "slow_poles",
    "Certificate",
    "GainDesign",
    "LyapunovCertificate",
    "PDGains",
    "RegionOfAttraction",
    "RootLocus",
    "MonteCarloRegion",
    "SwitchedTrajectory",
    "check_by_simulation",
    "closed_loop_matrices",
    "common_discrete_lyapunov",
    "common_lyapunov",
    "decay_rate",
    "design_gains",
    "discretized_closed_loop",
    "estimate_region_of_attraction",
    "is_hurwitz",
    "max_stable_period",
    "paper_lyapunov_matrix",
    "root_locus",
    "sampled_spectral_radius",
    "simulate_linear",
    "simulate_nonlinear",
    "spectral_abscissa",
    "verify_lyapunov",
]
