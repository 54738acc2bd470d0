"""Sweeps on Ray (``mt-gym sweep``): the sweep file's validation, one trial without Ray, a
2 algorithms x 2 seeds grid killed midway and resumed, and a search with a failing variant.

The Ray runs go through the command line in their own process session, with timeouts; every
process left in that session is ended by its id afterwards, so no Ray instance outlives a test.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from mt_gym.record_paths import current_flags

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "agents" / "sweeps" / "tiny.yaml"
ENV = "AgonistAntagonist-v0"
RAY_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_USAGE_STATS_PROMPT_ENABLED": "0",
           "RAY_AIR_NEW_OUTPUT": "0", "RAY_DISABLE_DOCKER_CPU_WARNING": "1",
           "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1"}

pytest.importorskip("stable_baselines3")


def tiny_data(**changes) -> dict:
    data = yaml.safe_load(TINY.read_text())
    data.update(changes)
    return data


def tiny_search(tmp_path, search: dict, **changes) -> Path:
    """A one-seed PPO search of :data:`TINY`'s tiny training, with ``search`` (its seed and
    space) and ``changes``, written to ``tmp_path/search.yaml``; ray and optuna required."""
    pytest.importorskip("ray")
    pytest.importorskip("optuna")
    data = tiny_data(name="search", algos=["ppo"], seeds=[1], n_timesteps=256,
                     overrides={"ppo": tiny_data()["overrides"]["ppo"]},
                     evaluation={"max_cases": 1, "analytic": False},
                     search={"num_samples": 2, "report_every": 128, **search}, **changes)
    config = tmp_path / "search.yaml"
    config.write_text(yaml.safe_dump(data))
    return config


# -- the sweep file ------------------------------------------------------------------------------

def test_importing_mt_gym_and_the_sweep_package_never_imports_ray():
    code = ("import sys, mt_gym, mt_gym.cli, mt_gym.sweep, mt_gym.sweep.config, "
            "mt_gym.sweep.trials, mt_gym.sweep.aggregate, mt_gym.sweep.runner, mt_gym.cli.sweep; "
            "print('ray' in sys.modules, 'optuna' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         timeout=120)
    assert out.stdout.split() == ["False", "False"]


def test_shipped_sweep_files_load_into_their_trials():
    from mt_gym.rl.hyperparams import parse_hyperparams
    from mt_gym.sweep.config import load_sweep
    from mt_gym.sweep.trials import grid_trials

    example = load_sweep(ROOT / "agents" / "sweeps" / "example.yaml")
    trials = grid_trials(example)
    assert len(trials) == 2 * 3 * 2 and len({t.trial_id for t in trials}) == 12
    assert example.n_timesteps == {"ppo": 1_200_000, "sac": 120_000}  # from the zoo files
    effort = next(t for t in trials if t.variant == "effort-0.05" and t.algo == "sac")
    hp = parse_hyperparams({ENV: effort.section}, ENV, "sac")
    assert hp.env_kwargs["reward_weights"] == {"error": 1.0, "velocity": 0.0, "effort": 0.05}
    tiny = load_sweep(TINY, results_dir="/tmp/x")
    assert tiny.results_dir == Path("/tmp/x")
    ppo = next(t for t in grid_trials(tiny) if t.algo == "ppo")
    assert ppo.section["policy_kwargs"]["net_arch"] == [16]  # dotted override
    assert ppo.section["policy_kwargs"]["activation_fn"] == "Tanh"  # the rest kept, parsed
    assert ppo.section["n_timesteps"] == 256
    from mt_gym.sweep.config import parse_sweep

    two = parse_sweep(tiny_data(n_timesteps={"ppo": 0, "sac": 200}, envs=[
        {"name": "a"}, {"name": "b", "overrides": {"ppo": {"n_timesteps": 512}}}]))
    budgets = {(t.variant, t.algo): t.section["n_timesteps"] for t in grid_trials(two)}
    assert budgets == {("a", "ppo"): 1_200_000, ("b", "ppo"): 512, ("a", "sac"): 200,
                       ("b", "sac"): 200}  # the zoo file's, a variant's override, the sweep's
    assert two.n_timesteps == {"ppo": 1_200_000, "sac": 200}
    search = load_sweep(ROOT / "agents" / "sweeps" / "search.yaml")
    assert search.search is not None and search.search.mode == "min"
    assert set(search.search.space["ppo"]) >= {"learning_rate", "policy_kwargs.net_arch"}


BAD_SEARCH = {"num_samples": 2, "space": {"ppo": {"learning_rate": {"loguniform": [1e-4, 1e-3]}},
                                          "sac": {"tau": {"uniform": [0.005, 0.02]}}}}


@pytest.mark.parametrize(
    ("changes", "field"),
    [({"algos": ["a2c"]}, r"algos\[0\]"),
     ({"algos": []}, "algos"),
     ({"seeds": [1, 1]}, "seeds"),
     ({"seeds": [-1]}, r"seeds\[0\]"),
     ({"budget": 10}, "budget"),
     ({"envs": [{"id": "Nope-v0"}]}, r"envs\[0\]\.id"),
     ({"envs": [{"name": "a b"}]}, r"envs\[0\]\.name"),
     ({"envs": [{"name": "x"}, {"name": "x"}]}, "envs"),
     ({"envs": [{"kwargs": {"gravity": 9.8}}]}, "env_kwargs"),
     ({"envs": [{"kwargs": {"reward_weights": {"effort": -1.0}}}]}, "RewardWeights.effort"),
     ({"overrides": {"ppo": {"n_envs": 0}}}, "n_envs"),
     ({"overrides": {"a2c": {}}}, "overrides.a2c"),
     ({"hyperparams": {"ppo": "/nonexistent/ppo.yml"}}, "hyperparams.ppo"),
     ({"n_timesteps": {"ppo": 1.5}}, "n_timesteps.ppo"),
     ({"train": {"threads": 0}}, "train.threads"),
     ({"train": {"tensorboard": "yes"}}, "train.tensorboard"),
     ({"evaluation": {"cases": 3}}, "evaluation"),
     ({"time_budget_s": -1}, "time_budget_s"),
     ({"search": {**BAD_SEARCH, "metric": "benchmark_J"}}, "search.metric"),
     ({"search": {**BAD_SEARCH, "space": {"ppo": BAD_SEARCH["space"]["ppo"]}}}, "search.space.sac"),
     ({"search": {**BAD_SEARCH, "space": {**BAD_SEARCH["space"],
                                          "ppo": {"learning_rate": {"normal": [0, 1]}}}}},
      r"search\.space\.ppo\.learning_rate"),
     ({"search": {**BAD_SEARCH, "space": {**BAD_SEARCH["space"],
                                          "ppo": {"learning_rate": {"loguniform": [0, 1]}}}}},
      "loguniform"),
     ({"search": {**BAD_SEARCH, "space": {**BAD_SEARCH["space"],
                                          "ppo": {"n_envs": {"choice": [0, 2]}}}}},
      r"search\.space\.ppo\.n_envs"),
     ({"search": {**BAD_SEARCH, "report_every": 10_000}}, "search.report_every")],
)
def test_invalid_sweep_fields_raise_naming_the_field(changes, field):
    from mt_gym.sweep.config import parse_sweep

    with pytest.raises(ValueError, match=field):
        parse_sweep(tiny_data(**changes))


def test_sweep_file_is_read_with_safe_load_only(tmp_path):
    from mt_gym.sweep.config import load_sweep

    evil = tmp_path / "evil.yaml"
    evil.write_text("algos: !!python/object/apply:os.system ['echo hacked']\nseeds: [1]\n")
    with pytest.raises(ValueError, match="evil.yaml: not valid YAML"):
        load_sweep(evil)


def test_search_space_samples_decode_to_zoo_values():
    pytest.importorskip("ray")
    from mt_gym.sweep.space import decode, tune_space

    space = {"learning_rate": {"loguniform": [1e-4, 1e-3]}, "n_epochs": {"randint": [2, 4]},
             "policy_kwargs.net_arch": {"choice": [[16], [8, 8]]},
             "gamma": {"uniform": [0.9, 0.99]}}
    domains = tune_space(space)
    assert set(domains) == {"learning_rate", "n_epochs", "policy_kwargs__net_arch", "gamma"}
    seen_arch, seen_epochs = set(), set()
    for _ in range(200):
        values = decode(space, {k: d.sample() for k, d in domains.items()})
        assert 1e-4 <= values["learning_rate"] <= 1e-3 and 0.9 <= values["gamma"] <= 0.99
        assert values["n_epochs"] in (2, 3, 4) and isinstance(values["n_epochs"], int)
        seen_arch.add(tuple(values["policy_kwargs.net_arch"]))
        seen_epochs.add(values["n_epochs"])
    assert seen_arch == {(16,), (8, 8)} and seen_epochs == {2, 3, 4}  # inclusive bounds


# -- one trial, without Ray ----------------------------------------------------------------------

def test_a_failing_trial_is_recorded_with_its_error_and_does_not_raise(tmp_path):
    from mt_gym.sweep.config import parse_sweep
    from mt_gym.sweep.trials import grid_trials, load_records, run_trial

    # PPO's constructor refuses a minibatch of one sample: valid YAML, invalid training
    config = parse_sweep(tiny_data(algos=["ppo"], seeds=[1],
                                   overrides={"ppo": {"batch_size": 1, "n_envs": 1}}),
                         results_dir=tmp_path)
    (spec,) = grid_trials(config)
    record = run_trial(spec, config)
    assert record["status"] == "failed" and "batch_size" in record["traceback"]
    assert load_records(tmp_path)[spec.trial_id]["error"] == record["error"]
    assert (tmp_path / "default" / "hyperparams" / "ppo.yml").is_file()


def test_a_search_trial_reports_each_rung_from_one_uninterrupted_training_run(tmp_path):
    import numpy as np

    from mt_gym.sweep.config import parse_sweep
    from mt_gym.sweep.trials import run_trial, rungs, search_trial

    config = parse_sweep(tiny_data(
        algos=["ppo"], seeds=[1], n_timesteps=384,
        search={"num_samples": 1, "report_every": 128,
                "space": {"ppo": {"learning_rate": {"loguniform": [1e-4, 1e-3]}}}}),
        results_dir=tmp_path)
    spec = search_trial(config, "default", "ppo", "t0", {"learning_rate": 5e-4})
    assert spec.section["learning_rate"] == 5e-4 and spec.seed == 1
    reports: list[dict] = []
    record = run_trial(spec, config, report=reports.append)
    assert record["status"] == "ok", record.get("traceback")
    assert [r["done_trial"] for r in reports] == [False, False, True]
    boundaries = rungs(384, 128)[:-1]
    assert all(r["timesteps"] >= b for r, b in zip(reports, boundaries, strict=False))
    (run,) = (tmp_path / "search" / "default__ppo" / "t0" / "runs").iterdir()
    train_cfg = yaml.safe_load((run / "config.yml").read_text())
    assert train_cfg["resumed_from_timesteps"] is None  # one run: the lr schedule is intact
    assert train_cfg["hyperparams"]["learning_rate"] == 5e-4
    with np.load(run / "evaluations.npz") as d:  # best so far, by the training's rule
        for rep in reports[:-1]:
            upto = d["timesteps"] <= rep["timesteps"]
            scores = [(s.mean(), -c.mean()) for s, c in zip(d["successes"][upto],
                                                              d["costs"][upto], strict=True)]
            assert rep["validation_J"] == pytest.approx(-max(scores)[1], rel=1e-12)
    assert reports[-1]["validation_J"] == record["validation_J"]
    assert "benchmark_J" in reports[-1]


def test_two_sweeps_started_in_the_same_nanosecond_get_two_tune_folders(tmp_path, monkeypatch):
    """Ray Tune's experiment folder is created exclusively (reproduction 3 for sweeps): the
    old name ``{name}_{int(time.time())}`` gave two sweeps of one second one folder."""
    from types import SimpleNamespace

    from mt_gym.sweep.runner import experiment_dir

    monkeypatch.setattr(time, "time_ns", lambda: 1_700_000_000_000_000_000)  # one instant
    config = SimpleNamespace(results_dir=tmp_path)
    first, second = experiment_dir(config, "grid"), experiment_dir(config, "grid")
    assert first != second and first.is_dir() and second.is_dir()
    assert first.parent == second.parent == tmp_path / "_tune"
    assert sorted(p.name for p in (tmp_path / "_tune").iterdir()) == [first.name, second.name]


def test_a_sweep_folder_with_trials_needs_resume(tmp_path):
    pytest.importorskip("ray")
    from mt_gym.sweep.config import parse_sweep
    from mt_gym.sweep.runner import run_sweep
    from mt_gym.sweep.trials import write_record

    config = parse_sweep(tiny_data(), results_dir=tmp_path)
    write_record(tmp_path, {"trial_id": "default__ppo__1", "status": "ok", "params": {}})
    with pytest.raises(ValueError, match="resume"):
        run_sweep(config)


# -- Ray runs, through the command line ----------------------------------------------------------

def _session_pids(sid: int) -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if os.getsid(int(entry.name)) == sid:
                    pids.append(int(entry.name))
            except (ProcessLookupError, PermissionError):
                continue
    return pids


def _end_session(proc: subprocess.Popen) -> None:
    """End the command and every process it left in its session (Ray's), by their ids."""
    for _ in range(50):
        pids = _session_pids(proc.pid)
        if not pids:
            break
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.1)
    proc.wait(timeout=30)


