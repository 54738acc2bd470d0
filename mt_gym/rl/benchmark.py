"""``mt-gym benchmark``: every controller on every held-out case, one cost, one table.

Controllers (all through :func:`mt_gym.evaluation.rollout` on the plain env, 3 s horizon, scored
by :class:`mt_gym.cost.BenchmarkCost` and :func:`mt_gym.rl.metrics.episode_metrics`):

* ``pd-1ms``: the paper's switched tanh-PD at the control period it needs (1 ms, 3000 steps);
* ``pd-p26-1ms``: the same PD with the gains the paper's P of eq. (26) points to
  (``SwitchedTanhPD.from_preset("p26")``), at 1 ms;
* ``pd-10ms``: the same PD sampled at the env's 10 ms (it diverges);
* ``lqr``: the switched LQR at 10 ms;
* ``ppo-{seed}``, ``sac-{seed}``: every agent found in ``{agents_dir}/{algo}/{env}_{seed}/``;
* ``optimal``: the optimal-control bound J* (:func:`mt_gym.optimal.solve_batch`, cached in
  ``optimal_cache``): the best local optimum IPOPT finds for a non-convex problem,
  warm-started from the switched LQR, not a proven global minimum. It is the solver's
  trajectory (each 10 ms interval re-checked with the
  numpy exact step), not an env rollout: replaying an open-loop sequence through the unstable
  plant would amplify round-off by ``exp(19.2 t)``. A failed solve, or a missing CasADi, is
  reported as ``failed`` / ``missing``, never as a number.

Outputs in ``out_dir`` (each written atomically): ``benchmark.csv`` (one row per controller x
case), ``benchmark.md`` (summary), ``summary.json``, ``trajectories.npz`` (the paper's case, or
all cases with ``--save-trajectories all``), ``paper_case.png``, ``cost_vs_bound.png``,
``learning_curves.png``; and the README block between ``<!-- benchmark:start -->`` and
``<!-- benchmark:end -->``.
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ..cli_args import flag_help, parse_dataclass
from ..controllers import SwitchedLQR, SwitchedTanhPD
from ..controllers.pd import CoarseControlPeriodWarning
from ..cost import BenchmarkCost
from ..evaluation import Trajectory, rollout
from . import ENV_ID
from .cases import BENCHMARK_SEED, BenchmarkCase, first_cases
from .metrics import METRICS, episode_metrics

__all__ = ["BenchmarkArgs", "ControllerRun", "run_benchmark", "run_policy", "main", "find_agents",
           "make_env", "agent_control_dt"]


@dataclass
class BenchmarkArgs:
    """Arguments of the benchmark (each field is a ``--flag``)."""

    agents_dir: str = field(default="agents", metadata=flag_help(
        "folder with {algo}/{env}_{seed}/ agents ('' for none)"))
    algos: tuple[str, ...] = field(default=("ppo", "sac"), metadata=flag_help("agent algorithms"))
    out_dir: str = field(default="results/benchmark", metadata=flag_help("output folder"))
    optimal_cache: str = field(default="results/benchmark/optimal_cache", metadata=flag_help(
        "cache of the optimal-control solutions"))
    optimal: bool = field(default=True, metadata=flag_help("include the optimal-control bound"))
    readme: str = field(default="README.md", metadata=flag_help(
        "README whose benchmark block is rewritten ('' to skip)"))
    n_random: int = field(default=39, metadata=flag_help("random cases (besides the 21 fixed)"))
    seed: int = field(default=BENCHMARK_SEED, metadata=flag_help("seed of the random cases"))
    max_cases: int = field(default=0, metadata=flag_help("use only the first N cases (0: all)"))
    save_trajectories: str = field(default="paper", metadata=flag_help(
        "trajectories to save: paper, all or none"))
    progress: bool = field(default=True, metadata=flag_help("show progress"))
    threads: int = field(default=1, metadata=flag_help("torch CPU threads"))

    def __post_init__(self) -> None:
        if self.save_trajectories not in ("paper", "all", "none"):
            raise ValueError("save_trajectories must be 'paper', 'all' or 'none', got "
                             f"{self.save_trajectories!r}")
        for name in ("n_random", "max_cases"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")


@dataclass
class ControllerRun:
    """The episodes of one controller on every case.

    Attributes
    ----------
    name : str
        ``pd-1ms``, ``lqr``, ``ppo-1``, ``optimal``, ...
    family : str
        ``pd-1ms``, ``pd-10ms``, ``lqr``, ``ppo``, ``sac`` or ``optimal``: the seeds of an
        algorithm share a family.
    seed : int or None
    rows : list of dict
        Per case: ``case``, ``status`` (``ok``, ``failed``, ``missing``), ``terminated``,
        ``control_dt`` and the metrics.
    trajectories : dict
        Case name -> :class:`Trajectory` (``None`` where there is none).
    """

    name: str
    family: str
    seed: int | None = None
    rows: list[dict[str, Any]] = field(default_factory=list)
    trajectories: dict[str, Trajectory | None] = field(default_factory=dict)
    wall_time: float = 0.0


def make_env(control_dt: float, horizon: float, env_id: str = ENV_ID,
             env_kwargs: Mapping[str, Any] | None = None) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)`` at ``control_dt`` over ``horizon``, with the
    ``TimeLimit`` set to ``round(horizon / control_dt)`` steps."""
    import mt_gym  # noqa: F401

    return gym.make(env_id, control_dt=control_dt, horizon=horizon,
                    max_episode_steps=round(horizon / control_dt), **dict(env_kwargs or {}))


