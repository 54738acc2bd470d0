"""Run a sweep on Ray: start Ray on this machine or join a cluster, run the grid (one Tune
experiment) or the searches (one per variant and algo), then write the tables.

Ray Tune schedules the trials (one CPU each times ``train.threads``, at most
``max_concurrent`` at once); what a trial does and writes is :func:`mt_gym.sweep.trials.run_trial`,
so the trial records, not Tune's experiment state, are what ``resume`` reads: a finished trial
is never run again, an interrupted one continues from its last training checkpoint, and a
resumed search gives the Optuna searcher the finished samples as evaluated points.
"""

from __future__ import annotations

import os
import platform
import shutil
import time
from pathlib import Path
from typing import Any

import yaml

from ..checks import require_non_negative_int
from ..outputs import make_unique_dir, write_text_atomic
from ..record_paths import recorded_command
from .config import SweepConfig
from .progress import ProgressState, make_progress
from .trials import (
    DONE,
    grid_trials,
    load_records,
    run_trial,
    rungs,
    search_trial,
    write_record,
)

__all__ = ["experiment_dir", "run_sweep"]


class TrialFailed(RuntimeError):
    """Raised inside Ray for a failed trial, so that Tune marks it as errored (its record holds
    the error and the traceback)."""


def _grid_trainable(tune_config: dict[str, Any], specs: dict[str, Any],
                    config: SweepConfig) -> None:
    from ray import tune

    record = run_trial(specs[tune_config["trial_id"]], config, report=tune.report)
    if record["status"] == "failed":
        raise TrialFailed(f"trial {record['trial_id']}: {record['error']}")


def _search_trainable(tune_config: dict[str, Any], config: SweepConfig, variant: str,
                      algo: str) -> None:
    from ray import tune

    tune_id = tune.get_context().get_trial_id()
    spec = search_trial(config, variant, algo, tune_id, tune_config)
    record = run_trial(spec, config, report=tune.report)
    if record["status"] == "failed":
        raise TrialFailed(f"trial {record['trial_id']}: {record['error']}")


def _error_of(config: SweepConfig, trial_id: str) -> str:
    """The error of a failed trial from its record; a trial whose process ended without
    recording its failure (a worker that died) gets a failed record here."""
    record = load_records(config.results_dir).get(trial_id)
    if record is not None and record["status"] == "failed":
        return str(record.get("error", "error"))
    record = dict(record or {"trial_id": trial_id, "params": {}})
    record.update({"status": "failed", "finished": time.time(),
                   "error": "the trial's process ended without a result (worker died?)"})
    write_record(config.results_dir, record)
    return str(record["error"])


def _mark_stopped(config: SweepConfig, trial_id: str) -> None:
    records = load_records(config.results_dir)
    record = records.get(trial_id)
    if record is not None and record["status"] == "partial":
        record["status"] = "stopped"
        record["finished"] = time.time()
        write_record(config.results_dir, record)


def experiment_dir(config: SweepConfig, name: str) -> Path:
    """A new folder for one Ray Tune experiment, ``{results_dir}/_tune/{name}__{n}`` (``n``:
    the start in nanoseconds), created exclusively: two sweeps into one results folder, even in
    the same second, never share Tune's experiment state. (A resumed sweep starts a new one:
    resume reads the trial records, not Tune's state.)"""
    return make_unique_dir(config.results_dir / "_tune", name)


def _run_config(config: SweepConfig, name: str, callbacks: list[Any]) -> Any:
    from ray import tune

    folder = experiment_dir(config, name)
    return tune.RunConfig(name=folder.name, storage_path=str(folder.parent), verbose=0,
                          callbacks=callbacks, failure_config=tune.FailureConfig(max_failures=0))


