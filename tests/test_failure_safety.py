"""Failure safety: commands fail loudly, lose nothing, and never reuse a damaged result.

The tests are named by what they guard, and ``baselines/reliability.py`` counts them by name
for the README's Reliability section:

* ``test_data_loss_*``: a command must not modify or lose files it was not asked to;
* ``test_silent_*``: a damaged cache entry or a mismatched resume must never give a result;
* ``test_bad_file_*``: a bad hyperparameter or sweep file fails before any work, naming the
  file and the field;
* ``test_cli_error_*``: a bad input is one line on stderr naming the problem, exit status 2;
  each parametrised case is one input tried;
* ``test_fault_*``: ``kill -9`` in the middle of a command, then the command again.

Every training here is tiny (PPO, 1-2 envs, a few hundred steps, an 8-unit network).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import mt_gym  # noqa: F401
from mt_gym.cli import main

ROOT = Path(__file__).resolve().parents[1]
ENV = "AgonistAntagonist-v0"
#: The issue's tiny.yml.
TINY = {"n_envs": 1, "n_timesteps": 256, "policy": "MlpPolicy", "n_steps": 64, "batch_size": 64,
        "n_epochs": 1, "normalize": {"norm_obs": True, "norm_reward": True},
        "policy_kwargs": {"net_arch": [8]}}
SUBPROCESS_ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def tiny_file(folder: Path, **changes) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "tiny.yml"
    path.write_text(yaml.safe_dump({ENV: {**TINY, **changes}}))
    return path


def train_args(tmp: Path, hp: Path, *extra: str) -> list[str]:
    return ["train", "--hyperparams", str(hp), "--runs-dir", str(tmp / "runs"),
            "--out-dir", str(tmp / "agents"), "--eval-freq", "128", "--checkpoint-freq", "128",
            "--n-validation", "1", "--no-progress", "--no-tensorboard", *extra]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` -> its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def cli(args: list[str], cwd: Path | None = None, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mt_gym.cli", *args], cwd=cwd or ROOT,
                          env=SUBPROCESS_ENV, capture_output=True, text=True, timeout=300, **kwargs)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """One finished tiny PPO run with its exported agent: (folder, run folder, hyperparams)."""
    pytest.importorskip("stable_baselines3")
    tmp = tmp_path_factory.mktemp("finished")
    hp = tiny_file(tmp)
    assert main(train_args(tmp, hp)) == 0
    (run,) = (tmp / "runs").iterdir()
    return tmp, run, hp


# -- data loss (reproductions 1-4) ----------------------------------------------------------------

def test_data_loss_train_by_default_never_writes_into_agents_and_never_overwrites(
        tmp_path, monkeypatch, finished_run):
    from mt_gym.rl.training import TrainConfig

    defaults = TrainConfig()
    assert Path(defaults.out_dir).parts[0] == "mt_gym-results"
    assert Path(defaults.runs_dir).parts[0] == "mt_gym-results"
    # an existing agent folder is refused before any training, and left as it was
    tmp, _, hp = finished_run
    before = snapshot(tmp / "agents")
    runs_before = sorted((tmp / "runs").iterdir())
    with pytest.raises(ValueError, match="exists; pass --overwrite"):
        from mt_gym.rl.training import train

        train(TrainConfig(hyperparams=str(hp), runs_dir=str(tmp / "runs"),
                          out_dir=str(tmp / "agents"), progress=False))
    assert snapshot(tmp / "agents") == before
    assert sorted((tmp / "runs").iterdir()) == runs_before  # no run folder started


def test_data_loss_benchmark_and_robustness_leave_readme_and_results_alone(tmp_path,
                                                                              monkeypatch):
    readme = tmp_path / "README.md"
    readme.write_text("<!-- benchmark:start -->\n60 cases\n<!-- benchmark:end -->\n"
                      "<!-- robustness:start -->\nold\n<!-- robustness:end -->\n")
    committed = tmp_path / "results" / "benchmark" / "benchmark.csv"
    committed.parent.mkdir(parents=True)
    committed.write_text("580 lines\n")
    before = snapshot(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["benchmark", "--max-cases", "1", "--agents-dir", "", "--no-optimal",
                 "--save-trajectories", "none", "--no-progress"]) == 0
    assert main(["robustness", "--max-cases", "1", "--agents-dir", "", "--controllers", "lqr",
                 "--conditions", "nominal", "--no-progress"]) == 0
    after = snapshot(tmp_path)
    assert {k: v for k, v in after.items() if not k.startswith("mt_gym-results")} == before
    assert (tmp_path / "mt_gym-results" / "benchmark" / "benchmark.csv").is_file()
    assert (tmp_path / "mt_gym-results" / "robustness" / "robustness.csv").is_file()


def test_data_loss_run_folders_are_unique_and_exports_complete_or_absent(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from mt_gym.outputs import make_unique_dir, replace_folder

    with ThreadPoolExecutor(8) as pool:  # many starts in the same second, and nanosecond
        folders = list(pool.map(lambda _: make_unique_dir(tmp_path, "run"), range(64)))
    assert len(set(folders)) == 64 and all(f.is_dir() for f in folders)

    target = tmp_path / "agent"
    replace_folder(target, lambda d: (d / "model.zip").write_text("step 512"))

    def crash(folder: Path) -> None:
        (folder / "model.zip").write_text("step 1536")
        raise KeyboardInterrupt  # interrupted between the model and its statistics

    with pytest.raises(KeyboardInterrupt):
        replace_folder(target, crash, overwrite=True)
    assert snapshot(target) == {"model.zip": b"step 512"}
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    with pytest.raises(FileExistsError, match="--overwrite"):
        replace_folder(target, lambda d: None)


def test_data_loss_resuming_a_finished_run_says_so_and_changes_nothing(finished_run, capsys):
    tmp, run, hp = finished_run
    before, agent = snapshot(run), snapshot(tmp / "agents")
    assert yaml.safe_load((run / "config.yml").read_text())["trained_timesteps"] == 256
    capsys.readouterr()
    assert main(train_args(tmp, hp, "--resume", str(run))) == 0
    assert "already trained its 256 steps: nothing to do" in capsys.readouterr().err
    assert snapshot(run) == before and snapshot(tmp / "agents") == agent


def test_data_loss_a_sweep_trial_whose_training_finished_resumes_without_training(tmp_path):
    """Killed after its training finished but before its record said so: the trial is run
    again (as ``--resume`` does), continues the finished run without training, and is ok."""
    pytest.importorskip("stable_baselines3")
    from mt_gym.sweep.config import parse_sweep
    from mt_gym.sweep.trials import grid_trials, run_trial

    data = yaml.safe_load((ROOT / "agents" / "sweeps" / "tiny.yaml").read_text())
    data.update(algos=["ppo"], seeds=[1], n_timesteps={"ppo": 128})
    data["evaluation"]["analytic"] = False
    config = parse_sweep(data, results_dir=tmp_path)
    (spec,) = grid_trials(config)
    first = run_trial(spec, config)
    assert first["status"] == "ok", first.get("traceback")
    (run,) = (Path(spec.trial_dir) / "runs").iterdir()  # the record names it relatively
    before = snapshot(run)
    again = run_trial(spec, config)  # the record is rewritten; the run is not
    assert again["status"] == "ok", again.get("traceback")
    assert again["run_dir"] == first["run_dir"] == again["resumed_from"]
    assert snapshot(run) == before
    assert again["benchmark_J"] == first["benchmark_J"]


def test_silent_a_checkpoint_cut_by_a_kill_is_not_resumed_from(finished_run, tmp_path,
                                                                 capsys):
    """A checkpoint file that is not the one its ``progress.json`` recorded (a file of
    another step, or cut): resume refuses it, naming the file, and changes nothing."""
    tmp, run, hp = finished_run
    copy = tmp_path / run.name
    shutil.copytree(run, copy)
    progress = json.loads((copy / "checkpoint" / "progress.json").read_text())
    state = copy / "checkpoint" / progress["files"]["state"]
    state.write_bytes(state.read_bytes()[:-10])  # another step's state would do the same
    before = snapshot(copy)
    assert main(train_args(tmp_path, hp, "--resume", str(copy), "--n-timesteps", "512")) == 2
    assert f"{state.name} is missing or is not the one recorded" in capsys.readouterr().err
    assert snapshot(copy) == before


#: The training record an export writes into the agent folder (rl.zoo.write_zoo_files).
RECORD = {"algo": "ppo", "env_id": ENV, "seed": 1, "hyperparams": {"policy": "MlpPolicy"}}


def test_data_loss_export_has_no_stale_file_beside_the_model(tmp_path):
    """An agent exported over one trained with normalisation has no statistics left over."""
    from mt_gym.rl.callbacks import best_digests
    from mt_gym.rl.training import _export
    from mt_gym.rl.zoo import agent_files, run_files

    run = run_files(tmp_path / "run")
    run["config"].parent.mkdir()
    run["best_model"].write_text("model of step 1536")
    run["best"].write_text(json.dumps({"timesteps": 1536, "sha256": best_digests(run)}))
    run["config"].write_text("algo: ppo\n")
    dest = tmp_path / "agent"
    stale = agent_files(dest, ENV)["vecnormalize"]
    stale.parent.mkdir(parents=True)
    stale.write_text("statistics of step 512")
    _export(run["config"].parent, dest, ENV, RECORD, overwrite=True)
    assert not stale.exists()
    assert agent_files(dest, ENV)["model"].read_text() == "model of step 1536"


def test_data_loss_a_best_pair_cut_by_a_kill_is_not_exported_together(tmp_path, capsys):
    """Killed after the new best model, before its statistics: the export takes the final
    model and its own statistics, never a model of one step with statistics of another."""
    from mt_gym.rl.callbacks import best_digests
    from mt_gym.rl.training import _export
    from mt_gym.rl.zoo import agent_files, run_files

    run = run_files(tmp_path / "run")
    run["config"].parent.mkdir()
    run["best_model"].write_text("model of step 512")
    run["best_vecnormalize"].write_text("statistics of step 512")
    run["best"].write_text(json.dumps({"timesteps": 512, "sha256": best_digests(run)}))
    run["best_model"].write_text("model of step 1024")  # ... and the kill
    run["final_model"].write_text("model of step 1536")
    run["final_vecnormalize"].write_text("statistics of step 1536")
    run["config"].write_text("algo: ppo\n")
    files = agent_files(_export(run["config"].parent, tmp_path / "agent", ENV, RECORD), ENV)
    assert files["model"].read_text() == "model of step 1536"
    assert files["vecnormalize"].read_text() == "statistics of step 1536"
    assert "not from one step" in capsys.readouterr().err


# -- silent wrong results (reproductions 5-7) -----------------------------------------------------

class CountingProblem:
    """An optimal-control problem whose solve is a closed form, counting its calls (the cache
    under test is the same whatever computes the entries)."""

    def __init__(self) -> None:
        self.solved: list[float] = []

    def cache_identity(self) -> dict[str, str]:
        return {"problem": "counting"}

    def solve(self, x0):
        from mt_gym.optimal.result import OptimalResult

        self.solved.append(float(x0[0]))
        u = np.full((3, 2), 0.5) * x0[0]
        return OptimalResult(initial_state=np.asarray(x0), excitations=u,
                             states=np.tile(x0, (4, 1)), control_dt=0.01, cost=float(x0[0]),
                             success=True, status="Solve_Succeeded", iterations=1,
                             solve_time=0.0, objective=float(x0[0]), max_defect=0.0)


def _damage_npz(path: Path) -> None:
    """Same metadata (so the same key and checksum), other excitations."""
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    arrays["excitations"] = arrays["excitations"] + 0.1
    with open(path, "wb") as f:
        np.savez(f, **arrays)


@pytest.mark.parametrize("damage", ["truncate", "edit", "empty"])
def test_silent_a_damaged_optimal_cache_entry_is_reported_recomputed_and_alone(tmp_path,
                                                                                 damage):
    from mt_gym.optimal import solve_batch

    states = [np.array([s, 0, 0, 0, 0, 0.0]) for s in (0.01, 0.02, 0.03)]
    problem = CountingProblem()
    first = solve_batch(states, problem, cache_dir=tmp_path, progress=False)
    files = sorted(tmp_path.glob("*.npz"))
    assert len(problem.solved) == 3 and len(files) == 3
    victim = next(f for f in files if f.read_bytes() and
                  np.load(f)["initial_state"][0] == 0.02)
    others = {f: f.read_bytes() for f in files if f != victim}
    if damage == "truncate":
        victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    elif damage == "edit":
        _damage_npz(victim)
    else:
        victim.write_bytes(b"")
    with pytest.warns(UserWarning, match=f"{victim.name} is damaged"):
        again = solve_batch(states, problem, cache_dir=tmp_path, progress=False)
    assert problem.solved == [0.01, 0.02, 0.03, 0.02]  # only the bad entry was solved again
    assert [r.cost for r in again] == [r.cost for r in first]
    assert np.array_equal(again[1].excitations, first[1].excitations)
    assert {f: f.read_bytes() for f in others} == others
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # replaced: the third run reads every entry cleanly
        solve_batch(states, problem, cache_dir=tmp_path, progress=False)
    assert len(problem.solved) == 4


@pytest.mark.parametrize("damage", ["cut_rows", "edit_J", "truncate", "old_format"])
def test_silent_a_damaged_robustness_cache_entry_is_reported_recomputed_and_alone(
        tmp_path, monkeypatch, damage):
    from mt_gym.benchmark.robustness import report as rr
    from mt_gym.benchmark.robustness import run as rb
    from mt_gym.benchmark.robustness.config import RobustnessConfig

    monkeypatch.setattr(rr, "_plot", lambda path, summary: None)  # not under test
    base = dict(agents_dir="", controllers=("lqr",), conditions=("nominal", "noise"),
                max_cases=2, progress=False, out_dir=str(tmp_path))
    rb.run_robustness(RobustnessConfig(**base))
    csv = (tmp_path / "robustness.csv").read_text()
    victim, other = tmp_path / "cache" / "lqr__nominal.json", tmp_path / "cache" / "lqr__noise.json"
    other_bytes = other.read_bytes()
    entry = json.loads(victim.read_text())
    if damage == "cut_rows":  # the reproduction: 2 rows cut to 1
        entry["rows"] = entry["rows"][:1]
        victim.write_text(json.dumps(entry))
    elif damage == "edit_J":
        entry["rows"][0]["J"] *= 2
        victim.write_text(json.dumps(entry))
    elif damage == "truncate":
        victim.write_text(victim.read_text()[:100])
    else:  # an entry written before checksums
        del entry["format"], entry["checksum"]
        victim.write_text(json.dumps(entry))
    with pytest.warns(UserWarning, match="lqr__nominal.json"):
        summary = rb.run_robustness(RobustnessConfig(**base, resume=True))
    assert summary["n_reused"] == 1  # the sound entry only
    assert (tmp_path / "robustness.csv").read_text() == csv
    assert other.read_bytes() == other_bytes
    replaced = json.loads(victim.read_text())
    assert rb._entry_problem(replaced, replaced["key"]) == ""  # sound again


@pytest.mark.parametrize(
    ("flags", "field"),
    [(["--algo", "sac"], "algo: the run has 'ppo'"),
     (["--seed", "7"], "seed: the run has 1"),
     ({"normalize": False}, "normalisation"),
     ({"n_epochs": 3}, "hyperparameter n_epochs"),
     (["--n-validation", "2"], "n_validation")])
def test_silent_a_resume_with_other_settings_is_refused_naming_the_difference(
        finished_run, tmp_path, capsys, flags, field):
    tmp, run, hp = finished_run
    if isinstance(flags, dict):
        hp, flags = tiny_file(tmp_path, **flags), []
    before = snapshot(run)
    assert main(train_args(tmp, hp, "--resume", str(run), "--n-timesteps", "512", *flags)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot be continued" in err and field in err, err
    assert snapshot(run) == before


@pytest.mark.parametrize(
    ("change", "field"),
    [({"normalize": {"clip_obs": -1}}, "normalize.clip_obs must be a finite number > 0"),
     ({"normalize": {"clip_reward": 0}}, "normalize.clip_reward"),
     ({"n_epochs": -2}, "n_epochs must be an integer >= 1"),
     ({"n_epoch": 2}, "unknown keys ['n_epoch']"),
     ({"batch_size": 0}, "batch_size"), ({"gamma": 1.5}, "gamma"),
     ({"learning_rate": -1e-3}, "learning_rate"), ({"n_steps": 1}, "n_steps x n_envs"),
     ({"gae_lambda": "high"}, "gae_lambda"), ({"clip_range": 0}, "clip_range"),
     ({"policy_kwargs": {"net_arch": [0]}}, "net_arch"),
     ({"policy_kwargs": {"net_arch": [8], "bogus": 1}}, "policy_kwargs.unknown keys"),
     ({"policy": "CnnPolicy"}, "policy must be 'MlpPolicy'"),
     ({"env_kwargs": {"control_dt": True}}, "env_kwargs"),
     ({"env_kwargs": {"control_dt": 10.0}}, "env_kwargs"),
     ({"env_wrapper": [{"mt_gym.rl.wrappers.PrecisionReward": {"bandd": 1}}]}, "PrecisionReward"),
     ({"tensorboard_log": "/tmp"}, "unknown keys ['tensorboard_log']")])
def test_bad_file_a_bad_hyperparameter_file_fails_naming_file_and_field(tmp_path, change, field):
    from mt_gym.rl.hyperparams import load_hyperparams

    path = tiny_file(tmp_path, **change)
    with pytest.raises(ValueError) as info:
        load_hyperparams(path, ENV, "ppo")
    assert str(path) in str(info.value) and field in str(info.value), info.value


_KEYS = ["n_epochs", "batch_size", "n_steps", "gamma", "gae_lambda", "clip_range", "ent_coef",
         "vf_coef", "max_grad_norm", "learning_rate", "target_kl", "n_envs",
         "normalize.clip_obs", "normalize.clip_reward", "normalize.gamma",
         "policy_kwargs.net_arch", "policy_kwargs.log_std_init", "env_kwargs.control_dt",
         "env_kwargs.horizon", "bogus"]
_VALUES = st.one_of(st.integers(-3, 300), st.floats(-2, 400), st.sampled_from(
    [math.nan, math.inf, -math.inf, True, False, None, "", "lin_1e-3", "1e-3", "auto"]),
    st.lists(st.integers(-2, 20), max_size=3))


@settings(max_examples=60, deadline=None)
@given(changes=st.dictionaries(st.sampled_from(_KEYS), _VALUES, min_size=1, max_size=3))
def test_bad_file_any_hyperparameter_values_fail_naming_a_field_or_build_the_algorithm(changes):
    """Property over hyperparameter sections: each is refused with an error naming one of the
    fields changed, or PPO is built from it (no error left for inside the training)."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from mt_gym.rl.env_factory import make_training_vec_env
    from mt_gym.rl.hyperparams import parse_hyperparams
    from mt_gym.rl.training import _constructor_kwargs

    section = json.loads(json.dumps(TINY))
    for key, value in changes.items():
        head, _, tail = key.partition(".")
        if tail:
            section.setdefault(head, {})[tail] = value
        else:
            section[head] = value
    try:
        hp = parse_hyperparams({ENV: section}, ENV, "ppo")
    except ValueError as exc:
        named = {k.rpartition(".")[2] for k in changes} | {k.partition(".")[0] for k in changes}
        assert any(name in str(exc) for name in named), (changes, str(exc))
        return
    venv = make_training_vec_env(hp, 0)
    try:
        PPO(hp.policy, venv, seed=0, device="cpu", **_constructor_kwargs(hp))
    finally:
        venv.close()


