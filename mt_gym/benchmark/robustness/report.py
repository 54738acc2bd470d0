"""The robustness benchmark's statistics and outputs: per-controller and per-family summaries,
the markdown tables, the heatmap, the csv and the README blocks (:mod:`.run` runs the
episodes; this module never imports it)."""

from __future__ import annotations

import csv
import io
import json
import math
import shlex
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ...cost import BenchmarkCost
from ...outputs import locked, replace_marked_block, save_figure, write_text_atomic
from ...record_paths import current_flags
from ..cases import BenchmarkCase
from ..exported import COMMITTED_POLICIES
from ..metrics import METRIC_NAMES
from ..tables import format_number, json_safe, relative_link
from .conditions import (
    ANALYTIC_FAMILIES,
    COMBINE,
    DEFINITIONS,
    FAMILY_ORDER,
    INFORMED_CONTROLLERS,
    LABELS,
    MISMATCH_CONDITIONS,
    Condition,
)
from .config import Result, RobustnessConfig

__all__ = ["family_table", "randomized_agents_table", "summarise", "validation_curve"]

# -- statistics ----------------------------------------------------------------------------------

def unit_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, mean, median and largest J, terminations, mean ISE and settling time of
    one controller under one condition (its ``ok`` rows)."""
    ok = [r for r in rows if r["status"] == "ok"]
    out: dict[str, Any] = {"n_cases": len(rows), "n_ok": len(ok)}
    if not ok:
        return out
    j = np.array([r["J"] for r in ok], dtype=float)
    settle = np.array([r["settling_time"] for r in ok], dtype=float)
    settle = settle[np.isfinite(settle)]
    out.update({
        "success_rate": float(np.mean([r["success"] for r in ok])),
        "J_mean": float(j.mean()), "J_median": float(np.median(j)), "J_max": float(j.max()),
        "terminated": int(sum(bool(r["terminated"]) for r in ok)),
        "ise_mean": float(np.mean([r["ise"] for r in ok])),
        "settling_time_mean": float(settle.mean()) if settle.size else math.nan,
        "settling_time_n": int(settle.size),
        "rms_final_median": float(np.median([r["rms_final"] for r in ok])),
        "rms_final_max": float(np.max([r["rms_final"] for r in ok])),
    })
    return out


def summarise(results: list[Result], conditions: list[Condition]) -> dict[str, Any]:
    """Per controller and condition, per family (mean and std over seeds), and the comparison of
    the randomised agents with the nominal ones."""
    controllers: dict[str, dict[str, Any]] = {}
    for res in results:
        c = controllers.setdefault(res.spec.name, {
            "family": res.spec.family, "seed": res.spec.seed,
            "control_dt": res.spec.control_dt, "conditions": {}})
        c["conditions"][res.condition.name] = unit_stats(res.rows)
    families: dict[str, dict[str, Any]] = {}
    for fam in FAMILY_ORDER:
        members = [n for n, c in controllers.items() if c["family"] == fam]
        if not members:
            continue
        per_cond = {}
        for cond in conditions:
            stats = [controllers[n]["conditions"].get(cond.name, {}) for n in members]
            agg: dict[str, Any] = {}
            for key in ("success_rate", "J_mean", "J_median", "rms_final_median"):
                vals = np.array([s.get(key, math.nan) for s in stats], dtype=float)
                agg[key] = float(vals.mean())
                # undefined over one seed, and where a seed's value is not finite (an infinite
                # J: numpy's std would warn inf - inf and give NaN anyway)
                spread = len(members) > 1 and bool(np.isfinite(vals).all())
                agg[key + "_seed_std"] = float(vals.std()) if spread else math.nan
            agg["terminated"] = int(sum(s.get("terminated", 0) for s in stats))
            per_cond[cond.name] = agg
        families[fam] = {"label": LABELS[fam], "n_seeds": len(members), "runs": members,
                         "conditions": per_cond}
    return {"conditions": {c.name: {"env_kwargs": c.kwargs_text(), "description": c.description}
                           for c in conditions},
            "controllers": controllers, "families": families,
            "comparison": _comparison(families, conditions)}


def _comparison(families: dict[str, Any], conditions: list[Condition]) -> dict[str, Any]:
    """Mean over the non-nominal conditions of each family's success rate and mean J."""
    others = [c.name for c in conditions if c.name != "nominal"]
    out: dict[str, Any] = {"conditions": others, "families": {}}
    if not others:
        return out
    for fam, f in families.items():
        out["families"][fam] = {
            "success_rate": float(np.mean([f["conditions"][c]["success_rate"] for c in others])),
            "J_mean": float(np.mean([f["conditions"][c]["J_mean"] for c in others])),
        }
    return out


