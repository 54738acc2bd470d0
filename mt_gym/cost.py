r"""The benchmark cost ``J``: one definition, in physical units, for every controller.

Analytic controllers, trained agents and the optimal-control reference ``J*``
(:mod:`mt_gym.optimal`: the best local optimum IPOPT finds, not a proven global minimum) are
all scored by :meth:`BenchmarkCost.evaluate`, and the optimal-control problem minimises the
same :meth:`BenchmarkCost.stage`. It does not depend on the env's reward shaping
(:class:`mt_gym.task.RewardWeights`).

.. math::

    J = \int_0^T \Big(\frac{\tilde x_1(t)^2}{e_\mathrm{ref}^2}
        + \rho\,\big(u_1(t)^2 + u_2(t)^2\big)\Big)\,dt,

with ``T`` the horizon [s], ``e_ref`` [m] the error scale and ``ρ`` [-] the effort weight, so
``J`` is in seconds. On the samples of a control period ``h`` the excitation term is integrated
exactly (the excitations are held constant) and the error term by the trapezoidal rule, as
:meth:`mt_gym.evaluation.Trajectory.ise` does:

.. math::

    J = \sum_{k=0}^{N-1} \ell_k, \qquad
    \ell_k = h \Big(\frac{\tilde x_{1,k}^2 + \tilde x_{1,k+1}^2}{2 e_\mathrm{ref}^2}
        + \rho\,(u_{1,k}^2 + u_{2,k}^2)\Big), \qquad N = T/h.

Early termination
-----------------
An episode that terminates (the mass leaves its feasible range or the state diverges, see
:func:`mt_gym.task.is_terminated`) on step ``t`` (``1 <= t <= N``) is charged ``ℓ_k`` for the
``t - 1`` steps before, and the terminating step plus the rest of the horizon at the largest
rate a non-terminal step can cost,

.. math:: J = \sum_{k=0}^{t-2} \ell_k + (N - t + 1)\, h\, r_\mathrm{term}, \qquad
          r_\mathrm{term} = \frac{e_\mathrm{term}^2}{e_\mathrm{ref}^2} + 2\rho,

with ``e_term`` the largest feasible ``|x̃1|``. As with the env's termination penalty (the error
weight for every step left, as if the error stayed at its bound), leaving the feasible range is
therefore never cheaper than any continuation that stays in it, and a diverged state (NaN) never
enters the sum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .checks import require_non_negative, require_positive
from .plant import PlantParams

if TYPE_CHECKING:
    from .evaluation import Trajectory

__all__ = ["BenchmarkCost", "DEFAULT_EFFORT_WEIGHT"]

#: ``ρ`` [-]: the env's default effort-to-error weight ratio (``w_u / w_e = 0.01``).
DEFAULT_EFFORT_WEIGHT = 0.01
#: ``T`` [s]: the env's default horizon.
DEFAULT_HORIZON = 3.0


@dataclass(frozen=True)
class BenchmarkCost:
    r"""The benchmark cost ``J`` of the module docstring.

    Parameters
    ----------
    effort_weight : float
        ``ρ`` [-], weight of ``u1² + u2²`` relative to ``(x̃1/e_ref)²``; non-negative.
    horizon : float
        ``T`` [s], positive.
    error_ref : float or None
        ``e_ref`` [m]. ``None`` picks the largest feasible ``|x̃1|`` of the default plant
        (0.13515 m, the env's observation scale of the error), so that ``(x̃1/e_ref)² <= 1``
        while the mass is in its feasible range.
    termination_error : float or None
        ``e_term`` [m], the error at which a terminated episode is charged; ``None`` picks the
        largest feasible ``|x̃1|`` of the default plant. Use :meth:`for_plant` for other plants.

    Raises
    ------
    ValueError
        If a value is not finite, or not positive (``ρ``: negative); the message names the field.

    Examples
    --------
    >>> c = BenchmarkCost()
    >>> round(c.error_ref, 5), c.effort_weight, round(c.termination_rate, 4)
    (0.13515, 0.01, 1.02)
    >>> c.steps(0.01)
    300
    """

    effort_weight: float = DEFAULT_EFFORT_WEIGHT
    horizon: float = DEFAULT_HORIZON
    error_ref: float | None = None
    termination_error: float | None = None

    def __post_init__(self) -> None:
        default = None
        for name in ("error_ref", "termination_error"):
            if getattr(self, name) is None:
                default = PlantParams().error_scale if default is None else default
                object.__setattr__(self, name, default)
        for f in fields(self):
            check = require_non_negative if f.name == "effort_weight" else require_positive
            object.__setattr__(self, f.name, check(f"BenchmarkCost.{f.name}", getattr(self, f.name)))

    @classmethod
    def for_plant(
        cls,
        params: PlantParams,
        *,
        effort_weight: float = DEFAULT_EFFORT_WEIGHT,
        horizon: float = DEFAULT_HORIZON,
    ) -> BenchmarkCost:
        """The cost whose ``e_ref`` and ``e_term`` are the largest feasible ``|x̃1|`` of
        ``params`` [m]."""
        e = params.error_scale
        return cls(effort_weight, horizon, error_ref=e, termination_error=e)

    @property
    def termination_rate(self) -> float:
        r"""``r_term = e_term²/e_ref² + 2ρ`` [-]: cost per second charged after termination."""
        assert self.termination_error is not None and self.error_ref is not None  # __post_init__
        return (self.termination_error / self.error_ref) ** 2 + 2.0 * self.effort_weight

    def steps(self, control_dt: float) -> int:
        """``N = T / h``: the horizon in control periods.

        Raises
        ------
        ValueError
            If ``control_dt`` is not positive or the horizon is not a whole number of periods.
        """
        require_positive("control_dt", control_dt)
        n = round(self.horizon / control_dt)
        if n < 1 or not math.isclose(n * control_dt, self.horizon, rel_tol=1e-9):
            raise ValueError(
                f"BenchmarkCost.horizon={self.horizon!r} s is not a whole number of control "
                f"periods of {control_dt!r} s"
            )
        return n

    def stage(self, error: Any, next_error: Any, u1: Any, u2: Any, control_dt: float) -> Any:
        r"""``ℓ_k`` of the module docstring [s], for one control period.

        Plain arithmetic only, so it takes numpy arrays (broadcast) and CasADi expressions
        alike: the optimal-control problem minimises exactly this.

        Parameters
        ----------
        error, next_error : array_like or casadi expression
            ``x̃1`` [m] at the start and the end of the period.
        u1, u2 : array_like or casadi expression
            Excitations [-] held over the period.
        control_dt : float
            ``h`` [s].
        """
        assert self.error_ref is not None  # set by __post_init__
        inv_e2 = 1.0 / self.error_ref**2
        return control_dt * (
            0.5 * inv_e2 * (error * error + next_error * next_error)
            + self.effort_weight * (u1 * u1 + u2 * u2)
        )

    def evaluate_batch(
        self,
        errors: ArrayLike,
        actions: ArrayLike,
        control_dt: float,
        termination_step: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """``J`` [s] for a batch of episodes sampled over the full horizon.

        Parameters
        ----------
        errors : array_like, shape (..., N + 1)
            ``x̃1`` [m] at the sample instants (``states[..., 0]``). Entries from the
            terminating step on are ignored and may be anything, NaN included.
        actions : array_like, shape (..., N, 2)
            Excitations applied over each period.
        control_dt : float
            ``h`` [s]; ``N`` must equal :meth:`steps`.
        termination_step : array_like of int, shape (...), optional
            ``t``: the step (1-based) on which the episode terminated, or ``0`` for none.

        Returns
        -------
        ndarray, shape (...)
        """
        n = self.steps(control_dt)
        e = np.asarray(errors, dtype=np.float64)
        u = np.asarray(actions, dtype=np.float64)
        if e.shape[-1] != n + 1 or u.shape[-2:] != (n, 2):
            raise ValueError(
                f"expected {n + 1} states and {n} actions for horizon {self.horizon} s at "
                f"{control_dt} s, got errors {e.shape} and actions {u.shape}"
            )
        t = np.zeros(e.shape[:-1], dtype=np.int64)
        if termination_step is not None:
            t = np.broadcast_to(np.asarray(termination_step, dtype=np.int64), e.shape[:-1])
        if np.any((t < 0) | (t > n)):
            raise ValueError(f"termination_step must lie in [0, {n}]")
        k = np.arange(n)
        counted = (t[..., None] == 0) | (k < t[..., None] - 1)
        with np.errstate(invalid="ignore", over="ignore"):
            stage = self.stage(e[..., :-1], e[..., 1:], u[..., 0], u[..., 1], control_dt)
        total = np.where(counted, stage, 0.0).sum(axis=-1)
        left = np.where(t == 0, 0, n - t + 1)
        return total + left * control_dt * self.termination_rate

    def evaluate(
        self,
        states: ArrayLike,
        actions: ArrayLike,
        control_dt: float,
        terminated: bool = False,
    ) -> float:
        """``J`` [s] of one episode as an env records it.

        Parameters
        ----------
        states : array_like, shape (n + 1, 6)
            Physical states ``info["state"]``, from the reset state on.
        actions : array_like, shape (n, 2)
            Excitations applied (after the env's clipping).
        control_dt : float
            ``h`` [s].
        terminated : bool
            Whether the episode terminated on its last step ``n``; if not, ``n`` must be the
            horizon ``N``.

        Raises
        ------
        ValueError
            If a non-terminated episode is not exactly ``N`` steps long, or a terminated one is
            longer.
        """
        x = np.asarray(states, dtype=np.float64)
        u = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
        n, steps = len(u), self.steps(control_dt)
        if x.shape != (n + 1, 6):
            raise ValueError(f"states must have shape ({n + 1}, 6), got {x.shape}")
        if (n > steps) or (not terminated and n != steps) or (terminated and n == 0):
            raise ValueError(
                f"an episode of {n} steps (terminated={terminated}) does not fit the "
                f"benchmark horizon of {steps} steps ({self.horizon} s at {control_dt} s)"
            )
        pad = steps - n
        e = np.concatenate((x[:, 0], np.zeros(pad)))
        u = np.concatenate((u, np.zeros((pad, 2))))
        return float(self.evaluate_batch(e, u, control_dt, n if terminated else 0))

    def of_trajectory(self, trajectory: Trajectory) -> float:
        """``J`` [s] of a :class:`mt_gym.evaluation.Trajectory` (see :meth:`evaluate`)."""
        return self.evaluate(
            trajectory.states,
            trajectory.actions,
            trajectory.control_dt,
            terminated=trajectory.terminated,
        )
