"""The trials of a sweep, where they write, and one trial from training to evaluation.

Layout of the results folder (one for the whole sweep)::

    {results_dir}/
      sweep.yml                                the sweep file as read
      {variant}/hyperparams/{algo}.yml         grid: the zoo file its trials trained with
      {variant}/runs/{env}__{algo}__{seed}__{time}/   grid: ordinary ``mt-gym train`` runs
      {variant}/agents/{algo}/{env}_{seed}/    grid: ordinary exported agents (zoo layout)
      {variant}/benchmark/                     grid: the benchmark's outputs over the seeds
      search/{variant}__{algo}/{tune id}/{hyperparams,runs,agents}/   search trials
      best/{variant}/{algo}.yml                search: the best configuration, zoo format
      trials/{trial id}.json                   one record per trial (below)
      sweep.md, sweep.json                     the summary
      _tune/                                   Ray Tune's own experiment folders

so ``mt-gym benchmark --agents-dir {results_dir}/{variant}/agents`` scores a grid's agents like
shipped ones. A grid trial is ``{variant}__{algo}__{seed}``; a search trial
``{variant}__{algo}__{tune id}``.

A trial (:func:`run_trial`) writes the zoo file, runs :func:`mt_gym.rl.training.train`
(continuing the newest checkpointed run of its env, algo and seed if there is one), then scores
the exported agent on the benchmark cases with :func:`mt_gym.benchmark.episodes.run_policy`. Its
record ``trials/{id}.json`` (written atomically) has ``status``: ``running``, ``partial`` (a
search trial between two reports), ``stopped`` (stopped early by the scheduler), ``ok``,
``failed`` (with ``error`` and ``traceback``) or ``interrupted`` (a search sample of an
interrupted sweep, abandoned when it resumes). ``--resume`` skips the trials whose record is
``ok`` or ``stopped``, runs a failed grid trial again, and continues an interrupted grid trial
from its newest training checkpoint. The paths a record names (``trial_dir``, ``agent_dir``,
``run_dir``, ``resumed_from``, and those of the training's own records) are relative to the
sweep command's working directory (:mod:`mt_gym.record_paths`); the aggregation finds a trial's
folders from the layout above (:func:`trial_folder`), so a results folder moved or read from
elsewhere still aggregates.
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..outputs import write_text_atomic
from ..record_paths import recorded_path
from ..rl.zoo import agent_dir, checkpoint_files, run_dirs, run_files
from .config import SweepConfig

__all__ = ["grid_trials", "load_records", "run_trial", "rungs", "search_trial", "write_record"]

#: Statuses of a finished trial: ``--resume`` does not run these again.
DONE = ("ok", "stopped")


@dataclass(frozen=True)
class TrialSpec:
    """Everything a trial needs, picklable (sent to Ray's workers).

    Attributes
    ----------
    trial_id : str
    variant, algo, env_id : str
    seed : int
    section : dict
        The zoo section it trains with.
    trial_dir : str
        Absolute folder holding ``hyperparams/``, ``runs/`` and ``agents/``.
    params : dict
        Searched zoo key -> value (empty in a grid).
    tune_config : dict
        The configuration Ray Tune sampled (empty in a grid).
    """

    trial_id: str
    variant: str
    algo: str
    seed: int
    env_id: str
    section: dict[str, Any]
    trial_dir: str
    params: dict[str, Any] = field(default_factory=dict)
    tune_config: dict[str, Any] = field(default_factory=dict)

    @property
    def agent_dir(self) -> Path:
        """``{trial_dir}/agents/{algo}/{env_id}_{seed}``."""
        return agent_dir(Path(self.trial_dir, "agents"), self.algo, self.env_id, self.seed)


def trial_folder(config: SweepConfig, variant: str, algo: str, tune_id: str | None = None) -> Path:
    """Where a trial writes (module docstring): ``{results_dir}/{variant}`` for a grid trial
    (``tune_id`` None; its seeds share the folder), else
    ``{results_dir}/search/{variant}__{algo}/{tune_id}``."""
    if tune_id is None:
        return config.results_dir / variant
    return config.results_dir / "search" / f"{variant}__{algo}" / tune_id


def record_trial_folder(config: SweepConfig, record: dict[str, Any]) -> Path:
    """:func:`trial_folder` of a trial record: a search trial's id ends in its Tune id."""
    tune_id = str(record["trial_id"]).rsplit("__", 1)[1] if record.get("params") else None
    return trial_folder(config, record["variant"], record["algo"], tune_id)


def record_agent_dir(config: SweepConfig, record: dict[str, Any]) -> Path:
    """The agent folder a trial record's trial exported to."""
    return agent_dir(record_trial_folder(config, record) / "agents", record["algo"],
                     record["env_id"], int(record["seed"]))


def grid_trials(config: SweepConfig) -> list[TrialSpec]:
    """The trials of a grid sweep: variants x algos x seeds, in that order."""
    out = []
    for variant in config.envs:
        for algo in config.algos:
            section = config.section(variant, algo)
            for seed in config.seeds:
                out.append(TrialSpec(f"{variant.name}__{algo}__{seed}", variant.name, algo, seed,
                                     variant.env_id, section,
                                     str(trial_folder(config, variant.name, algo))))
    return out


def search_trial(config: SweepConfig, variant_name: str, algo: str, tune_id: str,
                 tune_config: dict[str, Any]) -> TrialSpec:
    """The trial of one sampled configuration (trained with the sweep's first seed)."""
    from .config import set_dotted
    from .space import decode

    assert config.search is not None
    variant = next(v for v in config.envs if v.name == variant_name)
    params = decode(config.search.space[algo], tune_config)
    section = config.section(variant, algo)
    for key, value in params.items():
        set_dotted(section, key, value)
    folder = trial_folder(config, variant.name, algo, tune_id)
    return TrialSpec(f"{variant.name}__{algo}__{tune_id}", variant.name, algo, config.seeds[0],
                     variant.env_id, section, str(folder), params, dict(tune_config))


def record_path(results_dir: str | Path, trial_id: str) -> Path:
    """``{results_dir}/trials/{trial_id}.json``."""
    return Path(results_dir, "trials", f"{trial_id}.json")


def write_record(results_dir: str | Path, record: dict[str, Any]) -> None:
    """Write a trial record atomically."""
    write_text_atomic(record_path(results_dir, record["trial_id"]),
                      json.dumps(record, indent=1, default=str))


def load_records(results_dir: str | Path) -> dict[str, dict[str, Any]]:
    """Trial id -> record, for every record in the results folder."""
    out = {}
    for path in sorted(Path(results_dir, "trials").glob("*.json")):
        record = json.loads(path.read_text(encoding="utf-8"))
        out[record["trial_id"]] = record
    return out


def rungs(n_timesteps: int, report_every: int) -> list[int]:
    """Cumulative budgets at which a trial reports: every ``report_every`` steps and at the end.

    Examples
    --------
    >>> rungs(1000, 400)
    [400, 800, 1000]
    >>> rungs(1000, 0)
    [1000]
    """
    if report_every <= 0 or report_every >= n_timesteps:
        return [n_timesteps]
    out = list(range(report_every, n_timesteps, report_every))
    return out + [n_timesteps]


def _latest_checkpointed(runs_dir: Path, env_id: str, algo: str, seed: int) -> Path | None:
    runs = [r for r in run_dirs(runs_dir, env_id, algo, seed)
            if checkpoint_files(r)["progress"].is_file()]
    return runs[-1] if runs else None


def _validation(run_dir: Path) -> dict[str, float]:
    best = run_files(run_dir)["best"]
    if not best.is_file():
        return {"validation_J": math.nan, "validation_success": math.nan}
    data = json.loads(best.read_text(encoding="utf-8"))
    return {"validation_J": float(data["mean_J"]), "validation_success": float(data["success_rate"]),
            "validation_timesteps": int(data["timesteps"])}


def evaluate(spec: TrialSpec, config: SweepConfig) -> list[dict[str, Any]]:
    """Score the trial's exported agent on the benchmark cases: one row per case."""
    from ..benchmark.cases import first_cases
    from ..benchmark.episodes import run_policy
    from ..benchmark.learned import agent_control_dt
    from ..cost import BenchmarkCost
    from ..rl.loading import load_agent

    ev = config.evaluation
    cases = first_cases(ev.n_random, ev.seed, ev.max_cases)
    agent = load_agent(spec.agent_dir, spec.env_id)
    run = run_policy(agent.name, spec.algo, agent, agent_control_dt(agent), cases,
                     BenchmarkCost(), seed=spec.seed)
    return run.rows


def _validation_curve(runs_dir: Path) -> tuple[list[int], list[tuple[float, float]]]:
    """Timesteps of the validations so far and, at each, the best (success rate, mean J) up to
    it by the training's rule (highest success rate, then lowest mean J)."""
    files = sorted(runs_dir.glob("*/evaluations.npz"))
    if not files:
        return [], []
    import numpy as np

    with np.load(files[-1]) as d:
        steps, costs, successes = d["timesteps"].tolist(), d["costs"], d["successes"]
    best: list[tuple[float, float]] = []
    score = (-math.inf, -math.inf)
    for c, s in zip(costs, successes, strict=True):
        score = max(score, (float(np.mean(s)), -float(np.mean(c))))
        best.append((score[0], -score[1]))
    return steps, best


def _train_reporting(args: Any, command: str, spec: TrialSpec, boundaries: list[int],
                     record: dict[str, Any], config: SweepConfig,
                     report: Callable[[dict[str, Any]], None]) -> Path:
    """One ordinary training run (in a thread) while this thread reports, at each of the
    ``boundaries`` [env steps], the best validation score so far to the scheduler, which may
    stop the trial there. Training in one piece keeps the learning-rate schedule as in a
    single run."""
    import threading

    from ..rl.training import train

    box: dict[str, Any] = {}

    def work() -> None:
        try:
            box["run_dir"] = train(args, command=command, root=config.workdir)
        except BaseException as exc:  # noqa: BLE001 - re-raised below, in the trial's thread
            box["error"] = exc

    thread = threading.Thread(target=work, name=f"train {spec.trial_id}", daemon=True)
    thread.start()
    runs_dir = Path(args.runs_dir)
    k = 0
    while True:
        alive = thread.is_alive()
        steps, best = _validation_curve(runs_dir)
        for step, (rate, mean_j) in zip(steps, best, strict=True):
            if k < len(boundaries) and step >= boundaries[k] and ("error" not in box):
                k += 1
                record.update({"status": "partial", "timesteps": step, "rung": k,
                               "validation_J": mean_j, "validation_success": rate})
                write_record(config.results_dir, record)
                report(_metrics(record, done=False))
        if not alive:
            break
        time.sleep(0.25)
    thread.join()
    if "error" in box:
        raise box["error"]
    return Path(box["run_dir"])


def _mean(values: list[float]) -> float:
    return float(sum(values) / len(values)) if values else math.nan


def run_trial(spec: TrialSpec, config: SweepConfig,
              report: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Train, evaluate and record one trial (module docstring); never raises for a failure
    of the trial itself, which is recorded with its error instead.

    Parameters
    ----------
    spec : TrialSpec
    config : SweepConfig
    report : callable, optional
        Called with the metrics after each rung of a search trial (Ray Tune's ``report``);
        the last call carries the final metrics.

    Returns
    -------
    dict
        The record, as written to ``trials/{trial_id}.json``.
    """
    from ..rl.training import TrainConfig, train

    started = time.time()
    root = config.workdir
    record: dict[str, Any] = {
        "trial_id": spec.trial_id, "status": "running", "variant": spec.variant,
        "algo": spec.algo, "seed": spec.seed, "env_id": spec.env_id, "params": spec.params,
        "tune_config": spec.tune_config, "trial_dir": recorded_path(spec.trial_dir, root),
        "agent_dir": recorded_path(spec.agent_dir, root), "host": socket.gethostname(),
        "pid": os.getpid(), "started": started}
    write_record(config.results_dir, record)
    try:
        trial_dir = Path(spec.trial_dir)
        hp_file = trial_dir / "hyperparams" / f"{spec.algo}.yml"
        write_text_atomic(hp_file, yaml.safe_dump({spec.env_id: spec.section}, sort_keys=False))
        runs_dir = trial_dir / "runs"
        total = int(spec.section["n_timesteps"])
        every = config.search.report_every if config.search is not None and spec.params else 0
        boundaries = rungs(total, every)[:-1] if report is not None else []
        t = config.train
        eval_freq = min(t.eval_freq, every) if every and t.eval_freq else (every or t.eval_freq)
        run_dir = _latest_checkpointed(runs_dir, spec.env_id, spec.algo, spec.seed)
        record["resumed_from"] = None if run_dir is None else recorded_path(run_dir, root)
        args = TrainConfig(algo=spec.algo, seed=spec.seed, n_timesteps=total, env_id=spec.env_id,
                           hyperparams=str(hp_file), runs_dir=str(runs_dir),
                           out_dir=str(trial_dir / "agents"), eval_freq=eval_freq,
                           n_validation=t.n_validation, checkpoint_freq=t.checkpoint_freq,
                           resume=str(run_dir) if run_dir is not None else "", progress=False,
                           tensorboard=t.tensorboard, threads=t.threads)
        command = f"mt-gym sweep {config.name}: trial {spec.trial_id}"
        if boundaries:
            assert report is not None
            run_dir = _train_reporting(args, command, spec, boundaries, record, config, report)
        else:
            run_dir = train(args, command=command, root=root)
        record.update({"run_dir": recorded_path(run_dir, root), **_validation(run_dir)})
        train_cfg = yaml.safe_load(run_files(run_dir)["config"].read_text(encoding="utf-8"))
        rows = evaluate(spec, config)
        ok = [r for r in rows if r["status"] == "ok"]
        record.update({
            "status": "ok", "timesteps": int(train_cfg.get("trained_timesteps", total)),
            "train_wall_time_s": train_cfg.get("wall_time_s"),
            "benchmark_success": _mean([r["success"] for r in ok]),
            "benchmark_J": _mean([r["J"] for r in ok]), "n_cases": len(rows), "rows": rows})
    except Exception as exc:  # noqa: BLE001 - a failed trial is recorded, never fatal to others
        record.update({"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                       "traceback": traceback.format_exc()})
    record["finished"] = time.time()
    record["wall_time_s"] = round(record["finished"] - started, 2)
    write_record(config.results_dir, record)
    if report is not None and record["status"] == "ok":
        report(_metrics(record, done=True))
    return record


def _metrics(record: dict[str, Any], done: bool) -> dict[str, Any]:
    keys = ("validation_J", "validation_success", "benchmark_J", "benchmark_success",
            "timesteps")
    out = {k: record[k] for k in keys if k in record}
    out.update({"sweep_trial_id": record["trial_id"], "status": record["status"],
                "done_trial": done})
    return out
