"""Running a policy, or the optimal-control reference J*, over a set of cases: one row per case.

Every controller goes through :func:`mt_gym.evaluation.rollout` on an env made by
:func:`make_scoring_env` and is scored by :func:`mt_gym.benchmark.metrics.episode_metrics`; the
benchmark, the robustness benchmark, the training validation and the sweep all use these
functions, so a number means the same wherever it appears.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from ..controllers import CoarseControlPeriodWarning, Predictor
from ..cost import BenchmarkCost
from ..evaluation import Trajectory, rollout
from ..ids import ENV_ID
from .cases import BenchmarkCase
from .learned import ScoredAgent, agent_control_dt, agent_family
from .metrics import METRIC_NAMES, episode_metrics

if TYPE_CHECKING:  # casadi, the opt extra, is imported only when solving
    from ..optimal.result import OptimalResult

__all__ = ["ControllerRun", "make_scoring_env", "run_agent", "run_policy", "run_optimal",
           "score_states"]


class ProgressLog:
    """Timestamped progress lines on stdout (``[  12.3 s] text``), silent when disabled."""

    def __init__(self, enabled: bool) -> None:
        self.enabled, self.start = enabled, time.perf_counter()

    def elapsed(self) -> float:
        """Seconds since the log was made."""
        return time.perf_counter() - self.start

    def __call__(self, text: str) -> None:
        if self.enabled:
            print(f"[{self.elapsed():6.1f} s] {text}", flush=True)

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


def make_scoring_env(control_dt: float, horizon: float, env_id: str = ENV_ID,
                     env_kwargs: Mapping[str, Any] | None = None) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)`` at ``control_dt`` over ``horizon``, with the
    ``TimeLimit`` set to ``round(horizon / control_dt)`` steps."""
    import mt_gym  # noqa: F401  (registers the ids)

    return gym.make(env_id, control_dt=control_dt, horizon=horizon,
                    max_episode_steps=round(horizon / control_dt), **dict(env_kwargs or {}))


def _row(case: BenchmarkCase, status: str, control_dt: float,
         metrics: dict[str, float] | None, terminated: bool | None) -> dict[str, Any]:
    row: dict[str, Any] = {"case": case.name, "status": status, "control_dt": control_dt,
                           "terminated": terminated}
    for m in METRIC_NAMES:
        row[m] = float("nan") if metrics is None else metrics[m]
    return row


def run_policy(name: str, family: str, policy: Predictor, control_dt: float,
               cases: list[BenchmarkCase], cost: BenchmarkCost,
               seed: int | None = None, *, env_id: str = ENV_ID,
               env_kwargs: Mapping[str, Any] | None = None,
               wrapper: Callable[[gym.Env], gym.Env] | None = None,
               episode_seeds: Sequence[int] | None = None,
               keep_trajectories: bool = True) -> ControllerRun:
    """Roll ``policy`` out from every case at ``control_dt``.

    By default on the plain env, unseeded (it draws nothing from a given start state). The
    keywords select another task: ``gym.make(env_id, **env_kwargs)`` (:func:`make_scoring_env`),
    then ``wrapper(env)``; the ``k``-th case's reset is seeded with ``episode_seeds[k]`` (so a
    variant that draws, such as sensor noise, reproduces). ``seed`` is the controller's
    (training) seed, a label. ``keep_trajectories=False`` keeps only the metrics.
    """
    if episode_seeds is not None and len(episode_seeds) != len(cases):
        raise ValueError(f"episode_seeds has {len(episode_seeds)} seeds for {len(cases)} cases")
    run = ControllerRun(name, family, seed)
    env = make_scoring_env(control_dt, cost.horizon, env_id, env_kwargs)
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


def run_agent(agent: ScoredAgent, cases: list[BenchmarkCase], cost: BenchmarkCost,
              family: str | None = None) -> ControllerRun:
    """:func:`run_policy` of a handed-over agent at the control period it was trained at,
    labelled by its name, its family (``family``, default
    :func:`~mt_gym.benchmark.learned.agent_family`) and its training seed."""
    cfg = agent.config or {}
    return run_policy(agent.name, family or agent_family(cfg), agent, agent_control_dt(agent),
                      cases, cost, seed=int(cfg["seed"]))


def run_optimal(cases: list[BenchmarkCase], cost: BenchmarkCost, cache_dir: str | Path,
                control_dt: float = 0.01, progress: bool = True,
                solve_missing: bool = True) -> ControllerRun:
    """The optimal-control reference ``J*`` on every case (``failed`` / ``missing`` where
    unavailable): the best local optimum IPOPT finds for a non-convex problem, warm-started
    from the switched LQR, not a proven global minimum (:mod:`mt_gym.optimal.problem`).

    It is the solver's trajectory (each 10 ms interval re-checked with the numpy exact step),
    not an env rollout: replaying an open-loop sequence through the unstable plant would
    amplify round-off by ``exp(19.2 t)``. ``solve_missing=False`` only reads ``cache_dir``
    (:func:`mt_gym.optimal.load_cached`): a case it lacks is ``missing``, nothing is solved and
    the cache is left as it is.
    """
    run = ControllerRun("optimal", "optimal")
    start = time.perf_counter()
    results: Sequence[OptimalResult | None]
    try:
        from ..optimal import OptimalControlProblem, load_cached, solve_batch

        problem = OptimalControlProblem(control_dt=control_dt, cost=cost)
        states = [c.state for c in cases]
        results = (solve_batch(states, problem, cache_dir=cache_dir, progress=progress)
                   if solve_missing else load_cached(states, problem, cache_dir=cache_dir))
    except Exception as exc:  # noqa: BLE001 - any failure of the bound is reported, not hidden
        warnings.warn(f"optimal-control reference unavailable: {exc!r}", stacklevel=2)
        results = [None] * len(cases)
    for case, res in zip(cases, results, strict=True):
        if res is None:
            run.rows.append(_row(case, "missing", control_dt, None, None))
            run.trajectories[case.name] = None
            continue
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


def score_states(policy: Predictor, states: np.ndarray, env: gym.Env,
                 cost: BenchmarkCost) -> dict[str, np.ndarray]:
    """Roll ``policy`` out in ``env`` from each state: return, length, ``J``, success (the
    training validation's scores, ``evaluations.npz``)."""
    out: dict[str, list[float]] = {"returns": [], "lengths": [], "costs": [], "successes": []}
    for x0 in states:
        traj = rollout(env, policy, options={"state": x0})
        m = episode_metrics(traj, cost)
        out["returns"].append(float(traj.rewards.sum()))
        out["lengths"].append(len(traj.actions))
        out["costs"].append(m["J"])
        out["successes"].append(m["success"])
    return {k: np.array(v) for k, v in out.items()}