@pytest.mark.parametrize(("override", "field"),
                         [({"n_epochs": -2}, "n_epochs"), ({"bogus_key": 1}, "bogus_key"),
                          ({"normalize": {"clip_obs": -1}}, "clip_obs")])
def test_bad_file_a_bad_sweep_file_fails_before_ray_naming_file_and_field(tmp_path, override,
                                                                          field):
    from mt_gym.sweep.config import load_sweep

    data = yaml.safe_load((ROOT / "agents" / "sweeps" / "tiny.yaml").read_text())
    data["overrides"]["ppo"].update(override)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError) as info:
        load_sweep(path)
    assert str(path) in str(info.value) and field in str(info.value), info.value


# -- CLI errors (reproduction 10; and 7's commands that scored nothing) ---------------------------

#: Bad inputs to the commands: (argv, a word the error line must contain). A value that a
#: command's config refuses is an argparse usage error (usage line, then the error line);
#: any other error is the error line alone.
CLI_BAD_INPUTS = [
    (["benchmark", "--agents-dir", "/nonexistent"], "/nonexistent"),
    (["benchmark", "--algos", "a2c"], "a2c"),
    (["robustness", "--controllers", "bogus"], "bogus"),
    (["robustness", "--agents-dir", "", "--controllers", "ppo-9"], "ppo-9"),
    (["robustness", "--agents-dir", "/nonexistent"], "/nonexistent"),
    (["robustness", "--algos", "a2c"], "a2c"),
    (["train", "--hyperparams", "/nonexistent.yml"], "/nonexistent.yml"),
    (["train", "--resume", "/nonexistent-run"], "/nonexistent-run"),
    (["sweep", "/nonexistent.yaml"], "/nonexistent.yaml"),
    (["benchmark", "--agents-dir", "{empty}"], "no ppo/sac agent"),
    (["train", "--hyperparams", "{bad_yaml}"], "not valid YAML"),
    (["train", "--hyperparams", "{clip}"], "clip_obs"),
    (["sweep", "{bad_sweep}"], "n_epochs"),
]


