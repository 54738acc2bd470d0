"""Weight search for the switched LQR (``mt_gym.controllers.SwitchedLQR``) on the benchmark cost.

For every pair (velocity weight ``q_v``, effort weight ``r``) on a log grid, with ``q_e = 1``
(only ratios matter), the script designs the discrete LQR at the env's control period, runs the
nonlinear plant (exact zero-order hold, excitations clipped, the env's termination rule) from
rest at

* the benchmark starts: the midpoints of ``n_starts`` equal cells of ``[-start_range,
  start_range]`` (the env's start distribution), scored by the mean benchmark cost ``J``;
* the region-of-attraction probe: rest errors on a fine grid over the whole feasible range; the
  radius is the largest ``e`` such that every probe with ``|x̃1(0)| <= e`` stays feasible and
  ends within ``settle_band`` of the target.

The default weights are the design with the lowest mean ``J`` among those whose radius covers
the whole probe grid (if none does: the largest radius, then the lowest ``J``). Results go to
``{out_dir}/tune_lqr.{json,md}`` and, with ``--update-readme``, to the marked section of that
file, each written atomically.

Run: ``python baselines/tune_lqr.py`` (a few seconds; ``--out-dir results/lqr --overwrite
--update-readme docs/controllers.md`` regenerates the committed ones); ``--help`` lists the
arguments.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import mt_gym
from mt_gym.benchmark.cases import RestStarts
from mt_gym.cli.args import parse_dataclass
from mt_gym.controllers import LQRWeights, SwitchedLQR
from mt_gym.cost import BenchmarkCost
from mt_gym.evaluation import rollout
from mt_gym.ids import ENV_ID
from mt_gym.outputs import RESULTS_ROOT, ReportOptions, readme_option, write_json_and_markdown
from mt_gym.plant import PlantParams, exact_step
from mt_gym.record_paths import recorded_paths
from mt_gym.task import TerminationLimits, is_terminated, settling_time

DOCS_SECTION = "tune_lqr"


@dataclass
class Args(RestStarts, ReportOptions):
    velocity_weights: list[float] = field(
        default_factory=lambda: [0.0, *np.logspace(-2, 2, 17).round(6).tolist()]
    )
    """grid of ``q_v`` (weight of ``(x2 / 1 m/s)²``)"""
    effort_weights: list[float] = field(
        default_factory=lambda: np.logspace(-3, 2, 16).round(6).tolist()
    )
    """grid of ``r`` (weight of ``w²``)"""
    n_probe: int = 54
    """number of region-of-attraction probes over the feasible range"""
    settle_band: float = 1e-3
    """|x̃1| [m] within which a run must end to count as converged"""
    out_dir: str = f"{RESULTS_ROOT}/lqr"
    """where the json and md results go (results/lqr holds the committed ones)"""
    update_readme: str = readme_option()
    """markdown file whose marked section receives the summary, e.g. docs/controllers.md ('' to
    skip)"""


def parse_args(argv: list[str] | None = None) -> Args:
    return parse_dataclass(Args, argv, description=__doc__.splitlines()[0])


def simulate(
    controller: SwitchedLQR,
    errors: NDArray[np.float64],
    steps: int,
    params: PlantParams,
    limits: TerminationLimits,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Closed loop from rest at each error, batched, with the env's step and termination rule.

    Returns states (B, steps + 1, 6), actions (B, steps, 2) and the termination step (0: none).
    A terminated run is frozen at its last state: the cost ignores what follows.
    """
    step = exact_step(params, controller.control_dt)
    x = np.zeros((len(errors), 6))
    x[:, 0] = errors
    states, actions = [x], []
    term_step = np.zeros(len(errors), dtype=np.int64)
    for k in range(1, steps + 1):
        u = controller.excitation(x)
        alive = term_step == 0
        with np.errstate(all="ignore"):
            x_next = step(x, u)
        newly = alive & is_terminated(x_next, params, limits)
        term_step[newly] = k
        x = np.where((term_step == 0)[:, None], x_next, x)
        states.append(x)
        actions.append(u)
    return np.stack(states, axis=1), np.stack(actions, axis=1), term_step