def agent_control_dt(agent: Any) -> float:
    """The control period an agent was trained at (its config's ``env_kwargs``, else 10 ms)."""
    cfg = agent.config or {}
    return float(((cfg.get("hyperparams") or {}).get("env_kwargs") or {})
                 .get("control_dt", 0.01))


def _row(case: BenchmarkCase, status: str, control_dt: float,
         metrics: dict[str, float] | None, terminated: bool | None) -> dict[str, Any]:
    row: dict[str, Any] = {"case": case.name, "status": status, "control_dt": control_dt,
                           "terminated": terminated}
    for m in METRICS:
        row[m] = float("nan") if metrics is None else metrics[m]
    return row


def run_policy(name: str, family: str, policy: Any, control_dt: float,
               cases: list[BenchmarkCase], cost: BenchmarkCost,
               seed: int | None = None, *, env_id: str = ENV_ID,
               env_kwargs: Mapping[str, Any] | None = None,
               wrapper: Callable[[gym.Env], gym.Env] | None = None,
               episode_seeds: Sequence[int] | None = None,
               keep_trajectories: bool = True) -> ControllerRun:
    """Roll ``policy`` out from every case at ``control_dt``.

    By default on the plain env, unseeded (it draws nothing from a given start state). The
    keywords select another task: ``gym.make(env_id, **env_kwargs)`` (:func:`make_env`), then
    ``wrapper(env)``; the ``k``-th case's reset is seeded with ``episode_seeds[k]`` (so a variant
    that draws, such as sensor noise, reproduces). ``seed`` is the controller's (training) seed,
    a label. ``keep_trajectories=False`` keeps only the metrics.
    """
    if episode_seeds is not None and len(episode_seeds) != len(cases):
        raise ValueError(f"episode_seeds has {len(episode_seeds)} seeds for {len(cases)} cases")
    run = ControllerRun(name, family, seed)
    env = make_env(control_dt, cost.horizon, env_id, env_kwargs)
    if wrapper is not None:
        env = wrapper(env)
    start = time.perf_counter()
    try:
        for k, case in enumerate(cases):
            reset_seed = None if episode_seeds is None else int(episode_seeds[k])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CoarseControlPeriodWarning)
                traj = rollout(env, policy, seed=reset_seed, options={"state": case.state})
            metrics = episode_metrics(traj, cost)
            run.rows.append(_row(case, "ok", control_dt, metrics, traj.terminated))
            if keep_trajectories:
                run.trajectories[case.name] = traj
    finally:
        env.close()
    run.wall_time = time.perf_counter() - start
    return run


