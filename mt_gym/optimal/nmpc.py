"""Receding-horizon NMPC on the benchmark's transcription, behind ``predict()``."""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from ..checks import require_positive
from ..controllers.base import Policy, warn_unless_period
from ..controllers.lqr import LQRWeights
from ..cost import DEFAULT_EFFORT_WEIGHT, BenchmarkCost
from ..plant import PlantParams
from ..task import TerminationLimits, from_observation, is_terminated, observation_scale
from .problem import OptimalControlProblem, SolverOptions
from .result import OptimalResult

__all__ = ["NMPCPolicy"]


class NMPCPolicy(Policy):
    r"""Nonlinear MPC: at every control period, solve the benchmark's optimal-control problem
    over a shorter horizon from the observed state and apply the first excitation.

    The problem is :class:`OptimalControlProblem` with the benchmark's stage cost (the same
    ``e_ref`` and ``ρ``) over ``horizon`` seconds, built once. Each solve is warm-started from
    the previous solution shifted by one period (the last excitation repeated), or from the
    switched LQR at the start of an episode. If a solve fails, the switched LQR's excitation is
    applied for that step and the failure is counted.

    Parameters
    ----------
    horizon : float
        Prediction horizon [s], a whole number of control periods.
    params : PlantParams
    control_dt : float
        Control period [s]; the env must step at this period.
    effort_weight : float
        ``ρ`` of the benchmark cost.
    limits : TerminationLimits
    options : SolverOptions
        IPOPT settings (a looser ``tol`` than the bound's default is enough here).

    Attributes
    ----------
    solve_times : list of float
        Wall time [s] of every solve so far, one per step and observation.
    failures : int
        Number of solves that failed (LQR fallback used).
    last_result : OptimalResult or None
        The latest solve.
    """

    action_dtype = np.float64  # the solver's excitations, unrounded

    def __init__(
        self,
        horizon: float = 0.3,
        params: PlantParams | None = None,
        control_dt: float = 0.01,
        effort_weight: float = DEFAULT_EFFORT_WEIGHT,
        limits: TerminationLimits | None = None,
        options: SolverOptions | None = None,
        warm_start_weights: LQRWeights | None = None,
    ) -> None:
        params = PlantParams() if params is None else params
        base = BenchmarkCost.for_plant(params, effort_weight=effort_weight)
        require_positive("NMPCPolicy.horizon", horizon)
        cost = BenchmarkCost(
            effort_weight, float(horizon), base.error_ref, base.termination_error
        )
        self.problem = OptimalControlProblem(
            params=params,
            control_dt=control_dt,
            cost=cost,
            limits=TerminationLimits() if limits is None else limits,
            options=SolverOptions(tol=1e-6, max_iter=200, defect_tol=1e-5) if options is None else options,
            warm_start_weights=LQRWeights() if warm_start_weights is None else warm_start_weights,
        )
        self.control_dt = self.problem.control_dt
        self.solve_times: list[float] = []
        self.failures = 0
        self.last_result: OptimalResult | None = None
        self._previous: NDArray[np.float64] | None = None

    def reset(self, n: int = 1, rows: NDArray[np.bool_] | None = None) -> None:
        """Forget the warm start (the next solve starts from the LQR)."""
        self._previous = None

    def _act(self, x: NDArray[np.float64], warm: NDArray[np.float64] | None) -> OptimalResult:
        t0 = time.perf_counter()
        result = self.problem.solve(x, initial_guess=warm)
        self.solve_times.append(time.perf_counter() - t0)
        self.last_result = result
        return result

    @property
    def params(self) -> PlantParams:
        """The plant the problem is built on (its observation scale maps observations back)."""
        return self.problem.params

    def act(self, observations: NDArray[np.float64]) -> NDArray[np.float64]:
        """The first excitation of each observed state's solve. A batch of several observations
        is solved one by one and without warm start memory (which belongs to one episode)."""
        states = from_observation(observations, observation_scale(self.params))
        single = len(states) == 1
        actions = np.zeros((len(states), 2))
        for i, x in enumerate(states):
            if is_terminated(x, self.problem.params, self.problem.limits):
                # Nothing to optimise from outside the non-terminal region: let the LQR act.
                actions[i] = self.problem._lqr.excitation(x)
                continue
            warm = self._previous if single else None
            result = self._act(x, warm)
            if result.success:
                actions[i] = result.excitations[0]
                shifted = np.vstack((result.excitations[1:], result.excitations[-1:]))
                self._previous = shifted if single else None
            else:
                self.failures += 1
                actions[i] = self.problem._lqr.excitation(x)
                self._previous = None
        return actions

    def check_control_period(self, control_dt: float) -> None:
        """Warn with :class:`~mt_gym.controllers.lqr.ControlPeriodMismatchWarning` unless the
        env steps at this policy's control period."""
        warn_unless_period(f"NMPCPolicy predicts with a control period of {self.control_dt} s",
                           self.control_dt, control_dt)