def _sweep(args: list[str], cwd: Path) -> subprocess.Popen:
    """Start ``mt-gym sweep`` in its own session, its output into a file (no pipe to fill)."""
    env = {**os.environ, **RAY_ENV}
    log = open(cwd / f"sweep-{time.monotonic_ns()}.log", "w+")  # noqa: SIM115 - closed in _finish
    proc = subprocess.Popen([sys.executable, "-m", "mt_gym.cli", "sweep", *args,
                             "--num-cpus", "2", "--no-dashboard"], cwd=cwd, env=env,
                            stdout=log, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    proc.log = log  # type: ignore[attr-defined]
    return proc


def _output(proc: subprocess.Popen) -> str:
    return Path(proc.log.name).read_text()  # type: ignore[attr-defined]


def _finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str]:
    """Wait for the command (at most ``timeout`` s), end what it left, return status, output."""
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        _end_session(proc)
        pytest.fail(f"sweep did not finish in {timeout} s:\n{_output(proc)}")
    _end_session(proc)
    proc.log.close()  # type: ignore[attr-defined]
    return proc.returncode, _output(proc)


def _statuses(results: Path) -> dict[str, str]:
    out = {}
    for path in (results / "trials").glob("*.json"):
        record = json.loads(path.read_text())  # complete: records are written atomically
        out[record["trial_id"]] = record["status"]
    return out


