"""From trial records to tables: the benchmark's outputs per variant, ``sweep.md`` and
``sweep.json``, and the README block.

For a grid, the seeds of each algorithm of a variant are one family of the benchmark's report
(:func:`mt_gym.benchmark.report.write_outputs`): ``{variant}/benchmark/benchmark.md`` is the
benchmark table (mean ± std over seeds) of the sweep's agents, next to the tanh-PD (the paper's
law, mt_gym's gains) and the
switched LQR on the same cases (and J*, the optimal-control reference, when the sweep names a
cache of it), with no extra step. For a search, ``sweep.md`` ranks the sampled configurations
of each (variant, algo) by the search metric and ``best/{variant}/{algo}.yml`` is the best one
in zoo format.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..outputs import replace_marked_block, write_text_atomic
from ..record_paths import current_flags, recorded_path
from .config import SweepConfig
from .trials import load_records, record_agent_dir, record_trial_folder

__all__ = ["aggregate"]


def _cases(config: SweepConfig) -> list[Any]:
    from ..benchmark.cases import first_cases

    ev = config.evaluation
    return first_cases(ev.n_random, ev.seed, ev.max_cases)


def analytic_runs(config: SweepConfig, cases: list[Any]) -> list[Any]:
    """The analytic controllers of :func:`mt_gym.benchmark.analytic.analytic_controllers` and, with
    ``optimal_cache``, the optimal-control reference J* on the sweep's cases, as
    :class:`mt_gym.benchmark.ControllerRun`."""
    from ..benchmark.analytic import analytic_runs
    from ..benchmark.episodes import run_optimal
    from ..cost import BenchmarkCost

    cost = BenchmarkCost()
    runs = []
    if config.evaluation.analytic:
        runs += analytic_runs(cases, cost)
    if config.evaluation.optimal_cache:
        runs.append(run_optimal(cases, cost, config.evaluation.optimal_cache, progress=False))
    return runs


def _pm(values: list[float], digits: int = 4) -> str:
    vals = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if not vals.size:
        return "–"
    if vals.size == 1:
        return f"{vals[0]:.{digits}g}"
    return f"{vals.mean():.{digits}g} ± {vals.std():.2g}"


def group_stats(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean and std over the ok trials (seeds) of a group's benchmark and validation scores."""
    ok = [r for r in records if r["status"] == "ok"]
    out: dict[str, Any] = {"n_trials": len(records), "n_ok": len(ok),
                           "n_failed": sum(r["status"] == "failed" for r in records),
                           "seeds": sorted(r["seed"] for r in ok)}
    for key in ("benchmark_success", "benchmark_J", "validation_J", "train_wall_time_s"):
        vals = np.array([r[key] for r in ok if r.get(key) is not None], dtype=float)
        out[f"{key}_mean"] = float(vals.mean()) if vals.size else math.nan
        out[f"{key}_std"] = float(vals.std()) if vals.size else math.nan
    return out


def write_best(config: SweepConfig, records: dict[str, dict[str, Any]]) -> dict[str, Path]:
    """For a search: the best trial of each (variant, algo) by the search metric among those
    that ran their whole budget (not stopped early), written as a zoo hyperparameter file
    ``best/{variant}/{algo}.yml`` (the section the trial trained with).

    Returns
    -------
    dict
        ``"{variant}/{algo}"`` -> path of the file written.
    """
    search = config.search
    assert search is not None
    sign = 1.0 if search.mode == "min" else -1.0
    out = {}
    for variant in config.envs:
        for algo in config.algos:
            group = [r for r in records.values() if r["variant"] == variant.name
                     and r["algo"] == algo and r["params"] and r["status"] == "ok"
                     and math.isfinite(r.get(search.metric, math.nan))]
            if not group:
                continue
            best = min(group, key=lambda r: sign * r[search.metric])
            hp = record_trial_folder(config, best) / "hyperparams" / f"{algo}.yml"
            from ..rl.zoo import zoo_hyperparams

            # policy_kwargs in the zoo's string form, so rl_zoo3.train reads the file too
            section = {env_id: zoo_hyperparams(s) for env_id, s in
                       yaml.safe_load(hp.read_text(encoding="utf-8")).items()}
            path = config.results_dir / "best" / variant.name / f"{algo}.yml"
            header = (f"# best of {len(group)} trials of sweep {config.name!r} by "
                      f"{search.metric} = {best[search.metric]:.6g} "
                      f"(trial {best['trial_id']}); zoo format, read by mt_gym.rl.hyperparams\n")
            write_text_atomic(path, header + yaml.safe_dump(section, sort_keys=False))
            out[f"{variant.name}/{algo}"] = path
    return out