@pytest.mark.parametrize(("argv", "word"), CLI_BAD_INPUTS)
def test_cli_error_is_one_line_naming_the_problem_with_status_2(tmp_path, capsys, argv, word):
    (tmp_path / "empty").mkdir()
    (tmp_path / "bad.yml").write_text(f"{ENV}: [unclosed\n")
    sweep = yaml.safe_load((ROOT / "agents" / "sweeps" / "tiny.yaml").read_text())
    sweep["overrides"]["ppo"]["n_epochs"] = -2
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(sweep))
    names = {"empty": tmp_path / "empty", "bad_yaml": tmp_path / "bad.yml",
             "clip": tiny_file(tmp_path, normalize={"clip_obs": -1}),
             "bad_sweep": tmp_path / "sweep.yaml"}
    argv = [a.format(**names) for a in argv]
    try:
        status = main(argv)
    except SystemExit as exc:  # a flag the config refuses: argparse's usage, then the line
        status = exc.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert status == 2 and lines[-1].startswith(f"mt-gym {argv[0]}: error: "), err
    assert len(lines) == 1 or lines[0].startswith("usage: "), err
    assert word in lines[-1] and "Traceback" not in err


@pytest.mark.parametrize(("blocked", "argv", "fix"),
                         [("yaml", ["train", "--n-timesteps", "1"], 'pip install "mt_gym[rl]"'),
                          ("matplotlib", ["benchmark", "--agents-dir", "", "--max-cases", "1",
                                          "--no-optimal", "--no-progress", "--out-dir", "{tmp}"],
                           'pip install "mt_gym[analysis]"')])