def test_grid_of_2_algos_x_2_seeds_killed_midway_resumes_without_rerunning(tmp_path):
    pytest.importorskip("ray")
    results = tmp_path / "sweep"
    proc = _sweep([str(TINY), "--out-dir", str(results), "--max-concurrent", "1"], tmp_path)
    deadline = time.monotonic() + 150
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if any(s == "ok" for s in _statuses(results).values()):
                break
            time.sleep(0.1)
        assert proc.poll() is None, "the sweep ended before it could be killed:\n" + \
            _output(proc)
        os.killpg(proc.pid, signal.SIGKILL)  # the command and Ray with it
    finally:
        _end_session(proc)
    before = {k: json.loads((results / "trials" / f"{k}.json").read_text())
              for k, s in _statuses(results).items() if s == "ok"}
    assert 1 <= len(before) < 4
    assert not (results / "sweep.md").exists()  # killed before the tables
    runs_before = sorted(p.name for p in (results / "default" / "runs").iterdir())
    # the records name paths from the sweep command's working directory, tmp_path
    models = {k: (tmp_path / r["run_dir"] / "final_model.zip").stat().st_mtime_ns
              for k, r in before.items()}
    checkpointed = {}  # interrupted trainings with a checkpoint: resume must continue them
    for run in sorted((results / "default" / "runs").iterdir()):
        _, algo, seed, _ = run.name.split("__")
        if (run / "checkpoint" / "progress.json").is_file() and \
                f"default__{algo}__{seed}" not in before:
            checkpointed[f"default__{algo}__{seed}"] = str(run.relative_to(tmp_path))

    rc, out = _finish(_sweep([str(TINY), "--out-dir", str(results), "--resume",
                              "--max-concurrent", "2"], tmp_path), timeout=240)
    assert rc == 0, out
    assert f"{len(before)} already finished, {4 - len(before)} to run" in out, out
    statuses = _statuses(results)
    assert statuses == {f"default__{a}__{s}": "ok" for a in ("ppo", "sac") for s in (1, 2)}, out
    for k, record in before.items():  # finished trials were not run again
        assert json.loads((results / "trials" / f"{k}.json").read_text()) == record
        assert (tmp_path / record["run_dir"] / "final_model.zip").stat().st_mtime_ns == models[k]
        assert f"started {k}" not in out
    for k, run in checkpointed.items():
        assert json.loads((results / "trials" / f"{k}.json").read_text())["resumed_from"] == run
    runs_after = sorted(p.name for p in (results / "default" / "runs").iterdir())
    assert set(runs_before) <= set(runs_after)
    assert len(list((results / "_tune").glob("grid__*"))) == 2  # each sweep its own Tune folder
    for algo in ("ppo", "sac"):
        for seed in (1, 2):  # one finished training run per trial, in the single-run layout
            finished = [p for p in (results / "default" / "runs").glob(f"{ENV}__{algo}__{seed}__*")
                        if (p / "final_model.zip").is_file()]
            assert len(finished) == 1
            assert (results / "default" / "agents" / algo / f"{ENV}_{seed}" / f"{ENV}.zip").is_file()

    # the aggregated benchmark table: mean ± std over the two seeds of each algorithm
    summary = json.loads((results / "default" / "benchmark" / "summary.json").read_text())
    fams = summary["families"]
    assert fams["ppo"]["n_seeds"] == 2 and fams["sac"]["n_seeds"] == 2
    assert {"pd-1ms", "lqr"} <= set(fams)
    records = [json.loads((results / "trials" / f"default__ppo__{s}.json").read_text())
               for s in (1, 2)]
    mean_j = sum(r["benchmark_J"] for r in records) / 2
    assert fams["ppo"]["J_mean"] == pytest.approx(mean_j, rel=1e-12)
    table = (results / "default" / "benchmark" / "benchmark.md").read_text()
    assert "| PPO | 2 |" in table and "| SAC | 2 |" in table
    sweep_md = (results / "sweep.md").read_text()
    assert "| default | ppo | 2/2 |" in sweep_md and "| default | sac | 2/2 |" in sweep_md


