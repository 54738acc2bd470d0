"""Choose among pilot runs without looking at the held-out cases.

Every agent of a folder (of ``AgonistAntagonist-v0`` and of ``AgonistAntagonistRandomized-v0``,
named ``{family}-rand-{seed}`` as in the robustness tables), with the switched LQR and the
tracking LQR beside them, on the
selection set (:func:`mt_gym.benchmark.cases.selection_cases`: 64 starts drawn as the
benchmark's, from another seed, disjoint from it and from the training validation), scored as
the benchmark scores:

* regulation: success, ``J / J*`` per case (the optimal bound of :mod:`mt_gym.optimal`, solved
  on these cases and cached), its median and worst per agent, and per family the mean of its
  seeds' medians: the statistics of the benchmark (:func:`mt_gym.benchmark.report.summarise`);
* tracking, for the agents that observe a reference (and the tracking LQRs: ramp,
  acceleration, and acceleration and jerk feed-forward, the last also with the activation
  compensated): the RMS of ``x̃1``
  over the last second while following ``0.015 sin(0.6 π t)`` m, a sine the robustness run
  does not use, from the selection set's starts within 9 cm;
* with ``--conditions``, success under the robustness run's conditions
  (:data:`mt_gym.benchmark.robustness.conditions.CONDITIONS`, case ``k``'s reset seeded ``k``),
  for the agents and three references given the same information as they are: the switched
  LQR, ``lqr-predict-1`` (:class:`~mt_gym.controllers.DelayCompensatedLQR` over one period,
  whatever the condition's delay: what a controller that does not know the delay can use) and
  the tracking LQR. A controller without the reference's entries sees the first six.

Pick hyperparameters and families here; report them on the benchmark (``mt-gym benchmark``,
``mt-gym robustness``), which then stays held out.

Run::

    python baselines/select_pilots.py --agents-dir /tmp/pilot/agents --algos ppo
    python baselines/select_pilots.py --seeds 31 32 33 --algos ppo   # the shipped ppo-residual-track
    python baselines/select_pilots.py --agents-dir '' --conditions nominal delay f0m1-x0.5

Outputs ``selection.json`` and ``selection.md`` in ``--out-dir`` (written atomically); the
optimal solutions in ``--optimal-cache``. A few minutes on 2 cores, most of it solving the
bound once.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mt_gym.benchmark.cases import selection_cases
from mt_gym.benchmark.config import check_algos
from mt_gym.benchmark.episodes import ControllerRun, run_agent, run_optimal, run_policy
from mt_gym.benchmark.learned import SHIPPED_AGENTS, agent_control_dt, plant_family
from mt_gym.benchmark.report import summarise
from mt_gym.benchmark.robustness.conditions import (
    CONDITIONS,
    base_observation,
)
from mt_gym.checks import require_non_negative_int
from mt_gym.cli.args import parse_dataclass
from mt_gym.controllers import (
    AccelerationTrackingLQR,
    ActivationCompensated,
    DelayCompensatedLQR,
    JerkTrackingLQR,
    SwitchedLQR,
    TrackingLQR,
)
from mt_gym.cost import BenchmarkCost
from mt_gym.ids import ENV_ID, RANDOMIZED_ENV_ID
from mt_gym.outputs import RESULTS_ROOT, OutputOptions, write_json_and_markdown, write_text_atomic
from mt_gym.record_paths import recorded_path
from mt_gym.variants.reference import SineReference

#: The tracking check's target, and the largest start error it uses [m].
TRACKING_REFERENCE = SineReference(amplitude=0.015, frequency=0.3)
TRACKING_STARTS = 0.09


@dataclass
class Args(OutputOptions):
    """Flags of ``baselines/select_pilots.py``."""

    agents_dir: str = SHIPPED_AGENTS
    """folder with {algo}/{env}_{seed}/ agents ('shipped': those installed with mt_gym)"""
    algos: tuple[str, ...] = ("ppo", "sac")
    """agent algorithms"""
    seeds: tuple[str, ...] = ()
    """score only these seeds (as in the folder names; none: every seed)"""
    n_random: int = 50
    """random cases of the selection set (besides its 14 rest starts)"""
    out_dir: str = f"{RESULTS_ROOT}/selection"
    """output folder"""
    optimal_cache: str = f"{RESULTS_ROOT}/selection/optimal_cache"
    """cache of the optimal-control solutions on the selection set"""
    tracking: bool = True
    """also run the tracking check"""
    conditions: tuple[str, ...] = ()
    """robustness conditions to score success under as well (e.g. nominal delay noise)"""
    trust_pickles: bool = False
    """allow agents whose files need unpickling (only for folders you trust)"""
    report_only: bool = False
    """rewrite selection.md from out_dir/selection.json; score nothing (for a record whose
    agents are not at hand)"""

    def __post_init__(self) -> None:
        require_non_negative_int("n_random", self.n_random)
        check_algos(tuple(self.algos))
        unknown = sorted(set(self.conditions) - set(CONDITIONS))
        if unknown:
            raise ValueError(f"conditions: {unknown} are not among {list(CONDITIONS)}")


def _labelled(agents: list, env_id: str) -> list[tuple[Any, str]]:
    """Each agent of ``env_id`` with its family (the randomised plant's ``{family}-rand``),
    renamed ``{family}-{seed}`` as the robustness run names it."""
    labelled = []
    for a in agents:
        family = plant_family(a.config, env_id == RANDOMIZED_ENV_ID)
        a.name = f"{family}-{a.config['seed']}"
        labelled.append((a, family))
    return labelled


def _column(run: ControllerRun, key: str) -> np.ndarray:
    return np.array([np.nan if r[key] is None else float(r[key]) for r in run.rows])


def main(args: Args) -> dict[str, Any]:
    from mt_gym.rl.loading import load_agents

    if args.report_only:
        result = json.loads((Path(args.out_dir) / "selection.json").read_text())
        write_text_atomic(Path(args.out_dir) / "selection.md", _markdown(result))
        return result
    args.refuse_existing(("selection.json", "selection.md"))
    start = time.perf_counter()
    cost, cases = BenchmarkCost(), selection_cases(args.n_random)
    select = (lambda algo, seed: seed in args.seeds) if args.seeds else None
    labelled = [pair for env_id in (ENV_ID, RANDOMIZED_ENV_ID) for pair in _labelled(
        load_agents(args.agents_dir, tuple(args.algos), env_id,
                    select=select, trust_pickles=args.trust_pickles), env_id)
        ] if args.agents_dir else []
    agents = [a for a, _ in labelled]
    if args.agents_dir and not agents:
        raise SystemExit(f"agents_dir: no {'/'.join(args.algos)} agent in {args.agents_dir!r}"
                         + (f" with seeds {list(args.seeds)}" if args.seeds else ""))
    lqr = SwitchedLQR()
    runs = [run_policy("lqr", "lqr", lqr, lqr.control_dt, cases, cost, keep_trajectories=False)]
    runs += [run_agent(a, cases, cost, family=family) for a, family in labelled]
    runs.append(run_optimal(cases, cost, args.optimal_cache, progress=False))
    summary = summarise(runs)  # the benchmark's statistics, so the two read alike
    rows = [{"controller": r["name"], "family": r["family"], "success": r["success_rate"],
             "ratio_median": r["ratio_median"], "ratio_worst": r["ratio_worst"]}
            for r in summary["runs"] if r["family"] != "optimal"]
    families = {f: v["ratio_median"] for f, v in summary["families"].items() if f != "optimal"}

    tracking = []
    if args.tracking:
        near = [c for c in cases if abs(c.state[0]) <= TRACKING_STARTS]
        kwargs = {"reference": TRACKING_REFERENCE}
        track = [("lqr-track", TrackingLQR(), lqr.control_dt),
                 ("lqr-track-accel", AccelerationTrackingLQR(), lqr.control_dt),
                 ("lqr-track-jerk", JerkTrackingLQR(), lqr.control_dt),
                 ("lqr-track-act", ActivationCompensated(JerkTrackingLQR()), lqr.control_dt)]
        track += [(a.name, a, agent_control_dt(a)) for a in agents if a.observation_size == 8]
        for name, policy, dt in track:
            run = run_policy(name, name, policy, dt, near, cost, env_kwargs=kwargs,
                             keep_trajectories=False)
            rms = _column(run, "rms_final")
            tracking.append({"controller": name, "success": float(np.mean(_column(run, "success"))),
                             "rms_median_mm": float(np.median(rms) * 1e3),
                             "rms_worst_mm": float(np.max(rms) * 1e3)})
    conditions = _conditions(args.conditions, cases, cost, agents)
    result = {"n_cases": len(cases), "optimal_solved": summary["bound_cases"],
              "regulation": rows, "families": families, "tracking": tracking,
              "conditions": conditions,
              "agents_dir": recorded_path(args.agents_dir),  # relative: the record is committed
              "wall_time_s": time.perf_counter() - start}
    write_json_and_markdown(args.out_dir, "selection", result, _markdown(result))
    return result


def _conditions(names: tuple[str, ...], cases: list, cost: BenchmarkCost,
                agents: list) -> list[dict[str, Any]]:
    """Success of the analytic controllers and the agents under each named robustness condition (none
    without names)."""
    if not names:
        return []
    dt = SwitchedLQR().control_dt
    controllers = [("lqr", SwitchedLQR(), dt, False),
                   ("lqr-predict-1", DelayCompensatedLQR(delay=1), dt, False),
                   ("lqr-track", TrackingLQR(), dt, True)]
    controllers += [(a.name, a, agent_control_dt(a), a.observation_size == 8) for a in agents]
    rows = []
    for name, policy, control_dt, sees_reference in controllers:
        success = {}
        for cond in (CONDITIONS[c] for c in names):
            run = run_policy(name, name, policy, control_dt, cases, cost,
                             env_kwargs=cond.env_kwargs,
                             wrapper=None if sees_reference else base_observation,
                             episode_seeds=list(range(len(cases))), keep_trajectories=False)
            success[cond.name] = float(np.mean(_column(run, "success")))
        rows.append({"controller": name, "success": success})
    return rows


def _markdown(result: dict[str, Any]) -> str:
    lines = [f"## Selection set ({result['n_cases']} cases, J* on {result['optimal_solved']})",
             "", "Generated by `python baselines/select_pilots.py`; never the held-out cases.", "",
             "| controller | family | success | J / J* median | J / J* worst |", "|---|---|---|---|---|"]
    lines += [f"| {r['controller']} | {r['family']} | {r['success']:.0%} | "
              f"{r['ratio_median']:.3f} | {r['ratio_worst']:.3g} |" for r in result["regulation"]]
    lines += ["", "| family | J / J* median, mean over seeds (as the benchmark's) |", "|---|---|"]
    lines += [f"| {f} | {v:.3f} |" for f, v in result["families"].items()]
    if result["tracking"]:
        lines += ["", "| tracking controller | success | RMS last 1 s median [mm] | worst [mm] |",
                  "|---|---|---|---|"]
        # three significant digits: the trackers' errors span 1e-4 to 1 mm
        lines += [f"| {r['controller']} | {r['success']:.0%} | {r['rms_median_mm']:.3g} | "
                  f"{r['rms_worst_mm']:.3g} |" for r in result["tracking"]]
    if result["conditions"]:
        names = list(result["conditions"][0]["success"])
        lines += ["", "| success under | " + " | ".join(f"`{n}`" for n in names) + " |",
                  "|---" * (len(names) + 1) + "|"]
        lines += [f"| {r['controller']} | " + " | ".join(f"{r['success'][n]:.0%}" for n in names)
                  + " |" for r in result["conditions"]]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    out = main(parse_dataclass(Args, None, __doc__.splitlines()[0], "select_pilots.py"))
    print(_markdown(out))
