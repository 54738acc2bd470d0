"""The optimal-control bound and receding-horizon NMPC (extra ``opt``: CasADi with IPOPT).

``import mt_gym`` never imports this package; importing it needs CasADi
(``pip install "mt_gym[opt]"``).

* :func:`casadi_step`: the exact zero-order-hold step of eq. (14) as a CasADi function.
* :class:`OptimalControlProblem`: the benchmark cost minimised over piecewise-constant
  excitations in [0, 1]² by multiple shooting and IPOPT, warm-started from the switched LQR;
  :class:`OptimalResult` is what a solve returns.
* :func:`solve_batch`: many initial states, with a progress bar and an atomic disk cache;
  :func:`load_cached` reads that cache without solving or writing.
* :func:`solve_multistart`, :class:`MultiStart`: several initial guesses per state, the best
  kept and every guess's cost recorded. The "bound" ``J*`` is the best local optimum IPOPT
  finds for a non-convex problem; nothing proves it global, and the multi-start spread says how
  far apart the local optima it finds lie.
* :class:`NMPCPolicy`: the same transcription on a receding horizon, behind ``predict()``.
"""

try:
    import casadi  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        'mt_gym.optimal needs CasADi: pip install "mt_gym[opt]"'
    ) from exc

from .batch import load_cached, solve_batch
from .dynamics import casadi_step
from .multistart import MultiStart, solve_multistart
from .nmpc import NMPCPolicy
from .problem import OptimalControlProblem, SolverOptions
from .result import OptimalResult, SequencePolicy

__all__ = ["MultiStart", "NMPCPolicy", "OptimalControlProblem", "OptimalResult", "SequencePolicy",
           "SolverOptions", "casadi_step", "load_cached", "solve_batch", "solve_multistart"]
