r"""The exact discrete-time optimal-control problem of the benchmark, by multiple shooting.

.. math::

    \min_{u_0, \dots, u_{N-1} \in [0, 1]^2} \; & \sum_{k=0}^{N-1}
        \ell(\tilde x_{1,k}, \tilde x_{1,k+1}, u_k) \\
    \text{s.t.} \; & x_{k+1} = \Phi_h(x_k, u_k), \quad x_0 \text{ given}, \\
    & x_k \in \mathcal{X} \quad (k = 1, \dots, N),

with ``ℓ`` the stage cost of :class:`mt_gym.cost.BenchmarkCost`, ``Φ_h`` the exact
zero-order-hold step of eq. (14) (:func:`mt_gym.optimal.casadi_step`) and ``𝒳`` the env's
non-terminal region (feasible error range, ``|x2|`` and ``|F_pT|`` within
:class:`mt_gym.task.TerminationLimits`, activations in [0, 1]), shrunk by a relative margin so
that IPOPT's tolerances cannot leave a replayed trajectory on the wrong side of a limit. A
non-terminating trajectory is never charged more than a terminating one by the cost's rule, so
restricting the search to 𝒳 loses nothing for the benchmark's starts.

The problem is non-convex, so IPOPT returns a local optimum near its initial guess (the
switched LQR's rollout by default): the benchmark's "bound" ``J*`` is the best local optimum
found, not a proven global minimum (:func:`mt_gym.optimal.solve_multistart` tries several
guesses and records the spread).

The states ``x_1 … x_N`` are decision variables (divided by the observation scale, so that
errors, speeds and forces are all O(1) for IPOPT), with the shooting defects as equality
constraints; the initial state is a parameter, so one built solver serves every start.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import require_positive_fields
from ..controllers.lqr import LQRWeights, SwitchedLQR
from ..cost import BenchmarkCost
from ..plant import PlantParams, exact_step
from ..task import TerminationLimits, is_terminated, observation_scale, validate_state
from .dynamics import casadi_step
from .result import OptimalResult

__all__ = ["OptimalControlProblem", "SolverOptions"]


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT settings and the checks applied to its answer.

    Parameters
    ----------
    tol : float
        IPOPT's ``tol`` (scaled NLP error) [-].
    max_iter : int
        IPOPT iteration limit.
    max_cpu_time : float
        IPOPT wall-clock limit per solve [s].
    state_margin : float
        Relative margin by which the non-terminal limits are shrunk in the NLP [-].
    defect_tol : float
        Largest accepted shooting defect ``|Φ_h(x_k, u_k) - x_{k+1}|`` re-computed with the
        numpy step, in units of the observation scale [-]; above it the solve is reported as
        failed.
    print_level : int
        IPOPT's verbosity (0: silent).
    """

    tol: float = 1e-9
    max_iter: int = 1000
    max_cpu_time: float = 300.0
    state_margin: float = 1e-6
    defect_tol: float = 1e-7
    print_level: int = 0

    def __post_init__(self) -> None:
        require_positive_fields(self, ("tol", "max_cpu_time", "state_margin", "defect_tol"))
        if not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise ValueError(f"SolverOptions.max_iter must be a positive int, got {self.max_iter!r}")
        if not isinstance(self.print_level, int) or not 0 <= self.print_level <= 12:
            raise ValueError(
                f"SolverOptions.print_level must be an int in [0, 12], got {self.print_level!r}"
            )


