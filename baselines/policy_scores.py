"""The scoring the training scripts that export policies share (``jax_ppo.py``,
``jax_bptt.py``, ``imitation.py``): their output flags, ``J*`` from a benchmark csv and from
the committed selection cache, and an exported policy scored on cases by the benchmark's own
runner (:func:`mt_gym.benchmark.episodes.run_policy`). No JAX: a script imports it whatever
trained its policies.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from mt_gym.benchmark.cases import benchmark_cases, selection_cases
from mt_gym.benchmark.episodes import run_optimal, run_policy
from mt_gym.controllers import MLPPolicy
from mt_gym.cost import BenchmarkCost

#: The committed ``J*`` of the selection set (``baselines/select_pilots.py`` solves them).
SELECTION_CACHE = "results/selection/optimal_cache"


def optimal_costs(path: Path) -> dict[str, float]:
    """``J*`` per case from a benchmark csv's ``optimal`` rows (empty if there is none)."""
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        return {row["case"]: float(row["J"]) for row in csv.DictReader(f)
                if row["controller"] == "optimal" and row["status"] == "ok"}


def add_output_arguments(parser: argparse.ArgumentParser, out: str) -> None:
    """The flags every training script that exports policies shares (these and
    ``baselines/imitation.py``): where the policies go, and the cases they are scored on."""
    parser.add_argument("--max-cases", type=int, default=0,
                        help="score the first this many benchmark cases (0: all)")
    parser.add_argument("--reference-csv", default="results/benchmark/benchmark.csv",
                        help="benchmark csv whose optimal rows give J*")
    parser.add_argument("--out-dir", default=out, help="output folder")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the policies and summary.json that --out-dir holds "
                             "(refused without it)")


def selection_optimal(cost: BenchmarkCost) -> tuple[list, dict[str, float]]:
    """The selection set (:func:`mt_gym.benchmark.cases.selection_cases`, disjoint from the
    benchmark's cases) and its ``J*`` from the committed cache (read only, nothing solved): the
    set on which settings are chosen, the benchmark's cases staying held out."""
    cases = selection_cases()
    run = run_optimal(cases, cost, SELECTION_CACHE, progress=False, solve_missing=False)
    return cases, {r["case"]: float(r["J"]) for r in run.rows if r["status"] == "ok"}


def score(path: Path, family: str, seed: int, cases: list, cost: BenchmarkCost,
          optimal: dict[str, float], selection: tuple[list, dict[str, float]] | None = None
          ) -> dict:
    """The exported policy at ``path`` on ``cases``: success, mean J and J / J*; with
    ``selection`` (:func:`selection_optimal`) the same on the selection set, under
    ``selection``."""
    policy = MLPPolicy.load(path)
    run = run_policy(f"{family}-{seed}", family, policy, 0.01, cases, cost, seed=seed,
                     keep_trajectories=False)
    success = np.array([r["success"] for r in run.rows])
    J = np.array([r["J"] for r in run.rows])
    ratios = np.array([r["J"] / optimal[r["case"]] for r in run.rows if r["case"] in optimal])
    result: dict = {
        "cases": len(cases), "success": float(success.mean()), "mean_J": float(J.mean()),
        "median_J_over_Jstar": float(np.median(ratios)) if ratios.size else None,
        "worst_J_over_Jstar": float(ratios.max()) if ratios.size else None}
    if selection is not None:
        result["selection"] = score(path, family, seed, selection[0], cost, selection[1])
    return result


def rescore(out: Path, reference_csv: Path, max_cases: int) -> dict:
    """:func:`score` again for every policy of ``out/summary.json``, which is rewritten (on the
    selection set too where its row has that score)."""
    summary = json.loads((out / "summary.json").read_text())
    cases = benchmark_cases()[:max_cases or None]
    optimal = optimal_costs(reference_csv)
    family = summary.get("family", "jax-ppo")
    selection = None
    for row in summary["rows"]:
        if "selection" in row and selection is None:
            selection = selection_optimal(BenchmarkCost())
        row.update(score(out / f"{family}_{row['seed']}.npz", family, row["seed"], cases,
                         BenchmarkCost(), optimal, selection if "selection" in row else None))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
