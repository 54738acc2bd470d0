"""The paper's case side by side: the paper's tanh-PD law with mt_gym's gains at the 1 ms they
need, the switched LQR, trained
agents and the optimal-control reference ``J*``, scored exactly as the benchmark scores them
(the case ``paper`` of :func:`~mt_gym.benchmark.benchmark_cases`, ``x̃1(0) = 0.05 m`` at rest,
:class:`~mt_gym.cost.BenchmarkCost` over 3 s). ``mt-gym demo`` prints :func:`paper_case_table`
and plots the runs with :func:`mt_gym.benchmark.report.plot_paper_case`.

``J*`` is read from a cache of :mod:`mt_gym.optimal` only (the committed
``results/benchmark/optimal_cache`` holds it): nothing is solved and nothing is written. It is
the best local optimum IPOPT finds for a non-convex problem, warm-started from the switched
LQR, not a proven global minimum.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..cost import BenchmarkCost
from .analytic import analytic_controllers
from .cases import BenchmarkCase, benchmark_cases
from .episodes import ControllerRun, run_agent, run_optimal, run_policy
from .learned import ScoredAgent
from .tables import format_number

__all__ = ["paper_case", "paper_case_runs", "paper_case_rows", "paper_case_table"]

#: The analytic controllers of :func:`~mt_gym.benchmark.analytic.analytic_controllers` shown.
PAPER_CASE_CONTROLLERS = ("pd-1ms", "lqr")


def paper_case() -> BenchmarkCase:
    """The benchmark's first case, ``paper``."""
    return benchmark_cases(n_random=0)[0]


def paper_case_runs(agents: Sequence[ScoredAgent] = (), optimal_cache: str | Path = "",
                    controllers: Sequence[str] = PAPER_CASE_CONTROLLERS,
                    ) -> list[ControllerRun]:
    """The analytic ``controllers``, then each agent, then ``J*`` from ``optimal_cache`` ('' leaves
    it out; a cache without the case gives a ``missing`` row), on the paper's case.

    Raises
    ------
    ValueError
        If a controller is not one of the benchmark's analytic controllers.
    """
    cost, cases = BenchmarkCost(), [paper_case()]
    known = {name: (policy, dt) for name, policy, dt in analytic_controllers()}
    unknown = [name for name in controllers if name not in known]
    if unknown:
        raise ValueError(f"controllers: {unknown} are not among the benchmark's {list(known)}")
    runs = [run_policy(name, name, *known[name], cases, cost) for name in controllers]
    runs += [run_agent(agent, cases, cost) for agent in agents]
    if optimal_cache:
        runs.append(run_optimal(cases, cost, optimal_cache, progress=False,
                                solve_missing=False))
    return runs


def paper_case_rows(runs: Sequence[ControllerRun]) -> list[dict[str, Any]]:
    """Per run: ``name``, ``status``, ``J`` [s], ``ratio`` (``J / J*``, NaN without ``J*``),
    ``settling_time`` [s], ``final_error`` (``|x̃1(T)|`` [m]) and ``success`` (bool), on the
    paper's case."""
    opt = next((r.rows[0] for r in runs if r.family == "optimal"), None)
    j_star = opt["J"] if opt is not None and opt["status"] == "ok" else math.nan
    rows = []
    for run in runs:
        row, traj = run.rows[0], run.trajectories.get("paper")
        rows.append({
            "name": run.name, "status": row["status"], "J": row["J"],
            "ratio": row["J"] / j_star, "settling_time": row["settling_time"],
            "final_error": math.nan if traj is None else abs(float(traj.states[-1, 0])),
            "success": bool(row["success"] == 1.0),
        })
    return rows


def _mm(x: float) -> str:
    """A distance [m] in mm to the micrometre (``–`` if missing): the error the table shows
    ranges from round-off to centimetres."""
    return "–" if math.isnan(x) else f"{1e3 * x:.3f}"


def paper_case_table(runs: Sequence[ControllerRun]) -> str:
    """:func:`paper_case_rows` as an aligned Markdown table (``–``: not available, the run's
    status beside its name; ``∞``: does not settle within the horizon)."""
    head = ("controller", "J [s]", "J / J*", "settling [s]", "final |x̃1| [mm]", "success")
    body = []
    for r in paper_case_rows(runs):
        ok = r["status"] == "ok"
        body.append((r["name"] if ok else f"{r['name']} ({r['status']})",
                     format_number(r["J"]), format_number(r["ratio"]),
                     format_number(r["settling_time"]), _mm(r["final_error"]),
                     ("yes" if r["success"] else "no") if ok else "–"))
    widths = [max(len(row[k]) for row in (head, *body)) for k in range(len(head))]
    lines = ["| " + " | ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) + " |"
             for row in (head, *body)]
    lines.insert(1, "|" + "|".join("-" * (w + 2) for w in widths) + "|")
    return "\n".join(lines)
