r"""Per-episode metrics in physical units, from a :class:`mt_gym.evaluation.Trajectory`.

With ``h`` the control period, ``x̃1`` sampled at ``t_k = k h`` and ``u`` held over each
period:

==================  ==========================================================================
``success``         not terminated and ``|x̃1(t_k)| < band`` (1 mm) for every ``t_k >= T - 0.5 s``
``J``               :meth:`mt_gym.cost.BenchmarkCost.of_trajectory` [s]
``ise``             ``∫ x̃1² dt`` [m² s], trapezoidal (:meth:`Trajectory.ise`)
``iae``             ``∫ |x̃1| dt`` [m s], trapezoidal
``settling_time``   first time after which ``|x̃1| <= band`` for good [s] (``inf`` if never)
``overshoot``       ``max(0, max_k -sign(x̃1(0)) x̃1(t_k))`` [m]: the largest excursion past the
                    target (``max |x̃1|`` if ``x̃1(0) = 0``)
``effort``          ``∫ (u1² + u2²) dt = h Σ (u1² + u2²)`` [s]
``coactivation``    ``∫ min(u1, u2) dt = h Σ min(u1, u2)`` [s]
``rms_final``       ``sqrt(mean x̃1(t_k)²)`` over ``t_k >= T - 1 s`` [m], the tracking error
                    of the last second (``inf`` if terminated)
==================  ==========================================================================

A terminated episode is integrated over the samples it has (``J`` adds the termination
charge); it never counts as a success.
"""

from __future__ import annotations

import math

import numpy as np

from ..checks import require_positive
from ..cost import BenchmarkCost
from ..evaluation import Trajectory

__all__ = ["METRIC_NAMES", "episode_metrics"]

SUCCESS_BAND = 1e-3
SUCCESS_WINDOW = 0.5
#: Metric names, in the order of the csv columns.
METRIC_NAMES = ("success", "J", "ise", "iae", "settling_time", "overshoot", "effort", "coactivation",
                "rms_final")
#: Window [s] of ``rms_final``.
RMS_WINDOW = 1.0


def episode_metrics(
    trajectory: Trajectory,
    cost: BenchmarkCost,
    band: float = SUCCESS_BAND,
    window: float = SUCCESS_WINDOW,
) -> dict[str, float]:
    """The metrics of the module docstring for one episode.

    Parameters
    ----------
    trajectory : Trajectory
        One full-horizon (or terminated) episode.
    cost : BenchmarkCost
        Defines ``J`` and the horizon ``T``.
    band : float
        Success and settling band [m], positive.
    window : float
        Final window [s] over which the error must stay in the band, in ``(0, T]``.

    Returns
    -------
    dict
        ``success`` as 0.0 / 1.0, the others as floats.

    Raises
    ------
    ValueError
        For a non-positive ``band`` or a ``window`` outside ``(0, T]``.
    """
    require_positive("band", band)
    if not (math.isfinite(window) and 0 < window <= cost.horizon):
        raise ValueError(f"window must lie in (0, {cost.horizon}], got {window!r}")
    t = trajectory.times
    e = trajectory.states[:, 0]
    u = trajectory.actions
    h = trajectory.control_dt
    final = t >= cost.horizon - window - 1e-9 * cost.horizon
    last_second = t >= cost.horizon - min(RMS_WINDOW, cost.horizon) - 1e-9 * cost.horizon
    success = (not trajectory.terminated) and bool(np.all(np.abs(e[final]) < band)) \
        and bool(final.any())
    e0 = e[0]
    past = -np.sign(e0) * e if e0 != 0 else np.abs(e)
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.isfinite(e)
        iae = float(np.trapezoid(np.abs(e[finite]), t[finite]))
        return {
            "success": float(success),
            "J": cost.of_trajectory(trajectory),
            "ise": trajectory.ise(),
            "iae": iae,
            "settling_time": trajectory.settling_time(band) if not trajectory.terminated
            else math.inf,
            "overshoot": float(max(0.0, np.nanmax(past))),
            "effort": float(h * np.sum(u**2)),
            "coactivation": float(h * np.sum(np.minimum(u[:, 0], u[:, 1]))),
            "rms_final": math.inf if trajectory.terminated or not last_second.any()
            else float(np.sqrt(np.mean(e[last_second] ** 2))),
        }