def _comparison_sentence(summary: dict[str, Any], agents_dir: str) -> str:
    comp = summary["comparison"]
    fams = comp["families"]
    n = len(comp["conditions"])
    if not n:
        return "No non-nominal condition was run: nothing to compare."
    parts = []
    for algo in ("ppo", "sac"):
        nom, rand = fams.get(algo), fams.get(f"{algo}-rand")
        if nom is None and rand is None:
            continue

        if nom is None or rand is None:
            continue

        def text(f: dict[str, Any]) -> str:
            return f"{f['success_rate']:.2f} (mean J {format_number(f['J_mean'])} s)"

        parts.append(f"`{algo}` {text(nom)} vs `{algo}-rand` {text(rand)}")
    if not parts:
        return _mismatch_sentence(summary).strip()
    return (f"Mean success over the {n} non-nominal conditions (mean over seeds, then over "
            f"conditions): " + "; ".join(parts) + "." + _mismatch_sentence(summary))


#: Nominal success from which a seed counts as having learned the task.
LEARNED_NOMINAL = 0.9


def _mismatch_sentence(summary: dict[str, Any]) -> str:
    """Success over the plant mismatches of the seeds that learned the nominal task: what
    training on the randomised plant is for, without the seeds that failed to train."""
    mismatch = [c for c in MISMATCH_CONDITIONS if c in summary["conditions"]]
    if not mismatch or "nominal" not in summary["conditions"]:
        return ""
    parts = []
    for fam in FAMILY_ORDER:
        if fam in ANALYTIC_FAMILIES:
            continue
        runs = [c for c in summary["controllers"].values() if c["family"] == fam]
        learned = [c for c in runs
                   if c["conditions"]["nominal"].get("success_rate", 0.0) >= LEARNED_NOMINAL]
        if runs:
            rates = [np.mean([c["conditions"][m]["success_rate"] for m in mismatch])
                     for c in learned]
            rate = f"{100 * np.mean(rates):.0f} %" if rates else "–"
            parts.append(f"`{fam}` {rate} ({len(learned)} of {len(runs)} seeds)")
    if not parts:
        return ""
    return (f" Over the plant mismatches ({', '.join(f'`{m}`' for m in mismatch)}), counting "
            f"only the seeds with at least {100 * LEARNED_NOMINAL:.0f} % nominal success: "
            + "; ".join(parts) + ".")


def worst_conditions(summary: dict[str, Any]) -> dict[str, tuple[str, float]]:
    """Each learned family's worst condition and its success rate there (mean over seeds)."""
    out = {}
    for fam, f in summary["families"].items():
        if fam in ANALYTIC_FAMILIES:
            continue
        rates = {c: v["success_rate"] for c, v in f["conditions"].items()
                 if not math.isnan(v["success_rate"])}
        if rates:
            worst = min(rates, key=lambda c: rates[c])
            out[fam] = (worst, rates[worst])
    return out


