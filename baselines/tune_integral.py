"""The integral weight and band of ``IntegralTrackingLQR``, chosen on the selection cases.

The tracking LQR with integral action (``mt_gym.controllers.IntegralTrackingLQR``) has two
settings: the weight ``q_i`` of the error integral in its augmented LQR and the band beyond which
it does not integrate. Each pair of a small grid runs on the first ``--max-cases`` selection
cases (``mt_gym.benchmark.cases.selection_cases``, never the benchmark's held-out cases) under
the conditions where integral action can matter (the tracking sine alone and with each plant
mismatch, and two mismatches without it); the chosen pair has the highest worst-condition
success, then the lowest mean J over the conditions, then the smallest weight. The ramp tracker
without integral action (``TrackingLQR``) runs beside them.

    python baselines/tune_integral.py --out-dir /tmp/tune                # a trial
    python baselines/tune_integral.py --out-dir results/lqr --overwrite  # the committed one
"""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass

import numpy as np

from mt_gym.benchmark.cases import selection_cases
from mt_gym.benchmark.episodes import run_policy
from mt_gym.benchmark.robustness.conditions import condition
from mt_gym.cli.args import parse_dataclass
from mt_gym.controllers import IntegralTrackingLQR, TrackingLQR
from mt_gym.cost import BenchmarkCost
from mt_gym.outputs import RESULTS_ROOT, OutputOptions, write_json_and_markdown

CONDITIONS = ("tracking", "tracking+mass-x2", "tracking+f0m1-x0.5", "tracking+f0m-x0.5",
              "tracking+tau-x1.5", "mass-x2", "f0m1-x0.5")
OUTPUTS = ("tune_integral.json", "tune_integral.md")


@dataclass
class Args(OutputOptions):
    """The flags of ``baselines/tune_integral.py``."""

    out_dir: str = f"{RESULTS_ROOT}/lqr"
    """folder for tune_integral.json and tune_integral.md"""
    max_cases: int = 20
    """selection cases per condition"""
    integrals: tuple[float, ...] = (0.1, 1.0, 10.0)
    """weights q_i tried"""
    bands: tuple[float, ...] = (0.002, 0.005)
    """bands [m] tried"""


def score(policy: object, cases: list, cost: BenchmarkCost) -> dict[str, list[float]]:
    """Success rate and mean J per condition of :data:`CONDITIONS`."""
    out = {}
    for name in CONDITIONS:
        cond = condition(name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = run_policy(name, name, policy, 0.01, cases, cost, env_kwargs=cond.env_kwargs,
                             episode_seeds=list(range(len(cases))), keep_trajectories=False)
        out[name] = [float(np.mean([r["success"] for r in run.rows])),
                     float(np.mean([r["J"] for r in run.rows]))]
    return out


def markdown(record: dict) -> str:
    lines = ["| controller | " + " | ".join(f"`{c}`" for c in CONDITIONS) + " |",
             "|---" * (len(CONDITIONS) + 1) + "|"]
    for row in record["rows"]:
        cells = [f"{100 * s:.0f} % · {j:.3g}" for s, j in (row["scores"][c] for c in CONDITIONS)]
        lines.append(f"| {row['name']} | " + " | ".join(cells) + " |")
    chosen = record["chosen"]
    lines += ["", f"Cells: success · mean J [s] over the first {record['max_cases']} selection "
              "cases (not the benchmark's). Chosen (highest worst-condition success, then lowest "
              f"mean J, then the smallest weight): integral = {chosen['integral']:g}, band = "
              f"{chosen['band']:g} m. Written by `python baselines/tune_integral.py --out-dir "
              "results/lqr --overwrite`.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_dataclass(Args, argv, __doc__ or "", prog="tune_integral.py")
    args.refuse_existing(OUTPUTS)
    cases, cost = selection_cases()[: args.max_cases], BenchmarkCost()
    rows = [{"name": "TrackingLQR()", "scores": score(TrackingLQR(), cases, cost)}]
    for q in args.integrals:
        for band in args.bands:
            rows.append({"name": f"IntegralTrackingLQR(integral={q:g}, band={band:g})",
                         "integral": q, "band": band,
                         "scores": score(IntegralTrackingLQR(integral=q, band=band), cases, cost)})
            print(rows[-1]["name"], "done", flush=True)

    def rank(row: dict) -> tuple[float, float, float]:
        successes = [s for s, _ in row["scores"].values()]
        mean_j = math.fsum(j for _, j in row["scores"].values()) / len(CONDITIONS)
        return (-min(successes), mean_j, row["integral"])

    best = min((r for r in rows if "integral" in r), key=rank)
    record = {"max_cases": args.max_cases, "conditions": list(CONDITIONS), "rows": rows,
              "chosen": {"integral": best["integral"], "band": best["band"]}}
    text = markdown(record)
    print(text)
    write_json_and_markdown(args.out_dir, "tune_integral", record, text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