def converged(
    states: NDArray[np.float64], term_step: NDArray[np.int64], band: float
) -> NDArray[np.bool_]:
    return (term_step == 0) & (np.abs(states[:, -1, 0]) <= band)


def _problem(args: Args) -> tuple[PlantParams, TerminationLimits, BenchmarkCost, int,
                                  NDArray[np.float64], NDArray[np.float64]]:
    """The plant, limits, cost, episode length, rest starts and attraction probes of a search."""
    params = PlantParams()
    cost = BenchmarkCost.for_plant(params, effort_weight=args.effort_cost, horizon=args.horizon)
    bound = params.error_bound
    half = (np.arange(args.n_probe // 2) + 1) / (args.n_probe // 2) * bound * (1 - 1e-6)
    probes = np.concatenate((-half[::-1], half))
    return (params, TerminationLimits(), cost, cost.steps(args.control_dt), args.rest_errors(),
            probes)


def search_rows(args: Args) -> list[dict]:
    """One row per weight pair of the grid whose Riccati equation has a stabilising solution."""
    params, limits, cost, steps, starts, probes = _problem(args)
    bound = params.error_bound
    rows = []
    for q_v in args.velocity_weights:
        for r in args.effort_weights:
            weights = LQRWeights(error=1.0, velocity=q_v, effort=r)
            try:
                lqr = SwitchedLQR(weights, args.control_dt, params)
            except ValueError:
                continue
            errs = np.concatenate((starts, probes, [args.paper_error]))
            X, U, T = simulate(lqr, errs, steps, params, limits)
            J = cost.evaluate_batch(X[..., 0], U, args.control_dt, T)
            ok = converged(X, T, args.settle_band)
            n_s, n_p = len(starts), len(probes)
            probe_ok = ok[n_s : n_s + n_p]
            failing = np.abs(probes[~probe_ok])
            radius = float(bound if failing.size == 0 else
                           np.abs(probes)[np.abs(probes) < failing.min()].max(initial=0.0))
            rows.append(
                {
                    "velocity_weight": q_v,
                    "effort_weight": r,
                    "gain": lqr.gain[0].tolist(),
                    # LAPACK's eigenvalues differ by CPU in the last digits: 10 are kept
                    "spectral_radius": float(
                        f"{np.abs(lqr.closed_loop_eigenvalues()).max():.10g}"),
                    "mean_cost": float(J[:n_s].mean()),
                    "starts_diverged": int((~ok[:n_s]).sum()),
                    "attraction_radius": radius,
                    "covers_feasible_range": bool(failing.size == 0),
                    "paper_case_cost": float(J[-1]),
                    "paper_case_settling_time": settling_time(
                        args.control_dt * np.arange(len(X[-1])), X[-1, :, 0], args.settle_band
                    ),
                }
            )
    return rows


def main(args: Args) -> dict:
    args.refuse_existing(("tune_lqr.json", "tune_lqr.md"))
    t0 = time.perf_counter()
    _, _, cost, steps, starts, probes = _problem(args)
    rows = search_rows(args)

    covering = [row for row in rows if row["covers_feasible_range"]]
    if covering:
        best = min(covering, key=lambda row: row["mean_cost"])
    else:
        best = min(rows, key=lambda row: (-row["attraction_radius"], row["mean_cost"]))
    matched = min(
        rows, key=lambda row: (row["velocity_weight"], abs(np.log(row["effort_weight"] / args.effort_cost)))
    )

    # The same design scored through the env and the shared rollout: the simulation above and
    # the benchmark must agree.
    chosen = SwitchedLQR(
        LQRWeights(1.0, best["velocity_weight"], effort=best["effort_weight"]), args.control_dt
    )
    env = gym.make(
        ENV_ID, control_dt=args.control_dt, horizon=args.horizon,
        max_episode_steps=steps,
    )
    traj = rollout(env, chosen, options={"error": args.paper_error})
    env_cost = cost.of_trajectory(traj)

    result = {
        "args": recorded_paths(dataclasses.asdict(args), ("out_dir", "update_readme")),
        "mt_gym_version": mt_gym.__version__,
        "cost": dataclasses.asdict(cost),
        "start_errors": starts.tolist(),
        "probe_errors": probes.tolist(),
        "best": best,
        "matched_design": matched,
        "best_paper_case_cost_via_env": env_cost,
        "best_paper_case_settling_time_via_env": traj.settling_time(args.settle_band),
        "rows": rows,
        "wall_time_s": time.perf_counter() - t0,
    }
    write_json_and_markdown(args.out_dir, "tune_lqr", result, markdown(result), args.update_readme,
                            DOCS_SECTION)
    return result


def markdown(result: dict) -> str:
    a, best, matched = result["args"], result["best"], result["matched_design"]
    lines = [
        "### Switched LQR: weight search (`baselines/tune_lqr.py`)",
        "",
        f"Benchmark cost `J` with `ρ = {a['effort_cost']}`, horizon {a['horizon']} s, control "
        f"period {a['control_dt']} s; mean over {a['n_starts']} rest starts in "
        f"[-{a['start_range']}, {a['start_range']}] m. Attraction radius: largest rest error "
        f"such that all {a['n_probe']} probes up to it end within {a['settle_band']} m without "
        "terminating.",
        "",
        "| design | q_v | r | mean J [s] | starts diverged | attraction radius [m] | "
        f"J from {a['paper_error']} m [s] | settling to {a['settle_band']} m [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, row in (("chosen (default)", best), ("matched to J", matched)):
        lines.append(
            f"| {name} | {row['velocity_weight']:g} | {row['effort_weight']:g} | "
            f"{row['mean_cost']:.5f} | {row['starts_diverged']} | "
            f"{row['attraction_radius']:.4f} | {row['paper_case_cost']:.5f} | "
            f"{row['paper_case_settling_time']:.2f} |"
        )
    lines += [
        "",
        f"The chosen design through `gym.make` and `mt_gym.evaluation.rollout` from "
        f"{a['paper_error']} m: J = {result['best_paper_case_cost_via_env']:.5f} s, settling "
        f"time {result['best_paper_case_settling_time_via_env']:.2f} s. Gain "
        f"K = {np.array(best['gain']).round(6).tolist()} on (x̃1 [m], x2 [m/s], F1 - F2 [N], "
        f"a1 - a2), closed-loop spectral radius {best['spectral_radius']:.4f}.",
        "",
        "Attraction radius [m] over the grid (rows q_v, columns r; `*` = whole feasible range):",
        "",
    ]
    rs = sorted({row["effort_weight"] for row in result["rows"]})
    qs = sorted({row["velocity_weight"] for row in result["rows"]})
    table = {(row["velocity_weight"], row["effort_weight"]): row for row in result["rows"]}
    lines.append("| q_v \\ r | " + " | ".join(f"{r:g}" for r in rs) + " |")
    lines.append("|---" * (len(rs) + 1) + "|")
    for q in qs:
        cells = []
        for r in rs:
            row = table.get((q, r))
            if row is None:
                cells.append("-")
            else:
                star = "*" if row["covers_feasible_range"] else ""
                cells.append(f"{row['attraction_radius']:.3f}{star}")
        lines.append(f"| {q:g} | " + " | ".join(cells) + " |")
    lines += ["", "Mean J [s] over the grid:", ""]
    lines.append("| q_v \\ r | " + " | ".join(f"{r:g}" for r in rs) + " |")
    lines.append("|---" * (len(rs) + 1) + "|")
    for q in qs:
        cells = [f"{table[(q, r)]['mean_cost']:.4f}" if (q, r) in table else "-" for r in rs]
        lines.append(f"| {q:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    result = main(parse_args())
    best = result["best"]
    print(
        f"chosen q_v={best['velocity_weight']:g} r={best['effort_weight']:g}: mean J "
        f"{best['mean_cost']:.5f} s, radius {best['attraction_radius']:.4f} m, paper case J "
        f"{best['paper_case_cost']:.5f} s (env {result['best_paper_case_cost_via_env']:.5f} s), "
        f"{result['wall_time_s']:.1f} s"
    )
