"""rl-baselines3-zoo and plain stable-baselines3 on mt_gym's own files: the zoo trains on the
shipped hyperparameter files and plays the shipped agents; SB3's ``load`` + ``evaluate_policy``
score them as ``mt-gym benchmark`` does; mt_gym's loader unpickles nothing."""

from __future__ import annotations

import csv
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("rl_zoo3")

ROOT = Path(__file__).resolve().parents[1]
AGENTS = ROOT / "agents"
ENV = "AgonistAntagonist-v0"
RAND = "AgonistAntagonistRandomized-v0"
SHIPPED = sorted((f, env) for algo in ("ppo", "sac") for env in (ENV, RAND)
                 for f in (AGENTS / algo).glob(f"{env}_*"))


def zoo(module: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``python -m rl_zoo3.{module} --gym-packages mt_gym ARGS`` with this checkout importable."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-m", f"rl_zoo3.{module}", "--gym-packages", "mt_gym",
                          *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-4000:]
    return out


# -- the layout ----------------------------------------------------------------------------------

def test_every_shipped_agent_is_in_the_zoo_layout_and_conversion_is_idempotent():
    from mt_gym.rl.zoo import agent_files, convert_agent_folder, read_record, zoo_hyperparams
    from mt_gym.rl.zoo_format import ZOO_TRAIN_ARGS, load_zoo_yaml

    assert {f.parent.name for f, _ in SHIPPED} == {"ppo", "sac"}
    assert {env for _, env in SHIPPED} == {ENV, RAND}
    for folder, env_id in SHIPPED:
        files = agent_files(folder, env_id)
        for key in ("model", "config", "args", "command", "record", "vecnormalize",
                    "vecnormalize_npz"):
            assert files[key].is_file(), (folder, key)
        record = read_record(folder, env_id)
        assert load_zoo_yaml(files["config"]) == zoo_hyperparams(record["hyperparams"])
        args = load_zoo_yaml(files["args"])
        assert set(args) == set(ZOO_TRAIN_ARGS)
        assert (args["algo"], args["env"], args["seed"]) == (record["algo"], env_id,
                                                             record["seed"])
        assert args["seed"] == int(folder.name.rsplit("_", 1)[1])
        assert convert_agent_folder(folder, env_id) is False  # nothing left to do


def test_old_layout_folder_converts_to_the_zoo_layout(tmp_path):
    """A folder as mt-gym train exported it before (the record in config.yml, no .npz)."""
    import yaml

    from mt_gym.rl.loading import load_agent
    from mt_gym.rl.zoo import agent_files, convert_agent_folder

    folder = tmp_path / "ppo" / f"{ENV}_1"
    shutil.copytree(AGENTS / "ppo" / f"{ENV}_1", folder)
    files = agent_files(folder, ENV)
    record = files["record"].read_text()
    files["config"].write_text(record)
    for key in ("record", "args", "command", "vecnormalize_npz"):
        files[key].unlink()
    assert convert_agent_folder(folder, ENV) is True
    assert yaml.safe_load(files["record"].read_text()) == yaml.safe_load(record)
    for key in ("config", "args"):
        assert files[key].read_bytes() == agent_files(AGENTS / "ppo" / f"{ENV}_1", ENV)[key] \
            .read_bytes()
    shipped = load_agent(AGENTS / "ppo" / f"{ENV}_1")
    converted = load_agent(folder)
    np.testing.assert_array_equal(converted.obs_mean, shipped.obs_mean)
    np.testing.assert_array_equal(converted.obs_var, shipped.obs_var)


def test_conversion_makes_the_older_implicit_rescaling_explicit():
    """Older mt-gym train put RescaleAction to [-1, 1]² under the env_wrapper list; a policy
    with no action wrapper of its own gets SymmetricExcitation, the same map."""
    import copy

    from mt_gym.rl.zoo import explicit_action_wrapper, read_record, zoo_hyperparams

    record = read_record(AGENTS / "ppo" / f"{ENV}_1", ENV)
    assert record["action_wrapper"] == "gymnasium.wrappers.RescaleAction to [-1, 1]"
    assert explicit_action_wrapper(record) == record  # SignedExcitation: already explicit
    two_d = copy.deepcopy(record)
    two_d["hyperparams"]["env_wrapper"] = two_d["hyperparams"]["env_wrapper"][:1]
    fixed = explicit_action_wrapper(two_d)
    assert fixed["hyperparams"]["env_wrapper"] == ["mt_gym.rl.wrappers.SymmetricExcitation",
                                                   *two_d["hyperparams"]["env_wrapper"]]
    assert zoo_hyperparams(fixed["hyperparams"])["env_wrapper"][0] == \
        "mt_gym.rl.wrappers.SymmetricExcitation"


