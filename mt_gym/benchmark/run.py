"""``mt-gym benchmark``: every controller on every held-out case, one cost, one table.

Controllers (all through :func:`mt_gym.evaluation.rollout` on the plain env, 3 s horizon, scored
by :class:`mt_gym.cost.BenchmarkCost` and :func:`mt_gym.benchmark.metrics.episode_metrics`):

* ``pd-1ms``: the paper's switched tanh-PD law with mt_gym's gains (the paper's table is lost) at
  the control period they need (1 ms, 3000 steps);
* ``pd-p26-1ms``: the same PD with the gains the paper's P of eq. (26) points to
  (``SwitchedTanhPD.from_preset("p26")``), at 1 ms;
* ``pd-10ms``: the same PD sampled at the env's 10 ms (it diverges);
* ``lqr``: the switched LQR at 10 ms;
* ``ppo-{seed}``, ``sac-{seed}``: the agents handed over (``mt-gym benchmark`` loads every agent
  found in ``{agents_dir}/{algo}/{env}_{seed}/`` with :func:`mt_gym.rl.loading.load_agents`);
* ``optimal``: the optimal-control reference J* (:func:`mt_gym.benchmark.episodes.run_optimal`,
  cached in ``optimal_cache``): the best local optimum IPOPT finds for a non-convex problem,
  warm-started from the switched LQR, not a proven global minimum. A failed solve, or a
  missing CasADi, is reported as ``failed`` / ``missing``, never as a number.

Outputs in ``out_dir`` (each written atomically): ``benchmark.csv`` (one row per controller x
case), ``benchmark.md`` (summary), ``summary.json``, ``trajectories.npz`` (the paper's case, or
all cases with ``--save-trajectories all``), ``paper_case.png``, ``cost_vs_bound.png``,
``learning_curves.png``; ``intervals.md``, ``intervals.json`` and ``performance_profiles.png``
(the families over their seeds, :mod:`mt_gym.benchmark.intervals`); and the README block
between ``<!-- benchmark:start -->`` and ``<!-- benchmark:end -->``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..cost import BenchmarkCost
from .analytic import analytic_runs
from .cases import first_cases
from .config import OUTPUTS, BenchmarkConfig
from .episodes import ProgressLog, run_agent, run_optimal
from .learned import ScoredAgent
from .report import write_outputs

__all__ = ["run_benchmark"]


def run_benchmark(config: BenchmarkConfig,
                  agents: Sequence[ScoredAgent] = ()) -> dict[str, Any]:
    """Run every controller on every case and write the outputs (module docstring).

    Parameters
    ----------
    config : BenchmarkConfig
    agents : sequence of ScoredAgent
        The trained agents to score besides the analytic controllers (the hook through which
        :func:`mt_gym.rl.loading.load_agents` hands them over; none by default).

    Returns
    -------
    dict
        The summary (also ``summary.json``).
    """
    config.refuse_existing(OUTPUTS)
    cost, log = BenchmarkCost(), ProgressLog(config.progress)
    cases = first_cases(config.n_random, config.seed, config.max_cases)

    runs = analytic_runs(cases, cost, log)
    for agent in agents:
        runs.append(run_agent(agent, cases, cost))
        log(f"{agent.name} done")
    if config.optimal:
        runs.append(run_optimal(cases, cost, config.optimal_cache, progress=config.progress))
        log("optimal done")
    summary = write_outputs(runs, cases, cost, config, list(agents),
                            wall_time=log.elapsed())
    log(f"outputs written to {config.out_dir}")
    return summary