def _worst_sentence(summary: dict[str, Any]) -> str:
    worst = worst_conditions(summary)
    if not worst:
        return ""
    parts = [f"`{fam}` {100 * rate:.0f} % (`{cond}`)" for fam, (cond, rate) in worst.items()]
    return ("Worst condition of each learned family (success, mean over seeds): "
            + "; ".join(parts) + ".")


def tracking_table(summary: dict[str, Any]) -> str:
    """Markdown: under ``tracking``, each controller's RMS error over the last second (median
    and largest over the cases) and success; empty without that condition."""
    rows = [(name, c["conditions"]["tracking"]) for name, c in summary["controllers"].items()
            if "rms_final_median" in c["conditions"].get("tracking", {})]
    if not rows:
        return ""
    lines = ["| controller | RMS error, last second: median [mm] | largest [mm] | success |",
             "|---|---|---|---|"]
    for name, t in rows:
        lines.append(f"| {name} | {format_number(1e3 * t['rms_final_median'])} | "
                     f"{format_number(1e3 * t['rms_final_max'])} | "
                     f"{100 * t['success_rate']:.0f} % |")
    ctrl = summary["controllers"]
    analytic = {n: t["rms_final_median"] for n, t in rows
                if ctrl[n]["family"] in ANALYTIC_FAMILIES}
    learned = {fam: f["conditions"]["tracking"].get("rms_final_median", math.nan)
               for fam, f in summary["families"].items() if fam not in ANALYTIC_FAMILIES}
    if analytic and learned:
        best = min(analytic, key=lambda n: analytic[n])
        lower = [f"{fam} ({format_number(1e3 * v)} mm)" for fam, v in learned.items()
                 if v < analytic[best]]
        lines += ["", f"Best analytic tracker: {best}, median {format_number(1e3 * analytic[best])}"
                  " mm. Learned families with a lower median (mean over seeds): "
                  + (", ".join(lower) if lower else "none") + "."]
    return "\n".join(lines)


def _notes(summary: dict[str, Any]) -> list[str]:
    """Generated remarks: conditions under which no controller succeeds, and controllers that
    fail the nominal task."""
    out = []
    ctrl = summary["controllers"]
    for cond in summary["conditions"]:
        rates = [c["conditions"][cond].get("success_rate", math.nan) for c in ctrl.values()
                 if cond in c["conditions"]]
        if rates and all(r == 0 for r in rates):
            out.append(f"No controller succeeds under `{cond}` (every episode ends outside the "
                       "1 mm band): compare J there.")
    if "nominal" in summary["conditions"]:
        # Families, as the table above the notes shows them (mean over seeds).
        weak = [fam for fam, f in summary["families"].items()
                if f["conditions"].get("nominal", {}).get("success_rate", 1.0) < 0.5]
        if weak:
            out.append("Below 50 % success on the nominal task already: "
                       + ", ".join(f"`{n}`" for n in weak) + ".")
    return out


# -- outputs -------------------------------------------------------------------------------------