def _run_grid(config: SweepConfig, max_concurrent: int) -> None:
    from ray import tune

    specs = grid_trials(config)
    records = load_records(config.results_dir)
    todo = [s for s in specs if records.get(s.trial_id, {}).get("status") not in DONE]
    print(f"grid: {len(specs)} trials, {len(specs) - len(todo)} already finished, "
          f"{len(todo)} to run", flush=True)
    if not todo:
        return
    state = ProgressState(len(todo), "benchmark_J", "min")

    def name_of(trial: Any) -> str:
        return str(trial.config["trial_id"])

    progress = make_progress(state, name_of,
                             error_of=lambda trial: _error_of(config, name_of(trial)))
    trainable = tune.with_resources(
        tune.with_parameters(_grid_trainable, specs={s.trial_id: s for s in todo}, config=config),
        {"cpu": config.train.threads})
    tuner = tune.Tuner(
        trainable, param_space={"trial_id": tune.grid_search([s.trial_id for s in todo])},
        tune_config=tune.TuneConfig(max_concurrent_trials=max_concurrent or None,
                                    time_budget_s=config.time_budget_s or None),
        run_config=_run_config(config, "grid", [progress]))
    tuner.fit()


def _run_search(config: SweepConfig, variant: str, algo: str, max_concurrent: int) -> None:
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler, FIFOScheduler

    from .space import tune_space

    search = config.search
    assert search is not None
    prefix = f"{variant}__{algo}__"
    records = {k: r for k, r in load_records(config.results_dir).items() if k.startswith(prefix)
               and r["params"]}
    done = [r for r in records.values() if r["status"] in DONE
            and isinstance(r.get(search.metric), (int, float))]
    for r in records.values():  # samples of an interrupted sweep are abandoned, not rerun
        if r["status"] in ("running", "partial"):
            write_record(config.results_dir, {**r, "status": "interrupted"})
    remaining = search.num_samples - len(done)
    print(f"search {variant}/{algo}: {search.num_samples} samples, {len(done)} already "
          f"finished, {max(remaining, 0)} to run", flush=True)
    if remaining <= 0:
        return
    if search.searcher == "optuna":
        from ray.tune.search.optuna import OptunaSearch

        kwargs: dict[str, Any] = {}
        if done:
            kwargs = {"points_to_evaluate": [r["tune_config"] for r in done],
                      "evaluated_rewards": [float(r[search.metric]) for r in done]}
        searcher: Any = OptunaSearch(seed=search.seed + len(done), **kwargs)
    else:
        from ray.tune.search import BasicVariantGenerator

        searcher = BasicVariantGenerator(random_state=search.seed + len(done))
    env = next(v for v in config.envs if v.name == variant)
    n_rungs = len(rungs(int(config.section(env, algo)["n_timesteps"]), search.report_every))
    scheduler = (ASHAScheduler(time_attr="training_iteration", max_t=n_rungs,
                               grace_period=min(search.grace_period, n_rungs),
                               reduction_factor=search.reduction_factor)
                 if search.scheduler == "asha" else FIFOScheduler())
    state = ProgressState(remaining, search.metric, search.mode)

    def name_of(trial: Any) -> str:
        return prefix + str(trial.trial_id)

    progress = make_progress(state, name_of,
                             on_stopped=lambda trial: _mark_stopped(config, name_of(trial)),
                             error_of=lambda trial: _error_of(config, name_of(trial)))
    trainable = tune.with_resources(
        tune.with_parameters(_search_trainable, config=config, variant=variant, algo=algo),
        {"cpu": config.train.threads})
    tuner = tune.Tuner(
        trainable, param_space=tune_space(search.space[algo]),
        tune_config=tune.TuneConfig(metric=search.metric, mode=search.mode, search_alg=searcher,
                                    scheduler=scheduler, num_samples=remaining,
                                    max_concurrent_trials=max_concurrent or None,
                                    time_budget_s=config.time_budget_s or None),
        run_config=_run_config(config, f"search_{variant}_{algo}", [progress]))
    tuner.fit()


