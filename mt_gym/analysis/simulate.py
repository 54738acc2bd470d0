r"""Continuous-time simulations of the switched loops (18) and (22), as behind Figs. 4-7.

Each region's vector field is integrated on its own with scipy's stiff ``Radau`` method at tight
tolerances, up to the event ``PD = k_p x̃1 - k_v x2 = 0`` of eq. (15), where the integration
restarts in the other region. The fields of eqs. (18) and (22) are continuous at ``PD = 0``
(there ``u1 = u2 = 0``, and ``A1 x = A2 x``); only their derivative with respect to the state
jumps, from the ``u1`` row to the ``u2`` row. Restarting at the event keeps every step on a
smooth field, so the stiff solver's error control and its Jacobian are not spoiled by the kink.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from ..checks import require_positive
from ..plant import PlantParams, dynamics, jacobian
from ..task import integral_squared_error, settling_time
from .stability import GainsLike, PDGains, closed_loop_matrices

__all__ = ["SwitchedTrajectory", "simulate_nonlinear", "simulate_linear"]

# the paper's case: ``x̃1(0) = 0.05 m`` at rest, no tendon force, no activation (Figs. 4-7).
_PAPER_START = (0.05, 0.0, 0.0, 0.0, 0.0, 0.0)
_DURATION = 60.0  # [s]
_SAMPLES = 3001
_MAX_SWITCHES = 10_000

#: Absolute tolerances per state (m, m/s, N, N, -, -), far below the paper's 5 cm / ~1e-3 N /
#: ~1e-4 activation scales.
ATOL = np.array([1e-12, 1e-12, 1e-10, 1e-10, 1e-14, 1e-14])
RTOL = 1e-9


@dataclass(frozen=True)
class SwitchedTrajectory:
    """A simulated trajectory of eq. (18) or (22).

    Attributes
    ----------
    model : str
        ``"nonlinear (18)"`` or ``"linearised (22)"``.
    t : ndarray, shape (n,)
        Times [s].
    x : ndarray, shape (n, 6)
        States in SI units.
    u : ndarray, shape (n, 2)
        Excitations: ``tanh`` law (16)-(17) for (18), its linearisation ``μ PD`` for (22) [-].
    switch_times : ndarray
        Instants [s] at which ``PD`` crossed 0.
    """

    model: str
    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    switch_times: NDArray[np.float64]

    def settling_time(self, band: float = 1e-3) -> float:
        """First time [s] after which ``|x̃1| <= band`` [m] to the end (``inf`` if never)."""
        return settling_time(self.t, self.x[:, 0], band)

    def ise(self, until: float | None = None) -> float:
        """``∫ x̃1² dt`` [m² s] by the trapezoidal rule, up to ``until`` [s] (all by default)."""
        return integral_squared_error(self.t, self.x[:, 0], until)


def _pd(g: PDGains, x: NDArray[np.float64]) -> NDArray[np.float64]:
    return g.kp * x[..., 0] - g.kv * x[..., 1]


def _simulate(
    model: str,
    fields: dict[int, tuple[Callable, Callable]],
    excitation: Callable[[int, NDArray[np.float64]], NDArray[np.float64]],
    g: PDGains,
    x0: ArrayLike,
    t_final: float,
    n_samples: int,
    max_switches: int,
) -> SwitchedTrajectory:
    require_positive("t_final", t_final)
    x = np.asarray(x0, dtype=np.float64).copy()
    if x.shape != (6,):
        raise ValueError(f"x0 must have shape (6,), got {x.shape}")
    grid = np.linspace(0.0, t_final, n_samples)
    region = 1 if _pd(g, x) >= 0.0 else 2
    t0, ts, xs, us, switches = 0.0, [], [], [], []
    while t0 < t_final:
        rhs, jac = fields[region]

        def event(t: float, y: NDArray[np.float64]) -> float:
            return float(_pd(g, y))

        event.terminal = True  # type: ignore[attr-defined]
        event.direction = -1.0 if region == 1 else 1.0  # type: ignore[attr-defined]
        t_eval = np.concatenate(([t0], grid[(grid > t0) & (grid < t_final)], [t_final]))
        sol = solve_ivp(rhs, (t0, t_final), x, method="Radau", jac=jac, t_eval=t_eval,
                        events=event, rtol=RTOL, atol=ATOL)
        if sol.status < 0:
            raise RuntimeError(f"{model}: solve_ivp failed at t={t0}: {sol.message}")
        seg_t, seg_x = sol.t, sol.y.T
        if sol.status == 1:
            te, xe = float(sol.t_events[0][0]), sol.y_events[0][0]
            keep = seg_t < te
            seg_t, seg_x = np.append(seg_t[keep], te), np.vstack((seg_x[keep], xe))
            switches.append(te)
            t0, x = te, xe.copy()
        else:
            t0 = t_final
        ts.append(seg_t)
        xs.append(seg_x)
        us.append(excitation(region, seg_x))
        region = 3 - region
        if len(switches) > max_switches:
            raise RuntimeError(f"{model}: more than {max_switches} switches (chattering?)")
    return SwitchedTrajectory(model, np.concatenate(ts), np.vstack(xs), np.vstack(us),
                              np.array(switches))


def simulate_nonlinear(
    params: PlantParams,
    gains: GainsLike,
    x0: ArrayLike = _PAPER_START,
    t_final: float = _DURATION,
    *,
    n_samples: int = _SAMPLES,
    max_switches: int = _MAX_SWITCHES,
) -> SwitchedTrajectory:
    r"""Simulate the nonlinear switched closed loop (18): eq. (14) under the law (16)-(17).

    .. math::

        \dot x = f_i(x), \quad f_1 = f(x, (\tanh \mu_1 PD, 0)),\
        f_2 = f(x, (0, -\tanh \mu_2 PD)), \quad i = 1 \text{ iff } PD \ge 0.

    Parameters
    ----------
    params : PlantParams
    gains : GainsLike
    x0 : array_like, shape (6,)
        Initial state (SI); the paper's ``x̃1(0) = 0.05 m``, the rest 0, by default.
    t_final : float
        Duration [s].
    n_samples : int
        Output samples on a uniform grid (switching instants are added).
    max_switches : int
        Raise RuntimeError beyond this many switches.

    Returns
    -------
    SwitchedTrajectory

    Examples
    --------
    >>> tr = simulate_nonlinear(PlantParams(), PDGains(kp=3e-3, kv=0.24), t_final=2.0, n_samples=5)
    >>> bool(0.0 < tr.x[-1, 0] < 0.05), bool(tr.u.min() >= 0.0)
    (True, True)
    """
    g = PDGains.of(gains)
    c = np.array([g.kp, -g.kv, 0.0, 0.0, 0.0, 0.0])

    def excitation(region: int, x: NDArray[np.float64]) -> NDArray[np.float64]:
        # The region fixes the sign of PD, up to round-off at the switching event itself.
        pd = _pd(g, x)
        u = np.zeros(x.shape[:-1] + (2,))
        if region == 1:
            u[..., 0] = np.tanh(g.mu1 * np.maximum(pd, 0.0))
        else:
            u[..., 1] = -np.tanh(g.mu2 * np.minimum(pd, 0.0))
        return u

    def make(region: int) -> tuple[Callable, Callable]:
        k, mu, sign = region - 1, (g.mu1, g.mu2)[region - 1], (1.0, -1.0)[region - 1]

        def rhs(t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
            return dynamics(x, excitation(region, x), params)

        def jac(t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
            u = excitation(region, x)
            Jx, Ju = jacobian(x, u, params)
            du = sign * mu * (1.0 - np.tanh(mu * _pd(g, x)) ** 2) * c
            return Jx + np.outer(Ju[:, k], du)

        return rhs, jac

    return _simulate("nonlinear (18)", {1: make(1), 2: make(2)}, excitation, g, x0, t_final,
                     n_samples, max_switches)


def simulate_linear(params: PlantParams, gains: GainsLike, x0: ArrayLike = _PAPER_START,
                    t_final: float = _DURATION, *, n_samples: int = _SAMPLES,
                    max_switches: int = _MAX_SWITCHES) -> SwitchedTrajectory:
    r"""Simulate the linearised switched loop (22), ``ẋ = A_i x`` with ``i = 1`` iff ``PD >= 0``.

    Parameters are those of :func:`simulate_nonlinear`; the excitations reported are the
    linearised law ``u1 = μ1 PD`` in region 1 and ``u2 = -μ2 PD`` in region 2.

    Examples
    --------
    >>> tr = simulate_linear(PlantParams(), PDGains(kp=3e-3, kv=0.24), t_final=2.0, n_samples=5)
    >>> bool(0.0 < tr.x[-1, 0] < 0.05)
    True
    """
    g = PDGains.of(gains)
    A1, A2 = closed_loop_matrices(params, g)

    def excitation(region: int, x: NDArray[np.float64]) -> NDArray[np.float64]:
        u = np.zeros(x.shape[:-1] + (2,))
        # Round-off at the switching event may give PD the wrong sign by ~1e-19.
        u[..., region - 1] = np.maximum((g.mu1 if region == 1 else -g.mu2) * _pd(g, x), 0.0)
        return u

    fields = {
        r: ((lambda t, x, A=A: A @ x), (lambda t, x, A=A: A)) for r, A in ((1, A1), (2, A2))
    }
    return _simulate("linearised (22)", fields, excitation, g, x0, t_final, n_samples,
                     max_switches)