def test_cli_error_missing_extra_names_the_pip_install(tmp_path, blocked, argv, fix):
    argv = [a.format(tmp=tmp_path) for a in argv]
    code = (f"import sys; sys.modules[{blocked!r}] = None\nfrom mt_gym.cli import main\n"
            f"sys.exit(main({argv!r}))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=SUBPROCESS_ENV,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and fix in proc.stderr, proc.stderr


def test_cli_error_debug_shows_the_traceback():
    proc = cli(["--debug", "benchmark", "--agents-dir", "/nonexistent"])
    assert proc.returncode == 1 and "Traceback" in proc.stderr and "/nonexistent" in proc.stderr
    proc = cli(["benchmark", "--agents-dir", "/nonexistent"])
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


# -- faults: kill -9, then again -------------------------------------------------------------------

def _kill_when(proc: subprocess.Popen, ready, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None and not ready():
        time.sleep(0.01)
    assert proc.poll() is None, "the command ended before it could be killed:\n" + \
        proc.communicate()[1]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def _popen(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mt_gym.cli", *args], cwd=cwd,
                            env=SUBPROCESS_ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


#: A tiny SAC file: updates from step 100 on, a buffer larger than the budget.
TINY_SAC = {"n_envs": 1, "n_timesteps": 2048, "policy": "MlpPolicy", "buffer_size": 4096,
            "learning_starts": 100, "batch_size": 32, "train_freq": 1, "gradient_steps": 1,
            "normalize": {"norm_obs": True, "norm_reward": True},
            "policy_kwargs": {"net_arch": [8]}}


def _zip_tensors(path: Path) -> dict[str, object]:
    """Every tensor of an SB3 zip (policy, optimizers, SAC's entropy coefficient), read
    without unpickling."""
    from stable_baselines3.common.save_util import load_from_zip_file

    _, params, variables = load_from_zip_file(path, device="cpu", load_data=False)
    return {**{f"{k}/{n}": v for k, sd in params.items() for n, v in _flat_state(sd)},
            **{f"var/{k}": v for k, v in (variables or {}).items()}}


def _flat_state(state, prefix=""):
    """``(name, tensor or number)`` of a (nested) state dict, an optimizer's included."""
    if isinstance(state, dict):
        for key, value in state.items():
            yield from _flat_state(value, f"{prefix}.{key}")
    elif isinstance(state, (list, tuple)):
        for i, value in enumerate(state):
            yield from _flat_state(value, f"{prefix}.{i}")
    else:
        yield prefix, state


def _assert_same_run(a: Path, b: Path) -> None:
    """The two runs' final and best models (every parameter and optimizer tensor), their
    statistics, validation curves and best records, and their exported agents, are equal."""
    import torch

    def same(x, y) -> bool:
        return torch.equal(x, y) if isinstance(x, torch.Tensor) else x == y

    (ra,), (rb,) = (list((f / "runs").iterdir()) for f in (a, b))
    zips = ["final_model.zip", "best_model.zip", f"../../agents/{{algo}}/{ENV}_1/{ENV}.zip"]
    algo = yaml.safe_load((ra / "config.yml").read_text())["algo"]
    for name in zips:
        ta, tb = (_zip_tensors(r / name.format(algo=algo)) for r in (ra, rb))
        assert ta.keys() == tb.keys() and len(ta) > 10
        differ = [k for k in ta if not same(ta[k], tb[k])]
        assert not differ, f"{name}: {differ[:5]}"
    agent = Path("..", "..", "agents", algo, f"{ENV}_1")
    for name in ("final_vecnormalize.npz", "best_vecnormalize.npz", "evaluations.npz",
                 agent / ENV / "vecnormalize.npz", agent / "evaluations.npz"):
        with np.load(ra / name) as fa, np.load(rb / name) as fb:
            assert fa.files == fb.files
            for key in fa.files:
                np.testing.assert_array_equal(fa[key], fb[key], err_msg=f"{name}: {key}")
    best = [json.loads((r / "best.json").read_text()) for r in (ra, rb)]
    assert best[0]["sha256"]["best_vecnormalize"] == best[1]["sha256"]["best_vecnormalize"]
    # (the zips' bytes differ: SB3 stores the start time of learn() in them)
    assert [{k: v for k, v in b.items() if k != "sha256"} for b in best] == \
        [{k: v for k, v in best[0].items() if k != "sha256"}] * 2
    records = [yaml.safe_load((r / agent / ENV / "mt_gym.yml").read_text()) for r in (ra, rb)]
    for record in records:  # what differs between any two runs: times, paths, the zip's digest
        for key in ("wall_time_s", "steps_per_s", "command", "run_dir", "args",
                    "resumed_from_timesteps", "versions"):
            record.pop(key)
        record["best"]["sha256"].pop("best_model")
    assert records[0] == records[1], [k for k in records[0] if records[0][k] != records[1][k]]


@pytest.mark.parametrize(("algo", "budget"), [
    ("ppo", 512), ("sac", 512),
    pytest.param("ppo", 2048, marks=pytest.mark.slow), pytest.param("sac", 2048, marks=pytest.mark.slow)])
def test_fault_training_killed_then_resumed_equals_an_uninterrupted_run(tmp_path, algo, budget,
                                                                      monkeypatch):
    """``kill -9`` after the first checkpoint, then ``--resume latest``: the final and best
    weights, optimizer states, statistics, validation curve and exported agent equal those
    of the same command run uninterrupted, to the bit."""
    pytest.importorskip("stable_baselines3")
    hp = tiny_file(tmp_path, n_timesteps=budget)
    if algo == "sac":
        hp.write_text(yaml.safe_dump({ENV: {**TINY_SAC, "n_timesteps": budget}}))
    args = ["--algo", algo, "--eval-freq", str(budget // 4)]
    proc = _popen(train_args(tmp_path / "killed", hp, *args), tmp_path)
    progress = lambda: list((tmp_path / "killed" / "runs").glob("*/checkpoint/progress.json"))  # noqa: E731
    _kill_when(proc, lambda: bool(progress()))
    (run,) = (tmp_path / "killed" / "runs").iterdir()
    ck = json.loads((run / "checkpoint" / "progress.json").read_text())  # complete after kill
    assert 0 < ck["num_timesteps"] < budget
    assert not (tmp_path / "killed" / "agents").exists()  # no half-exported agent
    done = cli(train_args(tmp_path / "killed", hp, *args, "--resume", "latest"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert [p.name for p in (tmp_path / "killed" / "runs").iterdir()] == [run.name]
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["trained_timesteps"] == budget
    assert config["resumed_from_timesteps"] >= ck["num_timesteps"]
    with np.load(run / "evaluations.npz") as ev:
        steps = ev["timesteps"].tolist()
    # no validation lost or repeated: one every budget / 4 steps, the last of them inside the
    # last rollout (before its update), then the final policy's, after the last update
    assert steps == [budget // 4, budget // 2, 3 * budget // 4, budget, budget]
    # the same, uninterrupted, from the same working directory (records name paths from it)
    monkeypatch.chdir(tmp_path)
    assert main(train_args(tmp_path / "fresh", hp, *args)) == 0
    _assert_same_run(tmp_path / "fresh", tmp_path / "killed")


def test_fault_robustness_killed_then_resumed_equals_an_uninterrupted_run(tmp_path):
    args = ["robustness", "--agents-dir", "", "--controllers", "lqr", "pd-1ms",
            "--conditions", "nominal", "noise", "--max-cases", "2", "--no-progress"]
    out = tmp_path / "killed"
    proc = _popen([*args, "--out-dir", str(out)], tmp_path)
    _kill_when(proc, lambda: len(list((out / "cache").glob("*.json"))) >= 1)
    assert not (out / "robustness.csv").exists()
    resumed = cli([*args, "--out-dir", str(out), "--resume"], cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads(resumed.stdout.strip().splitlines()[-1])["n_reused"] >= 1
    fresh = cli([*args, "--out-dir", str(tmp_path / "fresh")], cwd=tmp_path)
    assert fresh.returncode == 0, fresh.stderr
    assert (out / "robustness.csv").read_text() == \
        (tmp_path / "fresh" / "robustness.csv").read_text()


def test_fault_benchmark_killed_then_run_again_equals_an_uninterrupted_run(tmp_path):
    args = ["benchmark", "--agents-dir", "", "--no-optimal", "--max-cases", "2",
            "--save-trajectories", "none", "--no-progress"]
    out = tmp_path / "killed"
    proc = _popen([*args, "--out-dir", str(out)], tmp_path)
    _kill_when(proc, lambda: (out / ".lock").exists())  # killed while writing its outputs
    killed = {p.name: p.read_text() for p in out.glob("benchmark.*")}
    again = cli([*args, "--out-dir", str(out), "--overwrite"], cwd=tmp_path)
    fresh = cli([*args, "--out-dir", str(tmp_path / "fresh")], cwd=tmp_path)
    assert again.returncode == fresh.returncode == 0, again.stderr + fresh.stderr
    expected = {p.name: p.read_text() for p in (tmp_path / "fresh").glob("benchmark.*")}
    assert all(killed[name] == expected[name] for name in killed)  # complete or absent
    assert {p.name: p.read_text() for p in out.glob("benchmark.*")} == expected


def test_fault_two_concurrent_trainings_into_one_folder_both_complete(tmp_path):
    pytest.importorskip("stable_baselines3")
    hp = tiny_file(tmp_path)
    procs = [_popen(train_args(tmp_path / "shared", hp, "--seed", "1", "--out-dir",
                               str(tmp_path / "shared" / f"agents{i}")), tmp_path)
             for i in range(2)]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    runs = sorted((tmp_path / "shared" / "runs").iterdir())
    assert len(runs) == 2  # same env, algo, seed and second: two folders
    for run in runs:
        assert yaml.safe_load((run / "config.yml").read_text())["trained_timesteps"] == 256
        assert (run / "final_model.zip").is_file()
    for i in range(2):
        assert (tmp_path / "shared" / f"agents{i}" / "ppo" / f"{ENV}_1" / f"{ENV}.zip").is_file()


def test_fault_two_concurrent_benchmarks_into_one_folder_leave_one_complete_set(tmp_path):
    args = ["benchmark", "--agents-dir", "", "--no-optimal", "--max-cases", "1",
            "--no-progress", "--out-dir", str(tmp_path / "out")]
    procs = [_popen(args, tmp_path) for _ in range(2)]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    fresh = cli([*args[:-1], str(tmp_path / "fresh")], cwd=tmp_path)
    assert fresh.returncode == 0, fresh.stderr
    for name in ("benchmark.csv", "benchmark.md"):
        assert (tmp_path / "out" / name).read_text() == (tmp_path / "fresh" / name).read_text()
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.endswith(".tmp")]
    shutil.rmtree(tmp_path / "out")


# -- the README's figures -------------------------------------------------------------------------

@pytest.mark.committed
def test_readme_reliability_block_is_the_committed_output_of_the_count():
    """The README's Reliability figures are those ``baselines/reliability.py --out-dir
    results/reliability --update-readme README.md`` counted, and its record lists every test
    case of this file by name (a case added since would be missing from it)."""
    import importlib.util
    import inspect

    spec = importlib.util.spec_from_file_location("baselines_reliability",
                                                  ROOT / "baselines" / "reliability.py")
    script = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("baselines_reliability", script)  # dataclasses look it up
    spec.loader.exec_module(script)
    record = json.loads((ROOT / "results" / "reliability" / "reliability.json").read_text())
    assert script.figures(record["cases"]) == record["figures"]
    assert record["figures"]["silent_wrong_results"] == record["figures"]["data_loss_cases"] == 0
    readme = (ROOT / "README.md").read_text()
    block = readme.split("<!-- reliability:start -->\n")[1].split("\n<!-- reliability:end -->")[0]
    assert block == script.markdown(record["figures"])
    recorded = {c["name"].split("[")[0] for c in record["cases"]}
    here = {name for name, _ in inspect.getmembers(sys.modules[__name__], inspect.isfunction)
            if name.startswith("test_")
            and name != "test_readme_reliability_block_is_the_committed_output_of_the_count"}
    assert here <= recorded, here - recorded