def _init_ray(address: str | None, num_cpus: int, dashboard: bool) -> bool:
    """Start Ray here, or join ``address``; return whether this call started it."""
    import ray

    if ray.is_initialized():
        return False
    os.environ.setdefault("RAY_USAGE_STATS_PROMPT_ENABLED", "0")
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")  # Tune's own tables off: ours are below
    if address:
        context = ray.init(address=address, log_to_driver=False)
    else:
        # "local": a new Ray of our own, even where `ray start` runs one on this machine
        context = ray.init(address="local", num_cpus=num_cpus or None, log_to_driver=False,
                           include_dashboard=None if dashboard else False)
    url = getattr(context, "dashboard_url", None)
    print(f"Ray {ray.__version__}: {'joined ' + address if address else 'started on this machine'}"
          f", {ray.cluster_resources().get('CPU', 0):g} CPUs on {len(ray.nodes())} node(s); "
          f"dashboard: {'http://' + url if url else 'not available'}", flush=True)
    return True


def run_sweep(config: SweepConfig, address: str | None = None, max_concurrent: int = 0,
              resume: bool = False, num_cpus: int = 0, dashboard: bool = True,
              readme: str | Path | None = None, command: str = "",
              overwrite: bool = False) -> dict[str, Any]:
    """Run every trial of ``config`` not yet finished, then write the tables.

    Parameters
    ----------
    config : SweepConfig
    address : str, optional
        A running Ray cluster (``auto``, ``ray://host:10001``); ``None`` starts Ray here.
    max_concurrent : int
        Trials at once (0: as many as the CPUs allow).
    resume : bool
        Continue the sweep of the results folder: finished trials are kept.
    num_cpus : int
        CPUs of a Ray started here (0: all).
    dashboard : bool
        Serve Ray's dashboard when its packages are installed (a Ray started here).
    readme : str or Path, optional
        README whose ``sweep`` block is regenerated from the results.
    command : str
        The command line, recorded in ``sweep.md``.
    overwrite : bool
        Start the sweep of the results folder over: the records of its finished trials
        (``trials/``) are deleted first.

    Returns
    -------
    dict
        The summary of :func:`mt_gym.sweep.aggregate.aggregate`.

    Raises
    ------
    ValueError
        If the results folder holds trials and ``resume`` is false, or ``max_concurrent`` or
        ``num_cpus`` is negative.
    """
    try:
        import ray
    except ImportError as exc:
        raise ImportError("mt-gym sweep needs the extras rl and distributed: "
                          "pip install -e \".[rl,distributed]\"") from exc

    from .aggregate import aggregate

    max_concurrent = require_non_negative_int("max_concurrent", max_concurrent)
    num_cpus = require_non_negative_int("num_cpus", num_cpus)
    if load_records(config.results_dir) and not resume:
        if not overwrite:
            raise ValueError(f"out_dir {config.results_dir} holds the trials of a sweep: pass "
                             "--resume to continue it, --overwrite to start it over, or "
                             "another --out-dir")
        shutil.rmtree(config.results_dir / "trials")
    config.results_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(config.results_dir / "sweep.yml", yaml.safe_dump(config.raw, sort_keys=False))
    t0 = time.perf_counter()
    load = os.getloadavg()[0]
    started = _init_ray(address, num_cpus, dashboard)
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        nodes = len(ray.nodes())
        if config.search is None:
            _run_grid(config, max_concurrent)
        else:
            for variant in config.envs:
                for algo in config.algos:
                    _run_search(config, variant.name, algo, max_concurrent)
    finally:
        if started:
            ray.shutdown()
    meta = {"command": recorded_command(command or "mt-gym sweep", config.workdir),
            "ray": ray.__version__,
            "address": f"joined {address}" if address else "started by the sweep",
            "cpus": f"{cpus:g}", "nodes": nodes, "max_concurrent": max_concurrent or "unlimited",
            "python": platform.python_version(), "load_average_at_start": f"{load:.2f}",
            "wall_time_s": round(time.perf_counter() - t0, 1)}
    summary = aggregate(config, meta, readme)
    status = summary["status"]
    print(f"sweep {config.name}: {summary['n_trials']} trials, {status['ok']} ok, "
          f"{status['stopped']} stopped early, {status['failed']} failed; tables in "
          f"{config.results_dir / 'sweep.md'}", flush=True)
    return summary
