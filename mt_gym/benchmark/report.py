"""The benchmark's outputs: csv, summary markdown and json, trajectories, plots, README block.

Summary statistics (per controller *family*; the seeds of an algorithm form one family):

* per run (one controller or one seed): success rate over the cases, and mean ± std over the
  cases of every metric (settling time over the cases that settle, with their count); the
  median over the cases of ``J / J_LQR``;
* per family with several seeds: the mean ± std over seeds of the per-seed values;
* ``J / J*``: the ratio of a run's ``J`` to the optimal-control reference ``J*`` (the best local
  optimum IPOPT finds, not a proven global minimum), case by case over the cases it solved;
  its median and worst (largest) over the cases (for a family: the mean over seeds of the
  per-seed median, and the worst over seeds of the per-seed worst).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..cost import BenchmarkCost
from ..outputs import atomic_path, locked, replace_marked_block, save_figure, write_text_atomic
from ..record_paths import current_flags
from .cases import BenchmarkCase
from .config import BenchmarkConfig
from .exported import EXPORTED_FAMILIES, ExportedPolicy
from .intervals import interval_estimates, interval_markdown, plot_profiles, score_matrices
from .learned import AGENT_FAMILIES, AgentFiles, agent_family, agent_folder, agent_label
from .metrics import METRIC_NAMES
from .tables import format_number, json_safe, relative_link

if TYPE_CHECKING:
    from .episodes import ControllerRun

__all__ = ["write_outputs", "plot_paper_case", "AGENT_FAMILIES", "COLUMNS", "QUICK_CASES",
           "README_COLUMNS", "best_agent", "summarise", "write_intervals"]

#: The README blocks this report rewrites: ``<!-- benchmark:start -->`` ... in the README,
#: ``<!-- agents:start -->`` ... in ``{agents_dir}/README.md``.
README_BLOCK = "benchmark"
AGENTS_BLOCK = "agents"
#: The first cases of the benchmark on which ``tests/test_benchmark.py`` re-checks the shipped
#: agents' success against ``agents/README.md``.
QUICK_CASES = 8
#: The families of trained agents (:func:`mt_gym.benchmark.learned.agent_family`).
# The tanh-PD rows run the paper's law, eqs. (15)-(17), with gains and periods that are
# mt_gym's: the paper's gain table is missing from its text.
#: Display labels of the families (at most about 30 characters; :data:`DEFINITIONS` says what
#: each is).
_LABELS = {"pd-1ms": "tanh-PD, mt_gym gains, 1 ms", "pd-p26-1ms": "tanh-PD, P (26) gains, 1 ms",
           "pd-10ms": "tanh-PD, mt_gym gains, 10 ms", "lqr": "switched LQR",
           **{family: label for family, (label, _) in AGENT_FAMILIES.items()},
           "optimal": "optimal bound J*"}
FAMILY_ORDER = tuple(_LABELS)


def _pd_definition(preset: str, period: str) -> str:
    from ..controllers import SwitchedTanhPD

    pd = SwitchedTanhPD.from_preset(preset)
    origin = ("mt_gym's design (`mt_gym.analysis.design_gains`)" if preset == "design" else
              "the gains the paper's P of eq. (26) comes closest to certifying "
              "(`mt_gym.analysis.paper_p_gains`)")
    return (f"the paper's switched tanh-PD law, eqs. (15)-(17), with kp = {pd.kp:g} 1/m, "
            f"kv = {pd.kv:g} s/m, {origin}; the paper's gain table is missing from its text. "
            f"Run at {period}")


def _returning(text: str) -> Callable[[], str]:
    """A factory of ``text``, bound now (a comprehension's lambda would bind late)."""
    return lambda: text


#: What each family id is, listed under the tables.
DEFINITIONS: dict[str, Callable[[], str]] = {
    "pd-1ms": lambda: _pd_definition("design", "1 ms, mt_gym's period, below the sampled loop's "
                                     "stability limit (`mt-gym reproduce`)"),
    "pd-p26-1ms": lambda: _pd_definition("p26", "1 ms"),
    "pd-10ms": lambda: _pd_definition("design", "the env's 10 ms, past the sampled loop's "
                                      "stability limit"),
    "lqr": lambda: "switched full-state LQR on the signed excitation u1 - u2, 10 ms",
    **{fam: _returning(text) for fam, (_, text) in AGENT_FAMILIES.items()},
    "ppo": lambda: "PPO (stable-baselines3) on the plain observation, 10 ms",
    "sac": lambda: "SAC (stable-baselines3) on the plain observation, 10 ms",
    "optimal": lambda: "the best local optimum IPOPT finds per case, warm-started from the LQR",
}


def _definitions(ids: list[str]) -> list[str]:
    """``* id (label): what it is`` for the ``ids`` a table shows."""
    return [f"* `{fam}` ({_LABELS[fam]}): {DEFINITIONS[fam]()}." for fam in ids]


def _csv_text(runs: list[ControllerRun], cases: list[BenchmarkCase]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    state_cols = ["x1_0", "x2_0", "F1_0", "F2_0", "a1_0", "a2_0"]
    writer.writerow(["controller", "family", "seed", "case", *state_cols, "control_dt",
                     "status", "terminated", *METRIC_NAMES])
    states = {c.name: c.state for c in cases}
    for run in runs:
        for row in run.rows:
            writer.writerow([run.name, run.family, "" if run.seed is None else run.seed,
                             row["case"], *(repr(float(v)) for v in states[row["case"]]),
                             repr(row["control_dt"]), row["status"],
                             "" if row["terminated"] is None else int(row["terminated"]),
                             *(repr(float(row[m])) for m in METRIC_NAMES)])
    return buf.getvalue()


def _run_stats(run: ControllerRun, bound: dict[str, float],
               lqr: dict[str, float] | None = None) -> dict[str, Any]:
    ok = [r for r in run.rows if r["status"] == "ok"]
    out: dict[str, Any] = {"name": run.name, "family": run.family, "seed": run.seed,
                           "n_cases": len(run.rows), "n_ok": len(ok),
                           "n_failed": sum(r["status"] == "failed" for r in run.rows),
                           "n_missing": sum(r["status"] == "missing" for r in run.rows),
                           "wall_time_s": run.wall_time}
    if not ok:
        return out
    out["success_rate"] = float(np.mean([r["success"] for r in ok]))
    out["terminated"] = int(sum(bool(r["terminated"]) for r in ok))
    for m in METRIC_NAMES[1:]:
        values = np.array([r[m] for r in ok], dtype=float)
        if m in ("settling_time", "rms_final"):  # over the cases that settle / last
            finite = values[np.isfinite(values)]
            out[f"{m}_n"] = int(finite.size)
            values = finite
        out[f"{m}_mean"] = float(values.mean()) if values.size else math.nan
        out[f"{m}_std"] = float(values.std()) if values.size else math.nan
    if lqr:
        out["lqr_ratio_median"] = float(np.median([r["J"] / lqr[r["case"]] for r in ok
                                                   if r["case"] in lqr]))
    ratios = np.array([r["J"] / bound[r["case"]] for r in ok if r["case"] in bound])
    if ratios.size:
        out["ratio_median"] = float(np.median(ratios))
        out["ratio_worst"] = float(ratios.max())
        out["ratio_n"] = int(ratios.size)
    return out


def summarise(runs: list[ControllerRun]) -> dict[str, Any]:
    """Per-run and per-family statistics (module docstring)."""
    bound = {}
    for run in runs:
        if run.family == "optimal":
            bound = {r["case"]: r["J"] for r in run.rows if r["status"] == "ok"}
    lqr = {r["case"]: r["J"] for run in runs if run.family == "lqr" for r in run.rows
           if r["status"] == "ok"}
    per_run = [_run_stats(run, bound, lqr) for run in runs]
    families: dict[str, dict[str, Any]] = {}
    for fam in FAMILY_ORDER:
        members = [s for s in per_run if s["family"] == fam and "success_rate" in s]
        if not members:
            continue
        agg: dict[str, Any] = {"family": fam, "label": _LABELS[fam], "n_seeds": len(members),
                               "runs": [s["name"] for s in members]}
        keys = (["success_rate"] + [f"{m}_mean" for m in METRIC_NAMES[1:]]
                + ["ratio_median", "lqr_ratio_median", "settling_time_n"])
        for key in keys:
            vals = np.array([s.get(key, math.nan) for s in members], dtype=float)
            agg[key] = float(np.mean(vals))
            agg[key + "_seed_std"] = float(np.std(vals)) if len(members) > 1 else math.nan
        # the spread over cases: of the single run, or the mean of the seeds' spreads
        for m in METRIC_NAMES[1:]:
            agg[f"{m}_std"] = float(np.mean([s.get(f"{m}_std", math.nan) for s in members]))
        worst = [s["ratio_worst"] for s in members if "ratio_worst" in s]
        agg["ratio_worst"] = float(max(worst)) if worst else math.nan
        agg["n_failed"] = int(sum(s["n_failed"] + s["n_missing"] for s in members))
        agg["terminated"] = int(sum(s["terminated"] for s in members))
        families[fam] = agg
    return {"runs": per_run, "families": families, "bound_cases": len(bound)}


def add_training_times(summary: dict[str, Any], agents: Sequence[AgentFiles]) -> None:
    """Each agent's training wall time (``wall_time_s`` of its record) on its run, and their
    mean over the seeds on its family, as ``training_wall_s`` (analytic families have none)."""
    times = {agent_label(a.config): a.config.get("wall_time_s") for a in agents if a.config}
    for run in summary["runs"]:
        wall = times.get(run["name"])
        if isinstance(wall, (int, float)):
            run["training_wall_s"] = float(wall)
    for fam in summary["families"].values():
        walls = [r["training_wall_s"] for r in summary["runs"]
                 if r["name"] in fam["runs"] and "training_wall_s" in r]
        if walls:
            fam["training_wall_s"] = float(np.mean(walls))


def _pm(fam: dict[str, Any], key: str, digits: int = 3) -> str:
    mean, std = fam.get(f"{key}_mean", math.nan), fam.get(f"{key}_std", math.nan)
    return f"{format_number(mean, digits)} ± {format_number(std, 2)}"


#: Columns of the full table (``benchmark.md``); the README's block shows :data:`README_COLUMNS`.
COLUMNS = ("id", "controller", "seeds", "success", "mean J [s]", "J / J* median", "J / J* worst",
           "ISE [m²s]", "IAE [m s]", "settling [s] (n)", "overshoot [mm]", "effort [s]",
           "co-activation [s]", "training [s]")
#: The columns of the README's benchmark table (a subset of :data:`COLUMNS`).
README_COLUMNS = ("id", "seeds", "success", "mean J [s]", "J / J* median", "J / J* worst",
                  "training [s]")


def _cells(fam: dict[str, Any]) -> dict[str, str]:
    seeds = fam["n_seeds"]
    succ = f"{100 * fam['success_rate']:.0f} %"
    if seeds > 1:
        succ += f" ± {100 * fam['success_rate_seed_std']:.0f}"
    jm = _pm(fam, "J")
    if seeds > 1:
        jm += f" (seeds ± {format_number(fam['J_mean_seed_std'], 2)})"
    return {
        "id": f"`{fam['family']}`", "controller": fam["label"], "seeds": str(seeds),
        "success": succ, "mean J [s]": jm,
        "J / J* median": format_number(fam["ratio_median"], 3),
        "J / J* worst": format_number(fam["ratio_worst"], 3),
        "ISE [m²s]": _pm(fam, "ise"), "IAE [m s]": _pm(fam, "iae"),
        "settling [s] (n)": f"{format_number(fam['settling_time_mean'], 3)} "
                            f"({format_number(fam['settling_time_n'], 3)})",
        "overshoot [mm]": format_number(1e3 * fam["overshoot_mean"], 3),
        "effort [s]": _pm(fam, "effort"), "co-activation [s]": _pm(fam, "coactivation"),
        "training [s]": format_number(fam.get("training_wall_s", math.nan), 3),
    }


def _table(summary: dict[str, Any], columns: tuple[str, ...] = COLUMNS) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for fam in summary["families"].values():
        cells = _cells(fam)
        lines.append("| " + " | ".join(cells[c] for c in columns) + " |")
    return "\n".join(lines)


def _comparisons(summary: dict[str, Any]) -> list[str]:
    """Each trained family against the analytic controllers, in numbers only."""
    fams = summary["families"]
    out = []
    pd = fams.get("pd-1ms")
    lqr = fams.get("lqr")
    opt = fams.get("optimal")
    for algo in AGENT_FAMILIES:
        f = fams.get(algo)
        if f is None:
            continue
        parts = []
        if pd is not None:
            parts.append(f"success {100 * f['success_rate']:.0f} % vs `pd-1ms` "
                         f"{100 * pd['success_rate']:.0f} %, mean J "
                         f"{format_number(f['J_mean'], 4)} vs {format_number(pd['J_mean'], 4)} s")
        if lqr is not None:
            parts.append(f"mean J / LQR mean J = {format_number(f['J_mean'] / lqr['J_mean'], 3)}, "
                         f"median over cases of J / J_LQR = "
                         f"{format_number(f['lqr_ratio_median'], 3)}, success "
                         f"{100 * f['success_rate']:.0f} % vs `lqr` {100 * lqr['success_rate']:.0f} %")
        if opt is not None and not math.isnan(f["ratio_median"]):
            parts.append(f"J / J* median {format_number(f['ratio_median'], 3)}, worst "
                         f"{format_number(f['ratio_worst'], 3)}")
        out.append(f"* `{algo}`, mean over {f['n_seeds']} seeds: " + "; ".join(parts) + ".")
    shipped, learned = best_agent(summary), best_agent(summary, exported=True)
    bests = [("Best shipped agent", shipped)]
    if learned is not None and (shipped is None or learned["name"] != shipped["name"]):
        bests.append(("Best learned controller, exported policies included", learned))
    for label, best in bests:
        if best is None:
            continue
        if "ratio_median" in best:
            out.append(f"* {label} (most successes, then the lowest J / J* median): "
                       f"`{best['name']}`, success {100 * best['success_rate']:.0f} %, J / J* "
                       f"median {format_number(best['ratio_median'], 3)}, worst "
                       f"{format_number(best['ratio_worst'], 3)}.")
        else:
            out.append(f"* {label} (most successes, then the lowest mean J): "
                       f"`{best['name']}`, success {100 * best['success_rate']:.0f} %, mean J "
                       f"{format_number(best.get('J_mean', math.nan), 4)} s.")
    return out


def best_agent(summary: dict[str, Any], exported: bool = False) -> dict[str, Any] | None:
    """The trained run with the highest success rate, then the lowest median J / J* (then
    the lowest mean J where there is no J*): among the shipped agents (``mt_gym.agents``, what
    a user who loads one agent gets at best, and what ``mt-gym demo`` shows), or with
    ``exported`` among every learned controller, the exported policies
    (:mod:`mt_gym.benchmark.exported`) included."""
    runs = [s for s in summary["runs"] if s["family"] in AGENT_FAMILIES and "success_rate" in s
            and (exported or s["family"] not in EXPORTED_FAMILIES)]
    if not runs:
        return None
    return min(runs, key=lambda s: (-s["success_rate"], s.get("ratio_median", math.inf),
                                    s.get("J_mean", math.inf)))


def _markdown(summary: dict[str, Any], n_cases: int, config: BenchmarkConfig, cost: BenchmarkCost,
              images: dict[str, str] | None = None,
              columns: tuple[str, ...] = COLUMNS) -> str:
    fams = summary["families"]
    opt = fams.get("optimal")
    bound_note = (f"optimal bound J* solved on {summary['bound_cases']} of {n_cases} cases (J* is "
                  "the best local optimum IPOPT finds for a non-convex problem, warm-started "
                  "from the switched LQR: no controller scores below it, but nothing proves it "
                  "global; `baselines/optimal_multistart.py` reports the spread over several "
                  "starts)"
                  if opt is not None else "optimal bound not available (reported as missing)")
    shown = list(fams)
    lines = [
        f"{n_cases} held-out initial states (`mt_gym.benchmark.benchmark_cases`, seed "
        f"{config.seed}), every controller through `mt_gym.evaluation.rollout` over "
        f"T = {cost.horizon:g} s, scored by `BenchmarkCost` J (ρ = {cost.effort_weight:g}, "
        f"e_ref = {cost.error_ref:.5g} m); success = not terminated and |x̃1| < 1 mm over the "
        f"last 0.5 s; {bound_note}. Mean ± std over cases; for the trained families the mean "
        "over seeds (± the std over seeds of the per-seed mean J). Settling time: mean over "
        "the cases that settle. Training: the wall time of one seed's `mt-gym train` run as "
        "its record (`mt_gym.yml`) states it, mean over the seeds; of an exported policy "
        "(`--policies`), its training script's run as the `summary.json` beside it states "
        "it. Generated by `mt-gym benchmark`.",
        "",
        _table(summary, columns),
        "",
        *_definitions(shown),
        "",
        *_comparisons(summary),
    ]
    if images:
        lines += ["", *(f"![{k}]({v})" for k, v in images.items())]
    return "\n".join(lines) + "\n"


def agents_table(runs: list[ControllerRun], summary: dict[str, Any],
                 agents: Sequence[AgentFiles]) -> str:
    """The shipped agents' budgets (from their record, ``mt_gym.yml``) and benchmark results, as the
    markdown block of ``agents/README.md``."""
    stats = {s["name"]: s for s in summary["runs"]}
    lines = [f"| agent | env steps | wall time [s] | steps/s | best validation (step, success, "
             f"mean J) | benchmark success | success on the first {QUICK_CASES} cases | "
             "mean J [s] | J / J* median |",
             "|---|---|---|---|---|---|---|---|---|"]
    by_name = {r.name: r for r in runs}
    configs = [dict(agent.config or {}) for agent in agents]
    for agent, cfg in zip(agents, configs, strict=True):
        folder = agent_folder(agent)
        name = agent_label(cfg)
        run, st = by_name.get(name), stats.get(name, {})
        if run is None:
            continue
        quick = [r["success"] for r in run.rows[:QUICK_CASES]]
        best = cfg.get("best") or {}
        lines.append(
            f"| `{folder.parent.name}/{folder.name}` | {cfg.get('trained_timesteps', '?')} | "
            f"{cfg.get('wall_time_s', '?')} | {cfg.get('steps_per_s', '?')} | "
            f"{best.get('timesteps', '?')}, {100 * best.get('success_rate', math.nan):.0f} %, "
            f"{format_number(best.get('mean_J', math.nan), 4)} | "
            f"{sum(r['success'] for r in run.rows):.0f}/{len(run.rows)} | "
            f"{sum(quick):.0f}/{len(quick)} | {format_number(st.get('J_mean', math.nan), 4)} | "
            f"{format_number(st.get('ratio_median', math.nan), 3)} |")
    lines.append("")
    for cfg in configs:
        lines.append(f"* `{agent_label(cfg)}`: `{current_flags(cfg.get('command', '?'))}`")
    seen = {json.dumps(c.get("versions", {}), sort_keys=True) for c in configs}
    for v in sorted(seen):
        lines.append("* versions: " + ", ".join(f"{k} {val}" for k, val in json.loads(v).items()))
    return "\n".join(lines) + "\n"


def _save_trajectories(path: Path, runs: list[ControllerRun], which: str) -> None:
    arrays: dict[str, np.ndarray] = {}
    for run in runs:
        for case, traj in run.trajectories.items():
            if traj is None or (which == "paper" and case != "paper"):
                continue
            prefix = f"{run.name}/{case}/"
            arrays[prefix + "times"] = traj.times
            arrays[prefix + "states"] = traj.states
            arrays[prefix + "actions"] = traj.actions
            arrays[prefix + "terminated"] = np.array(traj.terminated)

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            # numpy's stub: mypy matches **arrays against allow_pickle: bool as well
            np.savez_compressed(f, **arrays)  # type: ignore[arg-type]

    atomic_path(path, write)


#: Line colours of the controller families in the figures.
COLORS = {"pd-1ms": "tab:blue", "pd-p26-1ms": "tab:cyan", "pd-10ms": "tab:gray",
          "lqr": "tab:green", "ppo": "tab:orange", "ppo-residual": "tab:red",
          "ppo-residual-history": "tab:pink", "ppo-residual-track": "tab:brown", "sac": "tab:purple",
          "jax-ppo": "tab:olive", "jax-ppo-residual": "darkolivegreen", "jax-bptt": "goldenrod",
          "bc": "lightseagreen", "dagger": "teal",
          "optimal": "black"}


def plot_paper_case(runs: list[ControllerRun], path: Path) -> Path:
    """The error and both excitations of every run on the paper's case (of each trained family
    its best seed over all cases: the most successes, then the lowest mean J; the optimal
    reference dashed) as a PNG at ``path``, atomically; returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)

    def rank(run: ControllerRun) -> tuple[float, float]:
        ok = [r for r in run.rows if r["status"] == "ok"]
        return (-float(np.mean([r["success"] for r in ok])) if ok else 0.0,
                float(np.mean([r["J"] for r in ok])) if ok else math.inf)

    best: dict[str, ControllerRun] = {}
    for run in runs:
        if run.family in AGENT_FAMILIES and run.trajectories.get("paper") is not None:
            if run.family not in best or rank(run) < rank(best[run.family]):
                best[run.family] = run
    for run in runs:
        traj = run.trajectories.get("paper")
        if traj is None or (run.family in AGENT_FAMILIES and best.get(run.family) is not run):
            continue
        style = "--" if run.family == "optimal" else "-"
        kw = {"color": COLORS.get(run.family), "ls": style, "label": run.name, "lw": 1.2}
        e = traj.states[:, 0] * 1e3
        axes[0].plot(traj.times, np.clip(e, -140, 140), **kw)
        axes[1].step(traj.times[:-1], traj.actions[:, 0], where="post", **kw)
        axes[2].step(traj.times[:-1], traj.actions[:, 1], where="post", **kw)
    axes[0].axhspan(-1, 1, color="0.9")
    axes[0].set_ylabel("x̃1 [mm]")
    axes[0].set_ylim(-60, 140)
    axes[1].set_ylabel("u1")
    axes[2].set_ylabel("u2")
    axes[2].set_xlabel("t [s]")
    axes[0].legend(fontsize=8, ncol=3)
    axes[0].set_title("The paper's case, x̃1(0) = 0.05 m at rest (grey band: ±1 mm; "
                      "each trained family's best seed)")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def _plots(out: Path, runs: list[ControllerRun], agents: Sequence[AgentFiles]) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = {}
    # 1. the paper's case: first seed of each algorithm
    paths["paper_case"] = plot_paper_case(runs, out / "paper_case.png")
    # 2. J per case against the bound
    bound = next((r for r in runs if r.family == "optimal"), None)
    jstar = {} if bound is None else {r["case"]: r["J"] for r in bound.rows if r["status"] == "ok"}
    if jstar:
        fig, ax = plt.subplots(figsize=(7, 6))
        labelled: set[str] = set()
        for run in runs:
            if run.family == "optimal":
                continue
            pts = [(jstar[r["case"]], r["J"]) for r in run.rows if r["case"] in jstar
                   and r["status"] == "ok"]
            if not pts:
                continue
            x, y = np.array(pts).T
            ax.scatter(x, y, s=12, color=COLORS.get(run.family), alpha=0.7,
                       label=None if run.family in labelled else _LABELS[run.family])
            labelled.add(run.family)
        if jstar:
            lo, hi = min(jstar.values()), max(jstar.values())
            grid = np.geomspace(lo, hi, 10)
            ax.plot(grid, grid, "k-", lw=1, label="J = J*")
            ax.plot(grid, 1.2 * grid, "k:", lw=1, label="J = 1.2 J*")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("optimal bound J* [s]")
        ax.set_ylabel("J [s]")
        ax.set_title("Benchmark cost per case against the optimal bound")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths["cost_vs_bound"] = out / "cost_vs_bound.png"
        save_figure(fig, paths["cost_vs_bound"])
        plt.close(fig)
    # 3. learning curves from the shipped evaluations.npz, per family over its seeds
    curves: dict[str, list[tuple[Any, Any, Any]]] = {}
    for a in agents:
        if Path(a.files["evaluations"]).exists():
            family = agent_family(a.config) if a.config else agent_folder(a).parent.name
            with np.load(a.files["evaluations"]) as d:
                curves.setdefault(family, []).append(
                    (d["timesteps"], d["costs"].mean(axis=1), d["successes"].mean(axis=1)))
    if curves:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for family, seeds in curves.items():
            # the seeds' common evaluation grid (the same budget gives the same grid)
            t = min((c[0] for c in seeds), key=len)
            j = np.array([np.interp(t, c[0], c[1]) for c in seeds])
            ok = np.array([np.interp(t, c[0], c[2]) for c in seeds])
            color = COLORS.get(family)
            for ax, y in ((axes[0], j), (axes[1], ok)):
                ax.plot(t, np.median(y, axis=0), color=color, lw=1.2,
                        label=f"{family} ({len(seeds)} seeds)")
                if len(seeds) > 1:
                    ax.fill_between(t, y.min(axis=0), y.max(axis=0), color=color, alpha=0.2,
                                    lw=0)
        axes[0].set_yscale("log")
        for ax in axes:  # SAC's budget is a tenth of PPO's: a log axis shows both
            ax.set_xscale("log")
            ax.set_xlabel("env steps")
        axes[0].set_ylabel("validation mean J [s]: median over seeds")
        axes[1].set_ylabel("validation success rate: median over seeds")
        axes[0].legend(fontsize=8)
        # The seeds' range holds the median with probability 1 - 2^(1-n) for n seeds (an
        # order-statistic interval, whatever the distribution): 75 % for 3 seeds.
        fig.suptitle("learning curves; band: the seeds' range (for n seeds a "
                     "1 - 2^(1-n) interval of the median)", fontsize=9)
        fig.tight_layout()
        paths["learning_curves"] = out / "learning_curves.png"
        save_figure(fig, paths["learning_curves"])
        plt.close(fig)
    return paths


def write_intervals(csv_text: str, out: Path) -> dict[str, Any]:
    """``intervals.md``, ``intervals.json`` and ``performance_profiles.png`` in ``out``, the
    families over their seeds (:mod:`mt_gym.benchmark.intervals`) from the rows of
    ``benchmark.csv``."""
    rows = list(csv.DictReader(io.StringIO(csv_text)))
    estimates = interval_estimates(score_matrices(rows, FAMILY_ORDER))
    write_text_atomic(out / "intervals.md", "## Over seeds\n\n" + interval_markdown(
        estimates, _LABELS))
    write_text_atomic(out / "intervals.json", json.dumps(json_safe(estimates), indent=1))
    plot_profiles(estimates, out / "performance_profiles.png")
    return estimates


def write_outputs(runs: list[ControllerRun], cases: list[BenchmarkCase], cost: BenchmarkCost,
                  config: BenchmarkConfig, agents: Sequence[AgentFiles], wall_time: float,
                  ) -> dict[str, Any]:
    """Write every output of the benchmark (module docstring of :mod:`mt_gym.benchmark.run`):
    in ``config.out_dir``; with ``config.update_readme``, its benchmark block and, on a full
    run with agents, the agents block of ``{config.agents_dir}/README.md``. The files are
    written under the folder's lock (:func:`mt_gym.outputs.locked`): two benchmarks into one
    folder leave the complete outputs of one of them, never a mixture."""
    with locked(config.out_dir):
        return _write_outputs(runs, cases, cost, config, agents, wall_time)


def _write_outputs(runs: list[ControllerRun], cases: list[BenchmarkCase], cost: BenchmarkCost,
                   config: BenchmarkConfig, agents: Sequence[AgentFiles], wall_time: float,
                   ) -> dict[str, Any]:
    out = Path(config.out_dir)
    # the exported policies have rows and training times, no zoo folder (no learning curve,
    # no row in the agents' README)
    zoo = [a for a in agents if not isinstance(a, ExportedPolicy)]
    summary = summarise(runs)
    add_training_times(summary, agents)
    summary.update({"n_cases": len(cases), "wall_time_s": round(wall_time, 1),
                    "cases": [c.name for c in cases]})
    csv_text = _csv_text(runs, cases)
    write_text_atomic(out / "benchmark.csv", csv_text)
    write_intervals(csv_text, out)
    if config.save_trajectories != "none":
        _save_trajectories(out / "trajectories.npz", runs, config.save_trajectories)
    images = _plots(out, runs, zoo)
    write_text_atomic(out / "benchmark.md", "## Benchmark\n\n" + _markdown(
        summary, len(cases), config, cost, {k: p.name for k, p in images.items()}))
    write_text_atomic(out / "summary.json", json.dumps(json_safe(summary), indent=1))
    if config.update_readme:
        readme = Path(config.update_readme)
        rel = {k: relative_link(p, readme.parent) for k, p in images.items()
               if k in ("paper_case", "cost_vs_bound")}
        block = _markdown(summary, len(cases), config, cost, rel, README_COLUMNS)
        md = relative_link(out / "benchmark.md", readme.parent)
        iv = relative_link(out / "intervals.md", readme.parent)
        block += ("\nReproduce: `mt-gym benchmark --out-dir results/benchmark --overwrite "
                  "--optimal-cache results/benchmark/optimal_cache --update-readme README.md` "
                  "(shipped agents, the exported policies of results/jax and results/imitation, "
                  "cached optima; "
                  f"this run took {wall_time:.0f} s). Full table, with ISE, IAE, settling, "
                  f"overshoot, effort and co-activation: [{md}]({md}); over the seeds "
                  "(interquartile means with 95 % stratified-bootstrap intervals, performance "
                  f"profiles, probability of improvement over the LQR): [{iv}]({iv}).\n")
        replace_marked_block(readme, README_BLOCK, block)
    agents_readme = (Path(config.agents_dir) / "README.md"
                     if config.agents_dir and config.update_readme else None)
    if agents_readme is not None and agents_readme.is_file() and zoo \
            and not config.max_cases:
        if f"<!-- {AGENTS_BLOCK}:start -->" in agents_readme.read_text(encoding="utf-8"):
            replace_marked_block(agents_readme, AGENTS_BLOCK, agents_table(runs, summary, zoo))
    return summary