# -- rl-baselines3-zoo ---------------------------------------------------------------------------

@pytest.mark.parametrize(("algo", "params"), [
    ("ppo", ["n_envs:1", "n_steps:128", "batch_size:64", "n_epochs:1"]),
    ("sac", ["learning_starts:64", "buffer_size:1000"]),
])
def test_zoo_trains_on_the_shipped_hyperparameter_file(tmp_path, algo, params):
    """``rl_zoo3.train -conf agents/hyperparams/{algo}.yml`` (a tiny budget) writes the layout
    mt_gym writes, with the keys of :data:`ZOO_TRAIN_ARGS`; mt_gym reads the same file."""
    from mt_gym.rl.hyperparams import load_hyperparams
    from mt_gym.rl.zoo import agent_files
    from mt_gym.rl.zoo_format import ZOO_TRAIN_ARGS, load_zoo_yaml

    conf = AGENTS / "hyperparams" / f"{algo}.yml"
    zoo("train", "--algo", algo, "--env", ENV, "-conf", str(conf), "-n", "128", "-f", "logs",
        "--eval-freq", "-1", "--seed", "4", "-params", *params, cwd=tmp_path)
    files = agent_files(tmp_path / "logs" / algo / f"{ENV}_1", ENV)
    for key in ("model", "config", "args", "command", "vecnormalize"):
        assert files[key].is_file(), key
    assert set(load_zoo_yaml(files["args"])) == set(ZOO_TRAIN_ARGS)
    config = load_zoo_yaml(files["config"])
    ours = load_hyperparams(conf, ENV, algo)
    assert config["env_wrapper"] == ours.raw["env_wrapper"]
    assert config["policy_kwargs"] == ours.raw["policy_kwargs"]
    # mt_gym loads what the zoo trained: its only statistics are the pickle, so it needs the
    # opt-in until converted; the converter adds mt_gym's files and keeps the zoo's
    from mt_gym.rl.loading import load_agent
    from mt_gym.rl.safe_load import UnsafeAgentError
    from mt_gym.rl.zoo import convert_agent_folder

    folder = files["model"].parent
    with pytest.raises(UnsafeAgentError, match="trust-pickles"):
        load_agent(folder)
    trusted = load_agent(folder, trust_pickles=True)
    before = {k: files[k].read_bytes() for k in ("config", "args", "command")}
    assert convert_agent_folder(folder, ENV) is True
    assert {k: files[k].read_bytes() for k in before} == before
    agent = load_agent(folder)
    assert agent.name == f"{algo}-4"
    np.testing.assert_array_equal(agent.obs_mean, trusted.obs_mean)
    obs = np.full(6, 0.1, np.float32)
    np.testing.assert_array_equal(agent.predict(obs)[0], trusted.predict(obs)[0])


@pytest.mark.parametrize(("algo", "env_id", "exp_id"),
                         [("ppo", ENV, "1"), ("sac", RAND, "2"),
                          ("ppo", RAND, "41")])  # a delay range, LastExcitation, near_gate
def test_zoo_enjoy_plays_the_shipped_agents(tmp_path, algo, env_id, exp_id):
    out = zoo("enjoy", "--algo", algo, "--env", env_id, "-f", str(AGENTS), "--exp-id", exp_id,
              "--no-render", "-n", "300", "--deterministic", cwd=tmp_path)
    assert "Episode Length 300" in out.stdout  # a full episode, not terminated


# -- plain stable-baselines3 ---------------------------------------------------------------------

