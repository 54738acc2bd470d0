"""The analytic controllers (the paper's PD and the switched LQR) every benchmark scores the
agents against."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..controllers import Policy, SwitchedLQR, SwitchedTanhPD
from ..cost import BenchmarkCost
from .cases import BenchmarkCase
from .episodes import ControllerRun, run_policy

__all__ = ["analytic_controllers", "analytic_runs"]


def analytic_controllers() -> list[tuple[str, Policy, float]]:
    """``(name, policy, control_dt)`` of the analytic controllers, in table order: the tanh-PD (the paper's
    law, mt_gym's gains) at the
    1 ms it needs (``pd-1ms``), the same PD with the gains the paper's P of eq. (26) points to
    (``pd-p26-1ms``, ``SwitchedTanhPD.from_preset("p26")``), the default PD at the env's 10 ms
    (``pd-10ms``), and the switched LQR at 10 ms (``lqr``)."""
    pd, p26, lqr = SwitchedTanhPD(), SwitchedTanhPD.from_preset("p26"), SwitchedLQR()
    return [("pd-1ms", pd, pd.control_dt), ("pd-p26-1ms", p26, p26.control_dt),
            ("pd-10ms", pd, 0.01), ("lqr", lqr, lqr.control_dt)]


def analytic_runs(cases: list[BenchmarkCase], cost: BenchmarkCost,
                   log: Callable[[str], Any] | None = None) -> list[ControllerRun]:
    """Every controller of :func:`analytic_controllers` on ``cases``."""
    runs = []
    for name, policy, dt in analytic_controllers():
        runs.append(run_policy(name, name, policy, dt, cases, cost))
        if log is not None:
            log(f"{name} done")
    return runs
