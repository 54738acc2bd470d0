"""The optimal-control "bound" J* on the benchmark's starts, next to the switched LQR (and NMPC):
the best local optimum IPOPT finds for a non-convex problem, not a proven global minimum.

For rest starts at the midpoints of ``n_starts`` equal cells of ``[-start_range, start_range]``
(the benchmark's starts, as in ``baselines/tune_lqr.py``) and the paper's 5 cm case, the script
solves the exact optimal-control problem (``mt_gym.optimal``; cached under ``cache_dir``, so a
rerun or an interrupted run resumes without re-solving), scores the default switched LQR through
the env on the same starts with the same cost, and optionally runs the NMPC policy on the
paper's case. Results go to ``{out_dir}/optimal_bound.{json,md}`` and, with
``--update-readme``, to the marked section of that file, each written atomically.

Run: ``python baselines/optimal_bound.py`` (about a minute; ``--out-dir results/lqr --overwrite
--update-readme docs/controllers.md`` regenerates the committed ones); ``--help`` lists the
arguments.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

import mt_gym
from mt_gym.benchmark.cases import RestStarts
from mt_gym.cli.args import parse_dataclass
from mt_gym.controllers import SwitchedLQR
from mt_gym.cost import BenchmarkCost
from mt_gym.evaluation import rollout
from mt_gym.ids import ENV_ID
from mt_gym.optimal import NMPCPolicy, OptimalControlProblem, solve_batch
from mt_gym.outputs import RESULTS_ROOT, ReportOptions, readme_option, write_json_and_markdown
from mt_gym.plant import PlantParams
from mt_gym.record_paths import recorded_paths
from mt_gym.task import settling_time

DOCS_SECTION = "optimal_bound"


@dataclass
class Args(RestStarts, ReportOptions):
    nmpc_horizon: float = 0.5
    """NMPC prediction horizon [s] (0 skips the NMPC run)"""
    cache_dir: str = "results/optimal/cache"
    """cache of the optimal solutions"""
    out_dir: str = f"{RESULTS_ROOT}/lqr"
    """where the json and md results go (results/lqr holds the committed ones)"""
    update_readme: str = readme_option()
    """markdown file whose marked section receives the summary, e.g. docs/controllers.md ('' to
    skip)"""
    progress: bool = True
    """show a progress bar"""


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass(Args, argv, description=__doc__.splitlines()[0])


def main(args: Args) -> dict:
    args.refuse_existing(("optimal_bound.json", "optimal_bound.md"))
    t0 = time.perf_counter()
    params = PlantParams()
    cost = BenchmarkCost.for_plant(params, effort_weight=args.effort_cost, horizon=args.horizon)
    steps = cost.steps(args.control_dt)
    errors = [*args.rest_errors().tolist(), args.paper_error]
    starts = [np.array([e, 0.0, 0.0, 0.0, 0.0, 0.0]) for e in errors]

    problem = OptimalControlProblem(params=params, control_dt=args.control_dt, cost=cost)
    optimal = solve_batch(starts, problem, cache_dir=args.cache_dir or None,
                          progress=args.progress)

    lqr = SwitchedLQR(control_dt=args.control_dt, params=params)
    env = gym.make(ENV_ID, params=params, control_dt=args.control_dt,
                   horizon=args.horizon, max_episode_steps=steps)
    rows = []
    for e, x0, opt in zip(errors, starts, optimal, strict=True):
        traj = rollout(env, lqr, options={"state": x0})
        rows.append(
            {
                "error": e,
                "optimal_cost": opt.cost,
                "optimal_success": opt.success,
                "optimal_status": opt.status,
                "optimal_iterations": opt.iterations,
                "optimal_solve_time": opt.solve_time,
                "optimal_settling_time": settling_time(opt.times, opt.states[:, 0]),
                "lqr_cost": cost.of_trajectory(traj),
                "lqr_settling_time": traj.settling_time(),
            }
        )
    bench = rows[:-1]
    ok = [r for r in bench if r["optimal_success"]]
    result: dict = {
        "args": recorded_paths(asdict(args), ("cache_dir", "out_dir", "update_readme")),
        "mt_gym_version": mt_gym.__version__,
        "cost": asdict(cost),
        "rows": rows,
        "n_failed": sum(not r["optimal_success"] for r in rows),
        "mean_optimal_cost": float(np.mean([r["optimal_cost"] for r in ok])) if ok else None,
        "mean_lqr_cost_same_starts": float(np.mean([r["lqr_cost"] for r in ok])) if ok else None,
        "paper_case": rows[-1],
    }
    if args.nmpc_horizon > 0:
        policy = NMPCPolicy(horizon=args.nmpc_horizon, params=params, control_dt=args.control_dt,
                            effort_weight=args.effort_cost)
        traj = rollout(env, policy, options={"error": args.paper_error})
        times = np.array(policy.solve_times)
        result["nmpc_paper_case"] = {
            "horizon": args.nmpc_horizon,
            "cost": cost.of_trajectory(traj),
            "terminated": traj.terminated,
            "settling_time": traj.settling_time(),
            "failures": policy.failures,
            "solve_time_mean": float(times.mean()),
            "solve_time_median": float(np.median(times)),
            "solve_time_max": float(times.max()),
        }
    result["wall_time_s"] = time.perf_counter() - t0
    write_json_and_markdown(args.out_dir, "optimal_bound", result, markdown(result), args.update_readme,
                            DOCS_SECTION)
    return result


def _fmt(value: float | None, spec: str = ".5f") -> str:
    return "failed" if value is None else format(value, spec)


def markdown(result: dict) -> str:
    a, paper = result["args"], result["paper_case"]
    lines = [
        "### Optimal-control bound (`baselines/optimal_bound.py`)",
        "",
        f"Best local optimum IPOPT finds for the exact discrete-time problem (non-convex, "
        f"warm-started from the switched LQR, not proven global; multiple shooting, "
        f"excitations held over "
        f"{a['control_dt']} s, bounds [0, 1]², horizon {a['horizon']} s, `ρ = "
        f"{a['effort_cost']}`) against the default switched LQR run through the env, same cost.",
        "",
        f"* Mean J over the {a['n_starts']} rest starts of the LQR's weight search "
        f"(`baselines/tune_lqr.py`) in [-{a['start_range']}, "
        f"{a['start_range']}] m: optimum {_fmt(result['mean_optimal_cost'])} s, switched LQR "
        f"{_fmt(result['mean_lqr_cost_same_starts'])} s; failed solves: {result['n_failed']}.",
        f"* Paper's case ({a['paper_error']} m): optimum {_fmt(paper['optimal_cost'])} s "
        f"(settles to 1 mm in {paper['optimal_settling_time']:.2f} s), LQR "
        f"{paper['lqr_cost']:.5f} s (settles in {paper['lqr_settling_time']:.2f} s).",
    ]
    nmpc = result.get("nmpc_paper_case")
    if nmpc is not None:
        lines.append(
            f"* NMPC with a {nmpc['horizon']} s horizon on the paper's case, through the env: "
            f"J = {nmpc['cost']:.5f} s, settles in {nmpc['settling_time']:.2f} s, "
            f"{nmpc['failures']} failed solves; solve time per step median "
            f"{1e3 * nmpc['solve_time_median']:.1f} ms, max {1e3 * nmpc['solve_time_max']:.1f} ms "
            "(this machine)."
        )
    lines += [
        "",
        "| x̃1(0) [m] | optimal J [s] | LQR J [s] | optimum settles [s] | LQR settles [s] | "
        "IPOPT iterations |",
        "|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['error']:+.3f} | {_fmt(r['optimal_cost'])} | {r['lqr_cost']:.5f} | "
            f"{r['optimal_settling_time']:.2f} | {r['lqr_settling_time']:.2f} | "
            f"{r['optimal_iterations']} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    result = main(parse_args())
    print(
        f"mean J: optimum {result['mean_optimal_cost']} s, LQR "
        f"{result['mean_lqr_cost_same_starts']} s, failed {result['n_failed']}; "
        f"{result['wall_time_s']:.1f} s"
    )
