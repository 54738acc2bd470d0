"""Records name no machine's folders: the committed ones, and what the writers write now
(the rule of :mod:`mt_gym.record_paths`)."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from mt_gym.record_paths import OUTSIDE, recorded_command, recorded_path

ROOT = Path(__file__).resolve().parents[1]

#: A POSIX absolute path under one of the usual top folders of a machine, a home-relative
#: path, or a Windows drive path: what a record written on one machine would carry.
MACHINE_PATH = re.compile(
    r"(?<![\w.~/-])/(?:tmp|home|root|work|var|Users|private|opt|mnt|srv|scratch|data|usr|"
    r"media|Volumes)/"
    r"|(?<![\w/.-])~/"
    r"|(?<![\w])[A-Za-z]:(?:\\\\?|/)[\w.$-]")


def machine_paths(text: str) -> list[str]:
    """The lines of ``text`` that hold a machine path (:data:`MACHINE_PATH`)."""
    return [line.strip() for line in text.splitlines() if MACHINE_PATH.search(line)]


@pytest.mark.parametrize("text", [
    "runs_dir: /tmp/learn/runs", "--save-dir /work/main/agents", '"agents_dir": "/tmp/poolA"',
    "log_folder: /home/me/agents", "at /root/x", "/Users/me/agents", "/var/folders/x",
    "C:\\Users\\me\\agents", '"C:\\\\runs"', "D:/runs", "--runs-dir=/mnt/data/runs",
    "--runs-dir ~/runs"])
def test_machine_path_detector_finds_absolute_paths(text):
    assert machine_paths(text) == [text]


@pytest.mark.parametrize("text", [
    "runs_dir: runs", "run_dir: '{outside}/AgonistAntagonist-v0__ppo__1__7'",
    "hyperparams_file: agents/hyperparams/ppo.yml", "see https://example.org/tmp/x",
    "| J / J* | 1.2 |", "m/s", "results/sweep/tiny/default", "x: 1e-3"])
def test_machine_path_detector_passes_relative_text(text):
    assert machine_paths(text) == []


def _tracked_text_files() -> list[Path]:
    names = subprocess.run(["git", "ls-files", "-z", "--", "agents", "results"], cwd=ROOT,
                           capture_output=True, check=True).stdout.decode().split("\0")
    out = []
    for name in filter(None, names):
        data = (ROOT / name).read_bytes()
        if b"\0" in data[:8192]:
            continue  # a binary file (zip, npz, pkl, png)
        try:
            data.decode("utf-8")
        except UnicodeDecodeError:
            continue
        out.append(ROOT / name)
    return out


def test_committed_records_name_no_absolute_path():
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    files = _tracked_text_files()
    assert len(files) > 50  # the agents' records and the results are there
    found = {str(p.relative_to(ROOT)): lines for p in files
             if (lines := machine_paths(p.read_text(encoding="utf-8")))}
    assert not found, found


# -- the rule ------------------------------------------------------------------------------------

def test_recorded_path_names_paths_from_the_working_directory(tmp_path, monkeypatch):
    from mt_gym.rl.zoo import shipped_agents_dir

    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert recorded_path(work / "runs" / "a__ppo__1__7") == "runs/a__ppo__1__7"
    assert recorded_path(work) == "."
    assert recorded_path("./runs/") == "runs"  # given relative: kept, normalised
    assert recorded_path("latest") == "latest" and recorded_path("shipped") == "shipped"
    assert recorded_path("") == ""
    assert recorded_path(tmp_path / "learn" / "runs") == f"{OUTSIDE}/runs"
    assert recorded_path("../learn/runs") == f"{OUTSIDE}/runs"
    assert recorded_path("/") == OUTSIDE
    shipped = shipped_agents_dir() / "hyperparams" / "ppo.yml"
    assert recorded_path(shipped) == "agents/hyperparams/ppo.yml"  # as in the repository
    assert recorded_path(tmp_path / "x", root=tmp_path) == "x"  # another root
    if hasattr(os, "symlink"):  # a link to the working directory is the working directory
        (tmp_path / "link").symlink_to(work)
        assert recorded_path(tmp_path / "link" / "runs") == "runs"


def test_recorded_command_rewrites_only_absolute_words(tmp_path):
    command = (f"mt-gym train --runs-dir {tmp_path}/runs  --save-dir={tmp_path}/agents "
               "--hyperparams agents/hyperparams/ppo.yml --resume latest --agents-dir ''\n")
    assert recorded_command(command, root=tmp_path) == (
        "mt-gym train --runs-dir runs  --save-dir=agents "
        "--hyperparams agents/hyperparams/ppo.yml --resume latest --agents-dir ''\n")
    assert recorded_command(f"x {tmp_path.parent}/other", root=tmp_path) == f"x {OUTSIDE}/other"
    assert recorded_command("mt-gym sweep a.yaml --results-dir r", root=tmp_path) == \
        "mt-gym sweep a.yaml --results-dir r"


# -- the writers ---------------------------------------------------------------------------------

def _strings(tree):
    if isinstance(tree, dict):
        for v in tree.values():
            yield from _strings(v)
    elif isinstance(tree, (list, tuple)):
        for v in tree:
            yield from _strings(v)
    elif isinstance(tree, str):
        yield tree


def _assert_relative(tree, where):
    absolute = [s for s in _strings(tree) if os.path.isabs(s) or machine_paths(s)]
    assert not absolute, (where, absolute)


def test_a_training_run_records_relative_paths_and_resumes_from_them(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from mt_gym.rl.loading import load_agent
    from mt_gym.rl.training import TrainConfig, train
    from mt_gym.rl.zoo import agent_files, run_files
    from mt_gym.rl.zoo_format import load_zoo_yaml
    from tests.test_training import ENV, tiny_file

    work = tmp_path / "work"
    hp = tiny_file(work / "hp", "ppo")
    monkeypatch.chdir(work)
    runs, agents = tmp_path / "elsewhere" / "runs", work / "agents"  # runs outside, agents in
    args = TrainConfig(algo="ppo", seed=4, hyperparams=str(hp), runs_dir=str(runs),
                       out_dir=str(agents), eval_freq=128, checkpoint_freq=128,
                       n_validation=1, progress=False, tensorboard=False)
    command = f"mt-gym train --hyperparams {hp} --runs-dir {runs} --out-dir {agents}"
    run = train(args, command=command)
    config = yaml.safe_load(run_files(run)["config"].read_text())
    files = agent_files(agents / "ppo" / f"{ENV}_4", ENV)
    record = yaml.safe_load(files["record"].read_text())
    for rec in (config, record):
        assert rec["hyperparams_file"] == "hp/ppo.yml" and rec["args"]["hyperparams"] == "hp/ppo.yml"
        assert rec["args"]["runs_dir"] == f"{OUTSIDE}/runs"
        assert rec["args"]["out_dir"] == "agents"
        assert rec["run_dir"] == f"{OUTSIDE}/{run.name}"
        assert rec["command"] == f"mt-gym train --hyperparams hp/ppo.yml --runs-dir {OUTSIDE}/runs " \
                                 "--out-dir agents"
        _assert_relative(rec, "record")
    zoo_args = load_zoo_yaml(files["args"])
    assert zoo_args["conf_file"] == "hp/ppo.yml" and zoo_args["log_folder"] == "agents"
    _assert_relative(zoo_args, "args.yml")
    assert files["command"].read_text() == record["command"] + "\n"
    assert load_agent(files["model"].parent, ENV).name == "ppo-4"
    # the record's paths are not what a resume reads: the command line's folder is
    again = TrainConfig(**{**vars(args), "n_timesteps": 384, "resume": "latest", "overwrite": True})
    assert train(again, command=command) == run
    resumed = yaml.safe_load(run_files(run)["config"].read_text())
    assert resumed["resumed_from_timesteps"] == config["trained_timesteps"]
    assert resumed["args"]["resume"] == "latest"
    _assert_relative(resumed, "resumed record")
    _assert_relative(yaml.safe_load(files["record"].read_text()), "re-exported record")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_relativising_an_agent_folder_changes_only_its_path_fields(tmp_path):
    """A shipped agent's records with its paths made absolute again come back, relativised,
    byte for byte as committed; the model and its statistics are not touched."""
    from mt_gym.outputs import write_text_atomic
    from mt_gym.rl.zoo import relativise_agent_folder
    from mt_gym.rl.zoo_format import dump_zoo_yaml, load_zoo_yaml

    env = "AgonistAntagonist-v0"
    shipped = ROOT / "agents" / "ppo" / f"{env}_1"
    folder = tmp_path / "ppo" / f"{env}_1"
    shutil.copytree(shipped, folder)
    stats = folder / env
    root = tmp_path / "repo"
    record = yaml.safe_load((stats / "mt_gym.yml").read_text())
    for key in ("runs_dir", "save_dir"):
        record["args"][key] = f"{root}/{record['args'][key]}"
    record["run_dir"] = f"{root}/{record['run_dir']}"
    command = record["command"].replace("--runs-dir runs", f"--runs-dir {root}/runs") \
        .replace("--save-dir agents", f"--save-dir {root}/agents")
    assert command != record["command"]
    record["command"] = command
    write_text_atomic(stats / "mt_gym.yml", yaml.safe_dump(record, sort_keys=False))
    zoo_args = load_zoo_yaml(stats / "args.yml")
    dump_zoo_yaml({**zoo_args, "log_folder": f"{root}/{zoo_args['log_folder']}"},
                  stats / "args.yml")
    write_text_atomic(stats / "command.txt", command + "\n")
    binaries = {p.name: _sha256(p) for p in folder.rglob("*") if p.suffix in (".zip", ".pkl",
                                                                             ".npz")}
    changed = relativise_agent_folder(folder, env, root)
    assert sorted(p.name for p in changed) == ["args.yml", "command.txt", "mt_gym.yml"]
    for path in sorted(shipped.rglob("*")):
        if path.is_file():
            assert (folder / path.relative_to(shipped)).read_bytes() == path.read_bytes(), path
    assert binaries == {p.name: _sha256(p) for p in folder.rglob("*")
                        if p.suffix in (".zip", ".pkl", ".npz")}
    assert relativise_agent_folder(folder, env, root) == []  # idempotent


def test_shipped_agent_records_follow_the_rule_already():
    """Relativising the committed agents changes nothing: they are what the writer writes."""
    from mt_gym.rl.zoo import find_agent_dirs, relativise_agent_folder

    for env in ("AgonistAntagonist-v0", "AgonistAntagonistRandomized-v0"):
        folders = find_agent_dirs(ROOT / "agents", ("ppo", "sac"), env)
        assert folders
        for folder in folders:
            assert relativise_agent_folder(folder, env, ROOT) == [], folder


def test_a_sweep_trial_records_paths_from_the_sweep_command_not_its_worker(tmp_path,
                                                                           monkeypatch):
    """The trial runs in a process whose working directory is another (Ray's worker); its
    records still name paths from the sweep command's, and the aggregation finds the trial's
    folders from the results folder's layout, wherever that folder has moved."""
    pytest.importorskip("stable_baselines3")
    from mt_gym.rl.zoo import agent_files
    from mt_gym.sweep.aggregate import aggregate
    from mt_gym.sweep.config import parse_sweep
    from mt_gym.sweep.trials import run_trial, search_trial
    from tests.test_sweep import ENV, tiny_data

    data = tiny_data(algos=["ppo"], seeds=[1], n_timesteps=256,
                     evaluation={"max_cases": 1, "analytic": False},
                     search={"num_samples": 1,
                             "space": {"ppo": {"learning_rate": {"loguniform": [1e-4, 1e-3]}}}})
    monkeypatch.chdir(tmp_path)
    config = parse_sweep(data, results_dir="out")
    assert config.results_dir == tmp_path / "out" and config.workdir == tmp_path
    worker = tmp_path / "worker"
    worker.mkdir()
    monkeypatch.chdir(worker)
    spec = search_trial(config, "default", "ppo", "t0", {"learning_rate": 5e-4})
    record = run_trial(spec, config)
    assert record["status"] == "ok", record.get("traceback")
    trial = "out/search/default__ppo/t0"
    assert record["trial_dir"] == trial
    assert record["agent_dir"] == f"{trial}/agents/ppo/{ENV}_1"
    assert record["run_dir"].startswith(f"{trial}/runs/{ENV}__ppo__1__")
    assert (tmp_path / record["run_dir"] / "final_model.zip").is_file()
    _assert_relative(record, "trial record")
    train_record = yaml.safe_load(agent_files(tmp_path / record["agent_dir"], ENV)["record"]
                                  .read_text())
    assert train_record["args"]["runs_dir"] == f"{trial}/runs"
    _assert_relative(train_record, "the trial's training record")

    moved = tmp_path / "moved"
    shutil.move(tmp_path / "out", moved)
    monkeypatch.chdir(tmp_path)
    summary = aggregate(parse_sweep(data, results_dir=moved))
    assert (moved / "best" / "default" / "ppo.yml").is_file()
    assert summary["best"] == {"default/ppo": "moved/best/default/ppo.yml"}
    assert summary["results_dir"] == "moved"
    _assert_relative(summary, "sweep.json")


def test_the_certify_summary_names_its_agents_folder_relatively(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    pytest.importorskip("gymnasium")
    import json

    from mt_gym.benchmark.certify import CertifyConfig, run_certify

    monkeypatch.chdir(tmp_path)
    (tmp_path / "pool").mkdir()
    config = CertifyConfig(out_dir=str(tmp_path / "out"), agents_dir=str(tmp_path / "pool"),
                           controllers=("lqr",), n_directions=10, progress=False,
                           benchmark_dir=str(ROOT / "results/benchmark"),
                           robustness_dir=str(ROOT / "results/robustness"))
    summary = run_certify(config, agents={})
    assert summary["agents_dir"] == "pool"
    saved = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert saved["agents_dir"] == "pool"
    _assert_relative(saved, "certify summary.json")