def _grid_table(config: SweepConfig, records: dict[str, dict[str, Any]]) -> tuple[str, dict]:
    lines = ["| variant | algo | trials ok | benchmark success | benchmark mean J [s] | "
             "validation mean J [s] | training wall time [s] |", "|---|---|---|---|---|---|---|"]
    stats = {}
    for variant in config.envs:
        for algo in config.algos:
            group = [r for r in records.values() if r["variant"] == variant.name
                     and r["algo"] == algo and not r["params"]]
            if not group:
                continue
            st = group_stats(group)
            stats[f"{variant.name}/{algo}"] = st
            ok = [r for r in group if r["status"] == "ok"]
            succ = [100 * r["benchmark_success"] for r in ok]
            lines.append(
                f"| {variant.name} | {algo} | {st['n_ok']}/{st['n_trials']} | "
                f"{_pm(succ, 3)} % | {_pm([r['benchmark_J'] for r in ok])} | "
                f"{_pm([r.get('validation_J', math.nan) for r in ok])} | "
                f"{_pm([r.get('train_wall_time_s') or math.nan for r in ok], 3)} |")
    return "\n".join(lines), stats


def _search_tables(config: SweepConfig, records: dict[str, dict[str, Any]]) -> list[str]:
    assert config.search is not None
    metric, sign = config.search.metric, 1.0 if config.search.mode == "min" else -1.0
    lines = []
    for variant in config.envs:
        for algo in config.algos:
            group = [r for r in records.values() if r["variant"] == variant.name
                     and r["algo"] == algo and r["params"]]
            if not group:
                continue
            keys = list(config.search.space[algo])
            group.sort(key=lambda r: sign * r.get(metric, math.nan)
                       if math.isfinite(r.get(metric, math.nan)) else math.inf)
            lines += [f"**{variant.name}, {algo}**: {len(group)} trials "
                      f"({sum(r['status'] == 'stopped' for r in group)} stopped early, "
                      f"{sum(r['status'] == 'failed' for r in group)} failed)", "",
                      "| trial | status | env steps | " + " | ".join(keys) + f" | {metric} |",
                      "|---|---|---|" + "---|" * len(keys) + "---|"]
            for r in group:
                vals = " | ".join(_value(r["params"].get(k)) for k in keys)
                lines.append(f"| {r['trial_id'].rsplit('__', 1)[1]} | {r['status']} | "
                             f"{r.get('timesteps', '–')} | {vals} | "
                             f"{_value(r.get(metric, math.nan))} |")
            lines.append("")
    return lines


def _value(v: Any) -> str:
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    return "–" if v is None else str(v)


