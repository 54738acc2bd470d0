"""Analysis of the paper's switched tanh-PD loop (the ``analysis`` extra).

Linearisation and Hurwitz tests (eq. 22-24), root locus of eq. (23), gain design, a common
quadratic Lyapunov function (eqs. 20-21, 25), the sampled-data limit, a region-of-attraction
estimate of eq. (18), and the simulations behind Figs. 4-7. ``mt-gym reproduce`` runs it all.

Importing :mod:`mt_gym` never imports this package; python-control, cvxpy and matplotlib are
imported only by the functions that need them.
"""

from .attraction import RegionOfAttraction, check_by_simulation, estimate_region_of_attraction
from .design import GainDesign, design_gains
from .lyapunov import LyapunovCertificate, common_lyapunov, paper_lyapunov_matrix, verify_lyapunov
from .root_locus import RootLocus, root_locus
from .sampled import discretized_closed_loop, max_stable_period, sampled_spectral_radius
from .simulate import SwitchedTrajectory, simulate_linear, simulate_nonlinear
from .stability import PDGains, closed_loop_matrices, decay_rate, is_hurwitz, spectral_abscissa

__all__ = [
    "GainDesign",
    "LyapunovCertificate",
    "PDGains",
    "RegionOfAttraction",
    "RootLocus",
    "SwitchedTrajectory",
    "check_by_simulation",
    "closed_loop_matrices",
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