def test_search_with_a_failing_variant_reports_it_and_writes_the_best_zoo_file(tmp_path):
    from mt_gym.rl.hyperparams import load_hyperparams

    config = tiny_search(
        tmp_path, {"grace_period": 1, "seed": 3,
                   "space": {"ppo": {"learning_rate": {"loguniform": [1e-4, 1e-3]},
                                     "policy_kwargs.net_arch": {"choice": [[16], [8]]}}}},
        envs=[{"name": "broken", "overrides": {"ppo": {"batch_size": 1, "n_envs": 1}}},
              {"name": "default"}])
    results = tmp_path / "out"
    rc, out = _finish(_sweep([str(config), "--out-dir", str(results)], tmp_path), timeout=240)
    assert rc == 1, out  # a trial failed; the others ran
    records = [json.loads(p.read_text()) for p in (results / "trials").glob("*.json")]
    broken = [r for r in records if r["variant"] == "broken"]
    good = [r for r in records if r["variant"] == "default"]
    assert len(broken) == 2 and all(r["status"] == "failed" for r in broken), out
    assert all("batch_size" in r["traceback"] for r in broken)
    assert out.count("FAILED broken__ppo__") == 2, out
    assert len(good) == 2 and all(r["status"] in ("ok", "stopped") for r in good), out
    for r in good:  # the sampled values are what the trial trained with
        hp = load_hyperparams(tmp_path / r["trial_dir"] / "hyperparams" / "ppo.yml", ENV, "ppo")
        assert hp.algo_kwargs["learning_rate"] == pytest.approx(r["params"]["learning_rate"])
        assert 1e-4 <= r["params"]["learning_rate"] <= 1e-3
        assert hp.policy_kwargs["net_arch"] == r["params"]["policy_kwargs.net_arch"]
    full = [r for r in good if r["status"] == "ok"]
    assert full, out
    lowest = min(r["validation_J"] for r in full)
    best_file = results / "best" / "default" / "ppo.yml"
    hp = load_hyperparams(best_file, ENV, "ppo")  # a zoo file the training reads as is
    assert any(hp.algo_kwargs["learning_rate"] == pytest.approx(r["params"]["learning_rate"])
               for r in full if r["validation_J"] == lowest)
    assert "Failed trials" in (results / "sweep.md").read_text()
    assert "best validation_J" in out