def aggregate(config: SweepConfig, meta: dict[str, Any] | None = None,
              readme: str | Path | None = None) -> dict[str, Any]:
    """Write the tables of every finished trial (module docstring).

    Parameters
    ----------
    config : SweepConfig
    meta : dict, optional
        How the sweep ran (wall time, CPUs, address, concurrency), for ``sweep.md``.
    readme : str or Path, optional
        A README whose ``sweep`` block is regenerated from this sweep (:func:`readme_block`).

    Returns
    -------
    dict
        The summary (also ``sweep.json``).
    """
    from ..benchmark import BenchmarkConfig, ControllerRun
    from ..benchmark.report import write_outputs
    from ..rl.zoo import read_agent_info

    meta = dict(meta or {})
    records = load_records(config.results_dir)
    summary: dict[str, Any] = {"name": config.name,
                               "results_dir": recorded_path(config.results_dir, config.workdir),
                               "meta": meta, "n_trials": len(records),
                               "status": {s: sum(r["status"] == s for r in records.values())
                                          for s in ("ok", "stopped", "failed", "partial",
                                                    "running")}}
    md = [f"# Sweep `{config.name}`", ""]
    if meta:
        md += ["* " + ", ".join(f"{k}: {current_flags(v) if k == 'command' else v}"
                                for k, v in meta.items()), ""]
    grid = [r for r in records.values() if not r["params"]]
    if grid:
        cases = _cases(config)
        refs = analytic_runs(config, cases)
        table, stats = _grid_table(config, records)
        summary["groups"] = stats
        md += ["Grid: benchmark scores of each trained agent on "
               f"{len(cases)} benchmark cases, mean ± std over the seeds.", "", table, ""]
        for variant in config.envs:
            ok = [r for r in grid if r["variant"] == variant.name and r["status"] == "ok"]
            if not ok:
                continue
            runs = list(refs) + [ControllerRun(f"{r['algo']}-{r['seed']}", r["algo"], r["seed"],
                                               rows=r["rows"]) for r in ok]
            out = config.results_dir / variant.name / "benchmark"
            settings = BenchmarkConfig(
                agents_dir="", out_dir=str(out), update_readme="",
                optimal=bool(config.evaluation.optimal_cache), n_random=config.evaluation.n_random,
                seed=config.evaluation.seed, max_cases=config.evaluation.max_cases,
                save_trajectories="none", progress=False)
            agents = [read_agent_info(record_agent_dir(config, r), variant.env_id) for r in ok]
            write_outputs(runs, cases, _cost(), settings, agents,
                          wall_time=sum(r["wall_time_s"] for r in ok))
            md.append(f"* {variant.name}: the benchmark table "
                      f"[{variant.name}/benchmark/benchmark.md]({variant.name}/benchmark/"
                      "benchmark.md)")
        md.append("")
    if config.search is not None:
        best = write_best(config, records)
        summary["best"] = {k: recorded_path(v, config.workdir) for k, v in best.items()}
        md += [f"Search: {config.search.num_samples} samples per (variant, algo), "
               f"{config.search.searcher} searcher, scheduler {config.search.scheduler}, "
               f"metric {config.search.metric} ({config.search.mode}) on the validation set.", ""]
        md += _search_tables(config, records)
        md += [f"* best {k}: `{Path(v).relative_to(config.results_dir)}`"
               for k, v in best.items()] + [""]
    failed = [r for r in records.values() if r["status"] == "failed"]
    if failed:
        md += ["Failed trials:", ""] + [f"* `{r['trial_id']}`: {r['error']}" for r in failed] + [""]
    summary["failed"] = {r["trial_id"]: r["error"] for r in failed}
    write_text_atomic(config.results_dir / "sweep.md", "\n".join(md))
    write_text_atomic(config.results_dir / "sweep.json", json.dumps(summary, indent=1,
                                                                    default=str))
    if readme:
        replace_marked_block(readme, "sweep", readme_block(config, summary, md, Path(readme)))
    return summary


def _cost() -> Any:
    from ..cost import BenchmarkCost

    return BenchmarkCost()


def _measurements(folder: Path, base: Path) -> list[str]:
    """One table row per ``*/sweep.json`` in ``folder``: how each sweep ran."""
    rows = []
    for path in sorted(folder.glob("*/sweep.json")):
        s = json.loads(path.read_text(encoding="utf-8"))
        m = s.get("meta", {})
        try:
            where = path.parent.resolve().relative_to(base.resolve())
        except ValueError:
            where = path.parent
        command = current_flags(m.get("command", "?"))
        rows.append(f"| `{where}/` | `{command}` | {m.get('address', 'local')} | "
                    f"{m.get('cpus', '?')} / {m.get('nodes', '?')} | "
                    f"{m.get('load_average_at_start', '?')} | {m.get('wall_time_s', '?')} | "
                    f"{s['status']['ok']} / {s['status']['failed']} |")
    return rows