def run_optimal(cases: list[BenchmarkCase], cost: BenchmarkCost, cache_dir: str | Path,
                control_dt: float = 0.01, progress: bool = True) -> ControllerRun:
    """The optimal-control bound on every case (``failed`` / ``missing`` where unavailable)."""
    run = ControllerRun("optimal", "optimal")
    start = time.perf_counter()
    try:
        from ..optimal import OptimalControlProblem, solve_batch

        problem = OptimalControlProblem(control_dt=control_dt, cost=cost)
        results = solve_batch([c.state for c in cases], problem, cache_dir=cache_dir,
                              progress=progress)
    except Exception as exc:  # noqa: BLE001 - any failure of the bound is reported, not hidden
        warnings.warn(f"optimal-control bound unavailable: {exc!r}", stacklevel=2)
        for case in cases:
            run.rows.append(_row(case, "missing", control_dt, None, None))
            run.trajectories[case.name] = None
        return run
    for case, res in zip(cases, results, strict=True):
        if not res.success:
            run.rows.append(_row(case, "failed", control_dt, None, None))
            run.trajectories[case.name] = None
            continue
        n = len(res.excitations)
        traj = Trajectory(times=res.times, states=res.states, actions=res.excitations,
                          rewards=np.zeros(n), terminated=False, truncated=True)
        metrics = episode_metrics(traj, cost)
        run.rows.append(_row(case, "ok", control_dt, metrics, False))
        run.trajectories[case.name] = traj
    run.wall_time = time.perf_counter() - start
    return run


def find_agents(agents_dir: str | Path, algos: tuple[str, ...], env_id: str = ENV_ID,
                ) -> list[Path]:
    """Agent folders ``{agents_dir}/{algo}/{env_id}_{seed}/`` that hold a model, sorted."""
    found = []
    for algo in algos:
        folders = Path(agents_dir, algo).glob(f"{env_id}_*")
        found += sorted((p for p in folders if (p / f"{env_id}.zip").is_file()),
                        key=lambda p: int(p.name.rsplit("_", 1)[1]))
    return found


def run_benchmark(args: BenchmarkArgs) -> dict[str, Any]:
    """Run every controller on every case and write the outputs (module docstring).

    Returns
    -------
    dict
        The summary (also ``summary.json``).
    """
    from .report import write_outputs

    cost = BenchmarkCost()
    cases = first_cases(args.n_random, args.seed, args.max_cases)
    t0 = time.perf_counter()
    runs: list[ControllerRun] = []

    def log(text: str) -> None:
        if args.progress:
            print(f"[{time.perf_counter() - t0:6.1f} s] {text}", flush=True)

    pd, p26 = SwitchedTanhPD(), SwitchedTanhPD.from_preset("p26")
    for name, policy, dt in (("pd-1ms", pd, pd.control_dt), ("pd-p26-1ms", p26, p26.control_dt),
                             ("pd-10ms", pd, 0.01)):
        runs.append(run_policy(name, name, policy, dt, cases, cost))
        log(f"{name} done")
    lqr = SwitchedLQR()
    runs.append(run_policy("lqr", "lqr", lqr, lqr.control_dt, cases, cost))
    log("lqr done")
    agent_dirs = find_agents(args.agents_dir, args.algos) if args.agents_dir else []
    if agent_dirs:
        import torch

        from .agent import load_agent

        torch.set_num_threads(args.threads)
        for folder in agent_dirs:
            agent = load_agent(folder)
            cfg = agent.config or {}
            dt = agent_control_dt(agent)
            runs.append(run_policy(agent.name, str(cfg["algo"]), agent, dt, cases, cost,
                                   seed=int(cfg["seed"])))
            log(f"{agent.name} done")
    if args.optimal:
        runs.append(run_optimal(cases, cost, args.optimal_cache, progress=args.progress))
        log("optimal done")
    summary = write_outputs(runs, cases, cost, args, agent_dirs,
                            wall_time=time.perf_counter() - t0)
    log(f"outputs written to {args.out_dir}")
    return summary


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``mt-gym benchmark`` and ``baselines/benchmark.py``."""
    args = parse_dataclass(BenchmarkArgs, argv, description=__doc__.splitlines()[0],
                           prog="mt-gym benchmark")
    summary = run_benchmark(args)
    print(json.dumps({k: summary[k] for k in ("n_cases", "wall_time_s")}, indent=None))
    return 0
