"""Multi-start check of the optimal-control "bound" J* on the benchmark's cases.

J* is the best local optimum IPOPT finds for a non-convex problem, warm-started from the switched
LQR; nothing proves it global. This script solves every benchmark case again from several
initial guesses (``mt_gym.optimal.MultiStart``: the LQR rollout, zero excitation, the NMPC's
closed-loop excitations and random sequences), reports the spread between the local optima each
reached and compares the best with the benchmark's J* (the single LQR-started solve of
``results/benchmark/optimal_cache``): the solves go to ``multistart.json``. The report,
``multistart.md``, joins them with the best controller of each case in
``results/benchmark/benchmark.csv`` as that file is when the report is written:
``--report-only`` rewrites it from ``multistart.json`` without solving anything (after a new
benchmark run). Solutions are cached under ``cache_dir`` (a rerun resumes). Both files are
written into ``out_dir``, atomically.

IPOPT's iterations go through the CPU's BLAS, so local optima that agree to round-off (relative
differences near 1e-13) differ by CPU in those digits: the report prints J* to six significant
digits and relative differences below :data:`ROUND_OFF` as "< 1e-10".

Run: ``python baselines/optimal_multistart.py`` (about 15 s a case on one core, 60 cases);
``--help`` lists the arguments; ``--max-cases 2 --horizon 0.2`` is a smoke run.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from mt_gym.benchmark.cases import BENCHMARK_SEED, first_cases
from mt_gym.cli.args import parse_dataclass
from mt_gym.cost import BenchmarkCost
from mt_gym.optimal import MultiStart, OptimalControlProblem, solve_batch
from mt_gym.outputs import RESULTS_ROOT, OutputOptions, write_text_atomic
from mt_gym.record_paths import recorded_paths


@dataclass
class Args(OutputOptions):
    """Arguments of the multi-start check (each field is a ``--flag``)."""

    horizon: float = 3.0
    """benchmark horizon [s]"""
    control_dt: float = 0.01
    """control period [s]"""
    n_random_cases: int = 39
    """random benchmark cases"""
    max_cases: int = 0
    """only the first N cases (0: all)"""
    nmpc_horizon: float = 0.3
    """horizon of the NMPC start [s] (0: none)"""
    n_random: int = 3
    """random excitation starts per case"""
    seed: int = 0
    """seed of the random starts"""
    cache_dir: str = "results/optimal/cache/multistart"
    """cache of the multi-start solutions"""
    bound_cache: str = "results/benchmark/optimal_cache"
    """cache of the benchmark's single-start J* (read; a missing entry is solved there)"""
    benchmark_csv: str = "results/benchmark/benchmark.csv"
    """benchmark table whose controllers are compared with J* ('' to skip)"""
    out_dir: str = f"{RESULTS_ROOT}/benchmark"
    """output folder (results/benchmark holds the committed multistart.json and .md)"""
    progress: bool = True
    """show progress"""
    report_only: bool = False
    """rewrite multistart.md from out_dir/multistart.json and benchmark_csv; solve nothing"""


#: Relative differences between local optima below this are IPOPT's round-off, which depends on
#: the CPU (its BLAS): the report does not print their digits.
ROUND_OFF = 1e-10


def _controller_costs(path: str) -> dict[str, dict[str, float]]:
    """``case -> controller -> J`` of the non-optimal rows of a benchmark CSV."""
    out: dict[str, dict[str, float]] = {}
    if not path or not Path(path).is_file():
        return out
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["family"] != "optimal" and row["status"] == "ok":
                out.setdefault(row["case"], {})[row["controller"]] = float(row["J"])
    return out


def main(args: Args) -> dict:
    out = Path(args.out_dir)
    if args.report_only:
        result = json.loads((out / "multistart.json").read_text())
    else:
        args.refuse_existing(("multistart.json", "multistart.md"))
        result = solve(args)
        write_text_atomic(out / "multistart.json", json.dumps(result, indent=1) + "\n")
    controllers = _controller_costs(args.benchmark_csv) if result["args"]["horizon"] == 3.0 else {}
    write_text_atomic(out / "multistart.md", markdown(result, controllers))
    return result