def benchmark_rows(name: str, n: int) -> list[dict[str, str]]:
    with open(ROOT / "results" / "benchmark" / "benchmark.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["controller"] == name]
    return rows[:n]


@pytest.mark.committed
@pytest.mark.parametrize(("algo", "cls"), [("ppo", "PPO"), ("sac", "SAC")])
def test_sb3_load_and_evaluate_policy_score_as_the_benchmark(algo, cls):
    """The README's three lines, with the benchmark's cases and reward ``-l_k``: the episode
    returns are ``-J`` of ``mt-gym benchmark`` (results/benchmark/benchmark.csv)."""
    import stable_baselines3
    from stable_baselines3.common.evaluation import evaluate_policy

    from mt_gym.rl.loading import agent_env

    folder = AGENTS / algo / f"{ENV}_1"
    rows = benchmark_rows(f"{algo}-1", 3)
    cases = [[float(r[f"{k}_0"]) for k in ("x1", "x2", "F1", "F2", "a1", "a2")] for r in rows]
    model = getattr(stable_baselines3, cls).load(folder / f"{ENV}.zip", device="cpu")
    env = agent_env(folder, cases=cases)
    returns, lengths = evaluate_policy(model, env, n_eval_episodes=len(cases),
                                       return_episode_rewards=True, warn=False)
    np.testing.assert_allclose(-np.asarray(returns), [float(r["J"]) for r in rows], rtol=2e-5)
    assert lengths == [300] * len(cases)


def test_agent_env_scores_an_agent_that_observes_its_last_excitations():
    """Scoring keeps the policy's own wrappers: the robust tracking agent observes 10 entries
    (state, reference, last excitations) and plain SB3 plays its episodes to the end."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy

    from mt_gym.rl.loading import agent_env

    folder = AGENTS / "ppo" / f"{RAND}_41"
    model = PPO.load(folder / f"{RAND}.zip", device="cpu")
    env = agent_env(folder, cases=[[0.05, 0, 0, 0, 0, 0]])
    assert env.observation_space.shape == (10,)
    returns, lengths = evaluate_policy(model, env, n_eval_episodes=2,
                                       return_episode_rewards=True, warn=False)
    assert lengths == [300, 300] and all(-r > 0 for r in returns)


def test_agent_env_without_cases_is_the_training_env():
    from mt_gym.rl.loading import agent_env

    env = agent_env(AGENTS / "ppo" / f"{ENV}_1")
    assert env.action_space.shape == (1,)  # SignedExcitation's w
    assert not env.training and not env.norm_reward
    obs = env.reset()
    assert obs.shape == (1, 6) and np.all(np.abs(obs) <= env.clip_obs)


# -- agents load without executing code -- ---------------------------------------

class _Evil:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture
def no_unpickling(monkeypatch):
    """Every unpickler SB3 or mt_gym could reach raises."""
    import cloudpickle

    def refuse(*args, **kwargs):
        raise AssertionError("unpickled")

    for module, name in ((pickle, "load"), (pickle, "loads"), (cloudpickle, "loads"),
                         (cloudpickle, "load")):
        monkeypatch.setattr(module, name, refuse)


@pytest.mark.parametrize(("folder", "env_id"), SHIPPED[::3])
def test_shipped_agents_load_without_unpickling(no_unpickling, folder, env_id):
    from mt_gym.rl.loading import load_agent

    agent = load_agent(folder, env_id)
    u, _ = agent.predict(np.zeros(6, np.float32))
    assert u.shape == (2,) and np.all((u >= 0) & (u <= 1))


def test_a_pickle_bearing_agent_from_elsewhere_is_refused_unless_trusted(tmp_path):
    from mt_gym.rl.loading import load_agent, load_agents
    from mt_gym.rl.safe_load import UnsafeAgentError
    from mt_gym.rl.zoo import agent_files

    marker = tmp_path / "hacked"
    folder = tmp_path / "evil" / "ppo" / f"{ENV}_9"
    shutil.copytree(AGENTS / "ppo" / f"{ENV}_1", folder)
    files = agent_files(folder, ENV)
    files["vecnormalize_npz"].unlink()
    files["vecnormalize"].write_bytes(pickle.dumps(_Evil(marker)))
    with pytest.raises(UnsafeAgentError, match="trust-pickles"):
        load_agent(folder)
    with pytest.raises(UnsafeAgentError, match="pickle"):
        load_agents(tmp_path / "evil", ("ppo",), skip_broken=True)
    assert not marker.exists()


def test_a_model_zip_that_needs_unpickling_is_refused(tmp_path):
    import json
    import zipfile

    from mt_gym.rl.loading import load_agent
    from mt_gym.rl.safe_load import UnsafeAgentError
    from mt_gym.rl.zoo import agent_files

    folder = tmp_path / "ppo" / f"{ENV}_9"
    shutil.copytree(AGENTS / "ppo" / f"{ENV}_1", folder)
    model = agent_files(folder, ENV)["model"]
    with zipfile.ZipFile(model) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    data = json.loads(entries["data"])
    data["evil"] = {":type:": "<class 'os._wrap_close'>", ":serialized:": "gAR9lC4="}
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(model, "w") as z:
        for name, blob in entries.items():
            z.writestr(name, blob)
    with pytest.raises(UnsafeAgentError, match="evil"):
        load_agent(folder)


def test_load_agents_resolves_the_configs_default_and_refuses_a_missing_folder(tmp_path):
    # the configs' default 'shipped' names the installed agents from Python as on the command
    # line (it once found none there, silently)
    from mt_gym.benchmark.learned import SHIPPED_AGENTS
    from mt_gym.rl.loading import load_agents

    names = [a.name for a in load_agents(SHIPPED_AGENTS, ("ppo",), select=lambda a, s: s == "1")]
    assert names == ["ppo-1"]
    with pytest.raises(ValueError, match="agents_dir: no folder"):
        load_agents(tmp_path / "missing", ("ppo",))
    assert load_agents("", ("ppo",)) == []