def readme_block(config: SweepConfig, summary: dict[str, Any], md: list[str],
                 readme: Path) -> str:
    """The README's ``sweep`` section: how to run a sweep, and what this sweep measured."""
    try:
        rel = config.results_dir.resolve().relative_to(readme.resolve().parent)
    except ValueError:
        rel = config.results_dir
    meta = summary.get("meta", {})
    lines = [
        "## Sweeps: seeds and hyperparameters on Ray",
        "",
        "`mt-gym sweep CONFIG.yaml` (extras `rl` and `distributed`: `pip install -e "
        "\".[rl,distributed]\"`) runs a grid of algorithms × seeds × env variants, or a "
        "hyperparameter search (Ray Tune, Optuna searcher, ASHA early stopping), on Ray. Each "
        "trial is the ordinary `mt-gym train` run followed by the benchmark's evaluation of its "
        "agent; all trials write into one results folder with the layout of single runs "
        "(`{variant}/runs/`, `{variant}/agents/{algo}/{env}_{seed}/`), one record per trial in "
        "`trials/`, and the tables: `sweep.md` and, for a grid, the benchmark table of every "
        "variant over its seeds (`{variant}/benchmark/benchmark.md`, mean ± std over seeds, "
        "next to the PD and the LQR). A search writes its best configuration as a zoo file "
        "(`best/{variant}/{algo}.yml`) and ranks on the validation set, never on the held-out "
        "benchmark cases. The sweep file's fields are documented in `mt_gym/sweep/config.py`; "
        "[agents/sweeps/example.yaml](agents/sweeps/example.yaml) is a full example.",
        "",
        "```bash",
        "mt-gym sweep agents/sweeps/example.yaml                     # Ray embedded on this "
        "machine",
        "mt-gym sweep agents/sweeps/example.yaml --max-concurrent 4  # at most 4 trials at once",
        "mt-gym sweep agents/sweeps/example.yaml --resume            # after an interruption: "
        "finished trials are kept",
        "```",
        "",
        "The terminal shows the trials running, done and failed and the best score so far; a "
        "failed trial is listed with its error and the others go on. `--resume` skips the "
        "trials whose record is `ok` (or stopped early) and continues an interrupted training "
        "from its last checkpoint; `mt-gym benchmark --agents-dir RESULTS/{variant}/agents` "
        "scores a grid's agents on all cases exactly as the shipped ones. Ray's dashboard is "
        "served when Ray's dashboard packages are installed (`pip install "
        "\"ray[default]\"`); its address is printed.",
        "",
        "On a cluster: start Ray on one machine with `ray start --head --port 6379`, join the "
        "others with `ray start --address HEAD:6379`, and run the same command anywhere on the "
        "cluster with `--address auto` (or from outside with `--address ray://HEAD:10001`). "
        "Every machine needs this package installed (`pip install -e \".[rl,distributed]\"`) "
        "and the results folder on a file system they all mount (as Ray Tune's storage), since "
        "each trial writes its run where it runs.",
        "",
        "Measured here, on this machine (every sweep whose results lie beside this one; "
        "the budgets are tiny: they time the machinery, the agents are not trained; a Ray "
        "started by the sweep counts in its wall time, a joined one, started with `ray start "
        "--head` on this machine, does not):",
        "",
        "| results | command | Ray | CPUs / nodes | load average at the start | wall time [s] | "
        "trials ok / failed |",
        "|---|---|---|---|---|---|---|",
        *_measurements(config.results_dir.parent, readme.parent),
        "",
        f"`{rel}/` in detail:",
        "",
    ]
    body = md[4:] if meta else md[2:]  # without the title and the line of ``meta``
    body = [ln.replace("](", f"]({rel}/") if "benchmark.md](" in ln else ln for ln in body]
    return "\n".join(lines + body).rstrip() + "\n"