def solve(args: Args) -> dict:
    """Every case's multi-start and single-start solves (the content of ``multistart.json``)."""
    t0 = time.perf_counter()
    cost = BenchmarkCost(horizon=args.horizon)
    cases = first_cases(args.n_random_cases, BENCHMARK_SEED, args.max_cases)
    problem = OptimalControlProblem(control_dt=args.control_dt, cost=cost)
    starts = MultiStart(nmpc_horizon=args.nmpc_horizon, n_random=args.n_random, seed=args.seed)
    states = [c.state for c in cases]
    multi = solve_batch(states, problem, cache_dir=args.cache_dir or None,
                        progress=args.progress, multistart=starts)
    single = solve_batch(states, problem, cache_dir=args.bound_cache or None,
                         progress=args.progress)
    rows = []
    for case, m, s in zip(cases, multi, single, strict=True):
        reached = [c for c in (m.start_costs or {}).values() if c is not None]
        rows.append({
            "case": case.name,
            "start_costs": m.start_costs,
            "n_failed_starts": sum(c is None for c in (m.start_costs or {}).values()),
            "best": m.cost,
            "worst": max(reached) if reached else None,
            "spread": (max(reached) - min(reached)) / min(reached) if reached else None,
            "bound": s.cost,
            "best_below_bound": (s.cost - m.cost) / s.cost
            if m.cost is not None and s.cost is not None else None,
        })
    ok = [r for r in rows if r["spread"] is not None]
    args_record = dataclasses.asdict(args)
    del args_record["report_only"]
    return {
        "args": recorded_paths(args_record,
                               ("cache_dir", "bound_cache", "benchmark_csv", "out_dir")),
        "starts": repr(starts),
        "rows": rows,
        "n_cases": len(rows),
        "max_spread": max((r["spread"] for r in ok), default=None),
        "max_best_below_bound": max((r["best_below_bound"] for r in rows
                                     if r["best_below_bound"] is not None), default=None),
        "wall_time_s": time.perf_counter() - t0,
    }


def _f(value: float | None, spec: str = ".6g") -> str:
    return "failed" if value is None or (isinstance(value, float) and math.isnan(value)) \
        else format(value, spec)


def _relative(value: float | None) -> str:
    """A relative difference between optima: its digits where they are not round-off."""
    if value is None or math.isnan(value):
        return "failed"
    return f"< {ROUND_OFF:.0e}" if abs(value) < ROUND_OFF else format(value, ".1e")


def markdown(result: dict, controllers: dict[str, dict[str, float]]) -> str:
    """The report of ``result`` (``multistart.json``), with ``controllers``, the benchmark's
    ``case -> controller -> J`` (:func:`_controller_costs`)."""
    a, rows = result["args"], result["rows"]
    best = {}
    for r in rows:
        others = controllers.get(r["case"], {})
        name = min(others, key=others.get) if others else None
        best[r["case"]] = (name, others.get(name) if name else None)
    below = sum(1 for r in rows if best[r["case"]][1] is not None and r["bound"] is not None
                and best[r["case"]][1] < r["bound"])
    names = list(rows[0]["start_costs"]) if rows and rows[0]["start_costs"] else []
    lines = [
        "### Multi-start check of the optimal-control bound (`baselines/optimal_multistart.py`)",
        "",
        "J* is the best local optimum IPOPT finds for a non-convex problem, warm-started from "
        "the switched LQR: nothing proves it global. Each of the "
        f"{result['n_cases']} benchmark cases (horizon {a['horizon']} s, control period "
        f"{a['control_dt']} s) was solved again from {len(names)} initial guesses "
        f"({', '.join(names)}; `{result['starts']}`). Relative differences below "
        f"{ROUND_OFF:.0e} are IPOPT's round-off, whose digits depend on the CPU's BLAS, and are "
        "printed as such.",
        "",
        f"* Largest spread between the local optima of one case, (worst − best)/best: "
        f"{_relative(result['max_spread'])}.",
        f"* Largest improvement of the best start over the benchmark's J*, (J* − best)/J*: "
        f"{_relative(result['max_best_below_bound'])} (negative: J* is the best).",
        f"* Cases where a benchmarked controller (`{a['benchmark_csv']}`) scores below J*: "
        f"{below}.",
        "",
        "| case | J* [s] | best start [s] | spread | (J* − best)/J* | best controller | its J [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        name, cost = best[r["case"]]
        lines.append(
            f"| {r['case']} | {_f(r['bound'])} | {_f(r['best'])} | {_relative(r['spread'])} | "
            f"{_relative(r['best_below_bound'])} | {name or '—'} | "
            f"{'—' if cost is None else _f(cost)} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main(parse_dataclass(Args, None, description=__doc__.splitlines()[0],
                         prog="baselines/optimal_multistart.py"))