@dataclass
class OptimalControlProblem:
    """The transcription of the module docstring, built once, solved from any initial state.

    Parameters
    ----------
    params : PlantParams
    control_dt : float
        ``h`` [s]: the hold period of the excitations (the env's ``control_dt``).
    cost : BenchmarkCost
        Objective; its horizon sets ``N = T / h``.
    limits : TerminationLimits
        The env's divergence limits, imposed as state bounds.
    options : SolverOptions
    warm_start_weights : LQRWeights
        Weights of the switched LQR whose closed-loop rollout warm-starts each solve.

    Examples
    --------
    >>> ocp = OptimalControlProblem(cost=BenchmarkCost(horizon=0.1))
    >>> res = ocp.solve([0.02, 0, 0, 0, 0, 0])
    >>> res.success, res.excitations.shape
    (True, (10, 2))
    """

    params: PlantParams = field(default_factory=PlantParams)
    control_dt: float = 0.01
    cost: BenchmarkCost = field(default_factory=BenchmarkCost)
    limits: TerminationLimits = field(default_factory=TerminationLimits)
    options: SolverOptions = field(default_factory=SolverOptions)
    warm_start_weights: LQRWeights = field(default_factory=LQRWeights)

    def __post_init__(self) -> None:
        for name, kind in (
            ("params", PlantParams),
            ("cost", BenchmarkCost),
            ("limits", TerminationLimits),
            ("options", SolverOptions),
            ("warm_start_weights", LQRWeights),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"OptimalControlProblem.{name} must be a {kind.__name__}")
        self.steps = self.cost.steps(self.control_dt)  # raises ValueError naming the horizon
        self.control_dt = float(self.control_dt)
        self._scale = observation_scale(self.params)
        self._step = exact_step(self.params, self.control_dt)
        self._lqr = SwitchedLQR(self.warm_start_weights, self.control_dt, self.params)
        self._lbx, self._ubx = self._bounds()

    # -- transcription -------------------------------------------------------------------------

    def _bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = self.steps
        shrink = 1.0 - self.options.state_margin
        lo, hi = self.params.error_range
        f0 = np.array([self.params.muscle1.max_isometric_force,
                       self.params.muscle2.max_isometric_force])
        x_hi = np.concatenate(([hi], [self.limits.max_speed],
                               self.limits.max_force_ratio * f0, [1.0, 1.0])) * shrink
        x_lo = np.concatenate(([lo], [-self.limits.max_speed],
                               -self.limits.max_force_ratio * f0, [0.0, 0.0])) * shrink
        x_lo[4:] = 0.0
        x_hi[4:] = 1.0
        lbx = np.concatenate((np.zeros(2 * n), np.tile(x_lo / self._scale, n)))
        ubx = np.concatenate((np.ones(2 * n), np.tile(x_hi / self._scale, n)))
        return lbx, ubx

    @functools.cached_property
    def _solver(self) -> ca.Function:
        """IPOPT on the transcription, built at the first solve: reading a cached solution
        needs only :meth:`cache_identity`."""
        return self._build()

    def _build(self) -> ca.Function:
        n, h, S = self.steps, self.control_dt, self._scale
        F = casadi_step(self.params, h).map(n)
        x0 = ca.SX.sym("x0", 6)
        U = ca.SX.sym("U", 2, n)
        Z = ca.SX.sym("Z", 6, n)  # x_k / S for k = 1..N
        X = ca.diag(S) @ Z
        X_prev = ca.horzcat(x0, X[:, : n - 1])
        defects = ca.diag(1.0 / S) @ (F(X_prev, U) - X)
        errors = ca.horzcat(x0[0], X[0, :])
        J = ca.sum2(self.cost.stage(errors[:, :n], errors[:, 1:], U[0, :], U[1, :], h))
        nlp = {"x": ca.vertcat(ca.vec(U), ca.vec(Z)), "p": x0, "f": J, "g": ca.vec(defects)}
        opts: dict[str, Any] = {
            "ipopt.tol": self.options.tol,
            # The defects g are already scaled, so IPOPT's own feasibility test can be the one
            # the result is checked against afterwards.
            "ipopt.constr_viol_tol": 0.1 * self.options.defect_tol,
            "ipopt.max_iter": self.options.max_iter,
            "ipopt.max_cpu_time": self.options.max_cpu_time,
            "ipopt.print_level": self.options.print_level,
            # J is O(1e-2) s; scaling it lets IPOPT's absolute dual tolerance mean something.
            "ipopt.obj_scaling_factor": 1.0 / (h * self.cost.termination_rate),
            "ipopt.sb": "yes",
            "print_time": False,
        }
        return ca.nlpsol("benchmark_ocp", "ipopt", nlp, opts)

    # -- warm start and replay -----------------------------------------------------------------

    def rollout(self, x0: ArrayLike, excitations: ArrayLike) -> NDArray[np.float64]:
        """States (N + 1, 6) from ``x0`` under ``excitations`` (N, 2), by the numpy exact step."""
        x = np.asarray(x0, dtype=np.float64)
        states = [x]
        for u in np.asarray(excitations, dtype=np.float64):
            x = self._step(x, u)
            states.append(x)
        return np.array(states)

    def lqr_guess(self, x0: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The switched LQR's closed-loop excitations (N, 2) and states (N + 1, 6) from ``x0``."""
        x = np.asarray(x0, dtype=np.float64)
        states, us = [x], []
        for _ in range(self.steps):
            u = self._lqr.excitation(x)
            with np.errstate(all="ignore"):
                x = self._step(x, u)
            us.append(u)
            states.append(x)
        return np.array(us), np.array(states)

    def _initial_point(
        self, x0: NDArray[np.float64], guess: ArrayLike | None
    ) -> NDArray[np.float64]:
        if guess is None:
            U, X = self.lqr_guess(x0)
        else:
            U = np.clip(np.asarray(guess, dtype=np.float64), 0.0, 1.0)
            if U.shape != (self.steps, 2):
                raise ValueError(f"initial guess must have shape ({self.steps}, 2), got {U.shape}")
            with np.errstate(all="ignore"):
                X = self.rollout(x0, U)
        # A diverging guess is still a fine guess for the controls; its states are pulled back
        # into the bounds (and NaN to the target) so that IPOPT starts from finite numbers.
        Z = np.nan_to_num(X[1:] / self._scale, nan=0.0, posinf=0.0, neginf=0.0)
        w = np.concatenate((U.ravel(), Z.ravel()))
        return np.clip(w, self._lbx, self._ubx)

    # -- solve ---------------------------------------------------------------------------------

    def solve(
        self,
        x0: ArrayLike,
        initial_guess: ArrayLike | None = None,
    ) -> OptimalResult:
        """Minimise ``J`` from ``x0``.

        Parameters
        ----------
        x0 : array_like, shape (6,)
            Physical start state, inside the non-terminal region.
        initial_guess : array_like, shape (N, 2), optional
            Excitations to start from; by default the switched LQR's closed-loop rollout.

        Returns
        -------
        OptimalResult
            ``success`` is true only if IPOPT converged, every shooting interval agrees with
            the numpy step within ``options.defect_tol`` and no state is terminal; otherwise
            ``cost`` is ``None``.

        Raises
        ------
        ValueError
            If ``x0`` is not a valid non-terminal state.
        """
        x0 = validate_state(x0, self.params, self.limits)
        w0 = self._initial_point(x0, initial_guess)
        t0 = time.perf_counter()
        sol = self._solver(x0=w0, p=x0, lbx=self._lbx, ubx=self._ubx, lbg=0.0, ubg=0.0)
        solve_time = time.perf_counter() - t0
        stats = self._solver.stats()
        n = self.steps
        w = np.array(sol["x"]).ravel()
        U = np.clip(w[: 2 * n].reshape(n, 2), 0.0, 1.0)
        states = np.vstack((x0, w[2 * n :].reshape(n, 6) * self._scale))
        # Each shooting interval is re-checked with the numpy step. The whole sequence is not
        # replayed open loop: the plant is unstable (+19.2 1/s), so a replay over the horizon
        # amplifies round-off by up to exp(19.2 T) (1e25 over 3 s) and says nothing about the
        # solution.
        with np.errstate(all="ignore"):
            defect = float(np.max(np.abs((self._step(states[:-1], U) - states[1:]) / self._scale)))
        status = str(stats.get("return_status", "unknown"))
        ok = bool(stats.get("success", False))
        if ok and not defect <= self.options.defect_tol:
            ok, status = False, f"{status}; a shooting defect of {defect:.3g} remains"
        if ok and bool(np.any(is_terminated(states, self.params, self.limits))):
            ok, status = False, f"{status}; the trajectory leaves the non-terminal region"
        cost = self.cost.evaluate(states, U, self.control_dt) if ok else None
        return OptimalResult(
            initial_state=x0,
            excitations=U,
            states=states,
            control_dt=self.control_dt,
            cost=cost,
            success=ok,
            status=status,
            iterations=int(stats.get("iter_count", -1)),
            solve_time=solve_time,
            objective=float(sol["f"]),
            max_defect=defect,
        )

    def cache_identity(self) -> dict[str, str]:
        """Everything a solve depends on besides the initial state, as strings (exact reprs)."""
        return {
            "params": repr(self.params),
            "control_dt": float(self.control_dt).hex(),
            "steps": str(self.steps),
            "cost": repr(self.cost),
            "limits": repr(self.limits),
            "options": repr(self.options),
            "warm_start_weights": repr(self.warm_start_weights),
        }