@pytest.mark.slow
def test_the_same_sweep_runs_on_a_ray_cluster_started_with_ray_start(tmp_path):
    """``ray start --head`` in its own session, then ``mt-gym sweep --address``."""
    pytest.importorskip("ray")
    ray_bin = Path(sys.executable).with_name("ray")
    port = 6390 + os.getpid() % 500
    env = {**os.environ, **RAY_ENV}
    head = subprocess.Popen([str(ray_bin), "start", "--head", "--block", f"--port={port}",
                             "--num-cpus=2", "--include-dashboard=false",
                             "--disable-usage-stats"], cwd=tmp_path, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while subprocess.run([str(ray_bin), "status", f"--address=127.0.0.1:{port}"],
                             env=env, capture_output=True, timeout=60).returncode != 0:
            assert head.poll() is None and time.monotonic() < deadline, "ray start failed"
            time.sleep(1)
        results = tmp_path / "sweep"
        rc, out = _finish(_sweep([str(TINY), "--out-dir", str(results), "--address",
                                  f"127.0.0.1:{port}"], tmp_path), timeout=300)
        assert rc == 0, out
        assert "joined 127.0.0.1" in out, out
        assert set(_statuses(results).values()) == {"ok"} and len(_statuses(results)) == 4
    finally:
        _end_session(head)


@pytest.mark.committed
def test_the_sweep_results_the_site_shows_are_the_committed_output_of_the_sweep():
    """The site's sweep page (docs/results/sweep.md) includes the ``sweep.md`` of every sweep
    committed under ``results/sweep/``, and those tables are what ``mt-gym sweep`` computed from
    its trial records in ``results/sweep/tiny/``."""
    import numpy as np

    results = ROOT / "results" / "sweep" / "tiny"
    page = (ROOT / "docs" / "results" / "sweep.md").read_text()
    for path in sorted(results.parent.glob("*/sweep.json")):  # one included table per sweep
        assert f"<!-- include: ../../{path.parent.relative_to(ROOT)}/sweep.md -->" in page
        meta = json.loads(path.read_text())["meta"]
        text = (path.parent / "sweep.md").read_text()
        assert f"command: {current_flags(meta['command'])}, " in text
        assert f"wall_time_s: {meta['wall_time_s']}" in text
    summary = json.loads((results / "sweep.json").read_text())
    assert summary["n_trials"] == 4
    table = (results / "sweep.md").read_text()
    records = [json.loads(p.read_text()) for p in (results / "trials").glob("*.json")]
    for algo in ("ppo", "sac"):
        j = [r["benchmark_J"] for r in records if r["algo"] == algo and r["status"] == "ok"]
        assert len(j) == 2
        assert f"| default | {algo} | 2/2 | " in table
        assert f"{np.mean(j):.4g} ± {np.std(j):.2g}" in table


@pytest.mark.slow
def test_a_resumed_search_keeps_its_finished_samples_and_runs_only_the_rest(tmp_path):
    config = tiny_search(
        tmp_path, {"seed": 1, "space": {"ppo": {"learning_rate": {"loguniform": [1e-4, 1e-3]}}}})
    results = tmp_path / "out"
    rc, out = _finish(_sweep([str(config), "--out-dir", str(results)], tmp_path), 240)
    assert rc == 0, out
    first = {k: json.loads((results / "trials" / f"{k}.json").read_text())
             for k in _statuses(results)}
    assert len(first) == 2
    data = yaml.safe_load(config.read_text())
    data["search"]["num_samples"] = 3
    config.write_text(yaml.safe_dump(data))
    rc, out = _finish(_sweep([str(config), "--out-dir", str(results), "--resume"],
                             tmp_path), 240)
    assert rc == 0 and "3 samples, 2 already finished, 1 to run" in out, out
    after = _statuses(results)
    assert len(after) == 3 and set(first) < set(after)
    for k, record in first.items():
        assert json.loads((results / "trials" / f"{k}.json").read_text()) == record
