r"""Several initial guesses per start state: how far the optimal-control "bound" is from global.

The problem of :mod:`mt_gym.optimal.problem` is non-convex (the plant's force-velocity terms
and the ``[0, 1]`` excitations of two antagonists), and IPOPT returns a local optimum near its
initial guess. The benchmark's ``J*`` is therefore the best local optimum found, not a proven
global minimum. :func:`solve_multistart` solves each start from several guesses, keeps the best
and records what each guess reached, so that the spread between local optima can be reported:

* ``lqr``: the switched LQR's closed-loop rollout (the default warm start);
* ``zero``: no excitation at all;
* ``nmpc``: the excitations of :class:`~mt_gym.optimal.NMPCPolicy` run in closed loop through
  the exact step (a shorter horizon, re-solved every period);
* ``random-k``: piecewise-constant excitations drawn uniformly from ``[0, 1]²``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import require_non_negative, require_non_negative_int
from ..task import observation_scale
from .problem import OptimalControlProblem
from .result import OptimalResult

__all__ = ["MultiStart", "solve_multistart"]


@dataclass(frozen=True)
class MultiStart:
    """Which initial guesses :func:`solve_multistart` tries (module docstring).

    Parameters
    ----------
    lqr, zero : bool
        Try the switched LQR's rollout, and zero excitation.
    nmpc_horizon : float
        Horizon [s] of the NMPC whose closed-loop excitations are a guess; 0 skips it.
    n_random : int
        Random excitation sequences.
    seed : int
        Seed of the random sequences.

    Raises
    ------
    ValueError
        If no guess is selected or a field is out of range; the message names the field.
    """

    lqr: bool = True
    zero: bool = True
    nmpc_horizon: float = 0.3
    n_random: int = 3
    seed: int = 0

    def __post_init__(self) -> None:
        require_non_negative("MultiStart.nmpc_horizon", self.nmpc_horizon)
        require_non_negative_int("MultiStart.n_random", self.n_random)
        if not (self.lqr or self.zero or self.nmpc_horizon > 0 or self.n_random):
            raise ValueError("MultiStart selects no initial guess: set lqr, zero, nmpc_horizon "
                             "or n_random")


def nmpc_guess(problem: OptimalControlProblem, x0: ArrayLike,
               horizon: float) -> NDArray[np.float64]:
    """Excitations (N, 2) of an NMPC with ``horizon`` [s] run in closed loop from ``x0`` through
    the exact step, for the ``N`` periods of ``problem``."""
    from .nmpc import NMPCPolicy

    policy = NMPCPolicy(horizon=horizon, params=problem.params, control_dt=problem.control_dt,
                        effort_weight=problem.cost.effort_weight, limits=problem.limits,
                        warm_start_weights=problem.warm_start_weights)
    scale = observation_scale(problem.params)
    x = np.asarray(x0, dtype=np.float64)
    us = []
    for k in range(problem.steps):
        u, _ = policy.predict(x / scale, episode_start=np.array([k == 0]))
        us.append(u)
        with np.errstate(all="ignore"):
            x = problem._step(x, u)
    return np.array(us)


def _guesses(problem: OptimalControlProblem, x0: NDArray[np.float64],
             starts: MultiStart) -> list[tuple[str, NDArray[np.float64] | None]]:
    out: list[tuple[str, NDArray[np.float64] | None]] = []
    if starts.lqr:
        out.append(("lqr", None))
    if starts.zero:
        out.append(("zero", np.zeros((problem.steps, 2))))
    if starts.nmpc_horizon > 0:
        out.append(("nmpc", nmpc_guess(problem, x0, starts.nmpc_horizon)))
    rng = np.random.default_rng(starts.seed)
    for k in range(starts.n_random):
        out.append((f"random-{k}", rng.uniform(0.0, 1.0, (problem.steps, 2))))
    return out


def solve_multistart(problem: OptimalControlProblem, x0: ArrayLike,
                     starts: MultiStart | None = None) -> OptimalResult:
    """Solve from every guess of ``starts`` and return the best successful result.

    Parameters
    ----------
    problem : OptimalControlProblem
    x0 : array_like, shape (6,)
    starts : MultiStart, optional
        ``MultiStart()`` by default.

    Returns
    -------
    OptimalResult
        The successful solve of least cost (the first guess's result if none succeeded), with
        :attr:`~OptimalResult.start_costs` mapping every guess to the cost it reached
        (``None`` where it failed) and the winning guess named in ``status``.

    Examples
    --------
    >>> from mt_gym.cost import BenchmarkCost
    >>> ocp = OptimalControlProblem(cost=BenchmarkCost(horizon=0.1))
    >>> r = solve_multistart(ocp, [0.02, 0, 0, 0, 0, 0], MultiStart(nmpc_horizon=0, n_random=1))
    >>> sorted(r.start_costs), r.cost == min(r.start_costs.values())
    (['lqr', 'random-0', 'zero'], True)
    """
    starts = MultiStart() if starts is None else starts
    x0 = np.asarray(x0, dtype=np.float64)
    results = {name: problem.solve(x0, initial_guess=guess)
               for name, guess in _guesses(problem, x0, starts)}
    costs = {name: r.cost if r.success else None for name, r in results.items()}
    ok = {name: r for name, r in results.items() if r.success}
    if not ok:
        first = next(iter(results.values()))
        return replace(first, start_costs=costs)
    name = min(ok, key=lambda n: ok[n].cost)  # type: ignore[arg-type, return-value]
    best = ok[name]
    return replace(best, status=f"{best.status} (best of {len(results)} starts: {name})",
                   start_costs=costs)