def _csv_text(results: list[Result], cases: list[BenchmarkCase]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    state_cols = ["x1_0", "x2_0", "F1_0", "F2_0", "a1_0", "a2_0"]
    writer.writerow(["controller", "family", "seed", "condition", "case", "episode_seed",
                     *state_cols, "control_dt", "status", "terminated", *METRIC_NAMES])
    index = {c.name: k for k, c in enumerate(cases)}
    for res in results:
        s = res.spec
        for row in res.rows:
            k = index[row["case"]]
            writer.writerow([s.name, s.family, "" if s.seed is None else s.seed,
                             res.condition.name, row["case"], k,
                             *(repr(float(v)) for v in cases[k].state),
                             repr(float(row["control_dt"])), row["status"],
                             "" if row["terminated"] is None else int(row["terminated"]),
                             *(repr(float(row[m])) for m in METRIC_NAMES)])
    return buf.getvalue()


def _cell(stats: dict[str, Any]) -> str:
    if "success_rate" not in stats or math.isnan(stats["success_rate"]):
        return "–"
    return f"{100 * stats['success_rate']:.0f} % · {format_number(stats['J_mean'])}"


def _columns(summary: dict[str, Any], combined: bool) -> list[str]:
    """The single conditions, or those that combine several (``tracking+...``)."""
    return [c for c in summary["conditions"] if (COMBINE in c) == combined]


def _condition_table(rows: list[tuple[list[str], dict[str, Any]]], head: list[str],
                     names: list[str]) -> str:
    """Markdown: ``head`` columns, then ``success % · mean J [s]`` per condition of ``names``,
    one line per ``(first cells, conditions)`` of ``rows``; a row not run under any of them is
    left out (combined conditions whose reference it cannot see), and so is a table without
    conditions."""
    if not names:
        return ""
    lines = ["| " + " | ".join(head + [f"`{c}`" for c in names]) + " |",
             "|" + "---|" * (len(head) + len(names))]
    for first, conditions in rows:
        cells = [_cell(conditions.get(c, {})) for c in names]
        if set(cells) != {"–"}:
            lines.append("| " + " | ".join(first + cells) + " |")
    return "\n".join(lines)


def family_table(summary: dict[str, Any], combined: bool = False) -> str:
    """Markdown: one row per family, ``success % · mean J [s]`` per single condition (or per
    combined one)."""
    rows = [([f"`{fam_id}`", fam["label"], str(fam["n_seeds"])], fam["conditions"])
            for fam_id, fam in summary["families"].items()]
    return _condition_table(rows, ["id", "controller", "seeds"], _columns(summary, combined))


def family_definitions(summary: dict[str, Any]) -> list[str]:
    """``* `id`: what it is`` for the families the table shows, and once what the informed
    LQRs do where a condition gives them nothing to use."""
    ids = list(summary["families"])
    lines = [f"* `{fam}`: {DEFINITIONS[fam]}." for fam in ids]
    informed = [f"`{fam}`" for fam in ids if fam in INFORMED_CONTROLLERS]
    if informed:
        lines.append(f"* Where a condition has no delay (for `lqr-delay`) or no moving reference "
                     f"(for the tracking LQRs), {', '.join(informed)} act as the switched LQR "
                     "(`lqr-track-act` as the LQR with its activation compensation).")
    return lines


def controller_table(summary: dict[str, Any], combined: bool = False) -> str:
    """Markdown: one row per controller (each seed), ``success % · mean J [s]`` per single
    condition (or per combined one)."""
    rows = [([name, f"{1e3 * c['control_dt']:g}"], c["conditions"])
            for name, c in summary["controllers"].items()]
    return _condition_table(rows, ["controller", "dt [ms]"], _columns(summary, combined))


def condition_table(summary: dict[str, Any]) -> str:
    lines = ["| condition | env kwargs | what changes |", "|---|---|---|"]
    for name, c in summary["conditions"].items():
        lines.append(f"| `{name}` | `{c['env_kwargs']}` | {c['description']} |")
    return "\n".join(lines)


def _intro(n_cases: int, cost: BenchmarkCost) -> str:
    return (f"The benchmark's controllers on its first {n_cases} held-out cases under plant "
            "mismatch, sensor noise and delay, a push and a moving target (`mt_gym.benchmark.robustness`"
            "; each condition is a set of `AgonistAntagonist-v0` kwargs). Each controller at its "
            f"own control period over T = {cost.horizon:g} s, case k's reset seeded with k; cells: "
            "success rate (not terminated and |x̃1| < 1 mm over the last 0.5 s) · mean "
            "`BenchmarkCost` J [s] over the cases; for several seeds the mean over seeds. "
            "`-rand`: agents trained on `AgonistAntagonistRandomized-v0` (mass, Fv, F0M, τ and "
            "LsT drawn per episode). The list under the table says what each id is. "
            "Generated by `mt-gym robustness`.")


def _bullets(summary: dict[str, Any]) -> list[str]:
    notes = _notes(summary)
    return ["", *(f"* {n}" for n in notes)] if notes else []


def _blank_then(text: str) -> list[str]:
    return ["", text] if text else []


def _combined_section(summary: dict[str, Any], title: str) -> list[str]:
    """The family table of the combined conditions under ``title``, then a blank line (nothing
    without them)."""
    table = family_table(summary, combined=True)
    return [title, "", table, ""] if table else []


def _markdown(summary: dict[str, Any], n_cases: int, cost: BenchmarkCost, agents_dir: str,
              image: str | None) -> str:
    lines = ["## Robustness", "", _intro(n_cases, cost), "", "### Conditions", "",
             condition_table(summary), "", "### Per family", "", family_table(summary), "",
             *family_definitions(summary), "",
             _comparison_sentence(summary, agents_dir), "", _worst_sentence(summary),
             *_bullets(summary), "",
             *_combined_section(summary, "### Tracking under mismatch, noise and delay"),
             "### Per controller", "",
             controller_table(summary), *_blank_then(controller_table(summary, combined=True))]
    tracking = tracking_table(summary)
    if tracking:
        lines += ["", "### Tracking", "",
                  "Under `tracking`: the RMS of x̃1 (from the moving target) over the last "
                  "second of each case (infinite for a terminated one).", "", tracking]
    if image:
        lines += ["", f"![robustness]({image})"]
    return "\n".join(lines) + "\n"


def _plot(path: Path, summary: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    rows = list(summary["controllers"])
    cols = list(summary["conditions"])
    succ = np.full((len(rows), len(cols)), np.nan)
    jm = np.full_like(succ, np.nan)
    for i, name in enumerate(rows):
        for j, cond in enumerate(cols):
            st = summary["controllers"][name]["conditions"].get(cond, {})
            succ[i, j] = 100 * st.get("success_rate", np.nan)
            jm[i, j] = st.get("J_mean", np.nan)
    width = max(8.0, 1.9 + 0.85 * len(cols))
    height = 1.2 + 0.42 * len(rows)
    fig, axes = plt.subplots(1, 2, figsize=(2 * width * 0.6, height), constrained_layout=True)
    finite = jm[np.isfinite(jm) & (jm > 0)]
    lo, hi = (finite.min(), finite.max()) if finite.size else (1e-3, 1.0)
    if hi <= lo:
        hi = lo * 10
    panels = ((axes[0], succ, "success rate [%]", plt.get_cmap("RdYlGn"), None),
              (axes[1], jm, "mean J [s] (log colour)", plt.get_cmap("viridis_r"),
               LogNorm(lo, hi)))
    for ax, data, title, cmap, norm in panels:
        if norm is None:
            im = ax.imshow(data, cmap=cmap, vmin=0.0, vmax=100.0, aspect="auto")
        else:
            im = ax.imshow(np.where(data > 0, data, np.nan), cmap=cmap, norm=norm, aspect="auto")
        ax.set_xticks(range(len(cols)), cols, rotation=40, ha="right", fontsize=8)
        ax.set_yticks(range(len(rows)), rows, fontsize=8)
        ax.set_title(title, fontsize=10)
        fig.colorbar(im, ax=ax, shrink=0.8)
        for i in range(len(rows)):
            for j in range(len(cols)):
                v = data[i, j]
                if not np.isfinite(v):
                    text = "–"
                elif norm is None:
                    text = f"{v:.0f}"
                else:
                    text = format_number(float(v), 2)
                level = 0.5 if not np.isfinite(v) else (v / 100 if norm is None else norm(v))
                rgba = cmap(level)
                dark = 0.299 * rgba[0] + 0.587 * rgba[1] + 0.114 * rgba[2] < 0.5
                ax.text(j, i, text, ha="center", va="center", fontsize=7,
                        color="white" if dark else "black")
    fig.suptitle("Robustness: controllers x conditions (success in %, and mean J)", fontsize=11)
    save_figure(fig, path)
    plt.close(fig)


def _validated_on(config: Mapping[str, Any]) -> str:
    """The plants an agent's checkpoint was chosen on (``mt-gym train --validate-on``)."""
    on = (config.get("args") or {}).get("validate_on", "nominal")
    return "nominal plant" if on == "nominal" else "training plants, far starts"


#: The most validations a line of :func:`validation_curve` shows.
CURVE_POINTS = 10


def validation_curve(folder: Path) -> str:
    """The agent's validation curve from its ``evaluations.npz``, one line: success and mean
    ``J`` on the validation set at up to :data:`CURVE_POINTS` validations, evenly spaced, the
    first and the last among them; '–' without a readable file."""
    try:
        with np.load(Path(folder) / "evaluations.npz", allow_pickle=False) as d:
            steps = d["timesteps"]
            success, cost = d["successes"].mean(axis=1), d["costs"].mean(axis=1)
    except (OSError, ValueError, KeyError):
        return "–"
    if not len(steps):
        return "–"
    picks = np.unique(np.linspace(0, len(steps) - 1, min(CURVE_POINTS, len(steps))).round()
                      .astype(int))
    return ", ".join(f"{_steps_text(int(steps[i]))}: {100 * success[i]:.0f} % · "
                     f"{format_number(float(cost[i]))}" for i in picks)


def _steps_text(steps: int) -> str:
    """``400k`` for 400000; exact where that would round (a run's last validation)."""
    return f"{steps // 1000}k" if steps % 1000 == 0 else str(steps)


def randomized_agents_table(summary: dict[str, Any],
                            agents: dict[str, tuple[Mapping[str, Any], Path]]) -> str:
    """The agents trained on the randomised plant: their budgets (``agents``: controller name
    -> its ``config.yml`` and folder) and results here, as the ``randomized-agents`` block of
    ``agents/README.md``."""
    mismatch = [c for c in MISMATCH_CONDITIONS if c in summary["conditions"]]
    lines = ["| agent | env steps | wall time [s] | validated on | exported policy's validation "
             "(step, success, mean J) | success, nominal | mean success, plant mismatches | "
             "mean J [s], plant mismatches |", "|---|---|---|---|---|---|---|---|"]
    commands, curves = [], []
    for name, c in summary["controllers"].items():
        if not c["family"].endswith("-rand"):
            continue
        cfg, folder = agents[name]
        algo = str(cfg.get("algo", c["family"].split("-")[0]))
        # the exported policy's (mt-gym train records it; before, the export was the best)
        best = cfg.get("exported_validation") or cfg.get("best") or {}
        conds = c["conditions"]
        nominal = conds.get("nominal", {}).get("success_rate", math.nan)
        succ = [conds[m].get("success_rate", math.nan) for m in mismatch if m in conds]
        cost = [conds[m].get("J_mean", math.nan) for m in mismatch if m in conds]
        lines.append(
            f"| `{algo}/{folder.name}` | {cfg.get('trained_timesteps', '?')} | "
            f"{cfg.get('wall_time_s', '?')} | {_validated_on(cfg)} | {best.get('timesteps', '?')}, "
            f"{100 * best.get('success_rate', math.nan):.0f} %, {format_number(best.get('mean_J'))} | "
            f"{100 * nominal:.0f} % | {100 * np.mean(succ) if succ else math.nan:.0f} % | "
            f"{format_number(float(np.mean(cost))) if cost else '–'} |")
        commands.append(f"* `{name}`: `{current_flags(cfg.get('command', '?'))}`")
        curves.append(f"* `{name}`: {validation_curve(folder)}")
    if not commands:
        return "No agent trained on the randomised plant was found.\n"
    return "\n".join(lines + ["", f"Plant mismatches: {', '.join(mismatch)}.", ""] + commands
                     + ["", f"Validation curves (`evaluations.npz`: env steps, success · mean J "
                        f"on the validation set, at up to {CURVE_POINTS} validations evenly "
                        "spaced, the first and the last among them):", ""] + curves) + "\n"


def _policies_flag(config: RobustnessConfig) -> str:
    """`` --policies ...`` where the run scored other exported policies than the default's."""
    if tuple(config.policies) == COMMITTED_POLICIES:
        return ""
    return " --policies" + "".join(f" {shlex.quote(p)}" for p in config.policies)


def write_outputs(results: list[Result], cases: list[BenchmarkCase], conditions: list[Condition],
                  cost: BenchmarkCost, config: RobustnessConfig, wall_time: float,
                  ) -> dict[str, Any]:
    """Write every output of :mod:`mt_gym.benchmark.robustness` and return the summary (under
    the folder's lock, as :func:`mt_gym.benchmark.report.write_outputs`); the README blocks
    only with ``config.update_readme``."""
    with locked(config.out_dir):
        return _write_outputs(results, cases, conditions, cost, config, wall_time)


def _write_outputs(results: list[Result], cases: list[BenchmarkCase], conditions: list[Condition],
                   cost: BenchmarkCost, config: RobustnessConfig, wall_time: float,
                   ) -> dict[str, Any]:
    out = Path(config.out_dir)
    summary = summarise(results, conditions)
    reused = sum(r.cached for r in results)
    summary.update({"n_cases": len(cases), "cases": [c.name for c in cases],
                    "wall_time_s": round(wall_time, 1), "n_results": len(results),
                    "n_reused": reused,
                    "compute_time_s": round(sum(r.wall_time for r in results), 1)})
    write_text_atomic(out / "robustness.csv", _csv_text(results, cases))
    png = out / "robustness.png"
    _plot(png, summary)
    write_text_atomic(out / "robustness.md", _markdown(summary, len(cases), cost,
                                                       config.agents_dir, png.name))
    write_text_atomic(out / "summary.json", json.dumps(json_safe(summary), indent=1))
    if config.update_readme:
        readme = Path(config.update_readme)
        md = relative_link(out / "robustness.md", readme.parent)
        # The rollouts' own time first: a --resume run that reuses everything takes no time.
        rerun = (f"; this run computed {len(results) - reused} of {len(results)} results, the "
                 f"rest from the cache, in {wall_time:.0f} s" if reused
                 else f"; this run computed all {len(results)} in {wall_time:.0f} s")
        block = "\n".join([
            "## Robustness: mismatch, noise, delay, a push, tracking", "",
            _intro(len(cases), cost), "", family_table(summary), "",
            *_combined_section(summary, "Tracking under mismatch, noise and delay:"),
            *family_definitions(summary), "",
            _comparison_sentence(summary, config.agents_dir), "", _worst_sentence(summary),
            *_bullets(summary), "",
            f"![robustness]({relative_link(png, readme.parent)})", "",
            f"Conditions, per-seed table: [{md}]({md}). Reproduce: `mt-gym robustness --out-dir "
            f"results/robustness --overwrite --update-readme README.md{_policies_flag(config)}` "
            "(the rollouts took "
            f"{summary['compute_time_s']:.0f} s in all{rerun}; `--resume` reuses finished "
            "results)."])
        replace_marked_block(readme, "robustness", block)
    agents_readme = (Path(config.agents_dir, "README.md")
                     if config.agents_dir and config.update_readme else None)
    if agents_readme is not None and agents_readme.is_file() and not config.max_cases \
            and "<!-- randomized-agents:start -->" in agents_readme.read_text(encoding="utf-8"):
        agents = {r.spec.name: (r.spec.config or {}, r.spec.folder) for r in results
                  if r.spec.folder is not None}
        replace_marked_block(agents_readme, "randomized-agents",
                             randomized_agents_table(summary, agents))
    return summary
