"""Agent and zoo files are read without running code from them (the reliability issue's
untrusted-files item), and the zoo's own formats round-trip."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import zipfile
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest
import yaml

from mt_gym.rl.zoo_format import (
    dump_zoo_yaml,
    load_zoo_yaml,
    parse_python_kwargs,
    python_kwargs_source,
)

pytest.importorskip("stable_baselines3")

AGENTS = Path(__file__).resolve().parents[1] / "agents"
ENV = "AgonistAntagonist-v0"


class _Marker:
    """A pickle that, when loaded, creates the file ``path``: proof that code ran."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


def _planted_zip(source: Path, target: Path, key: str, marker: Path) -> Path:
    """A copy of the model zip ``source`` whose ``data`` entry ``key`` is the marker pickle."""
    with zipfile.ZipFile(source) as zin:
        files = {name: zin.read(name) for name in zin.namelist()}
    data = json.loads(files["data"])
    entry = data.get(key, {":type:": "<class 'object'>"})
    entry = dict(entry) if isinstance(entry, dict) else {":type:": "<class 'object'>"}
    entry[":serialized:"] = base64.b64encode(pickle.dumps(_Marker(marker))).decode()
    data[key] = entry
    files["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(target, "w") as zout:
        for name, content in files.items():
            zout.writestr(name, content)
    return target


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_the_safe_loader_acts_exactly_as_sb3s_loader(algo):
    from stable_baselines3 import PPO, SAC

    from mt_gym.rl.safe_load import load_model

    path = AGENTS / algo / f"{ENV}_1" / f"{ENV}.zip"
    ours, theirs = load_model(path, algo), {"ppo": PPO, "sac": SAC}[algo].load(path, device="cpu")
    obs = np.random.default_rng(0).normal(size=(64, 6)).astype(np.float32)
    np.testing.assert_array_equal(ours.predict(obs, deterministic=True)[0],
                                  theirs.predict(obs, deterministic=True)[0])


def test_a_planted_pickle_runs_under_sb3_but_never_under_the_safe_loader(tmp_path):
    from stable_baselines3 import PPO

    from mt_gym.rl.safe_load import UnsafeAgentError, load_model

    source = AGENTS / "ppo" / f"{ENV}_1" / f"{ENV}.zip"
    marker = tmp_path / "ran"
    # a known entry replaced by a pickle: rebuilt from its description, so never unpickled
    known = _planted_zip(source, tmp_path / "known.zip", "observation_space", marker)
    load_model(known, "ppo")
    assert not marker.exists()
    # an unknown entry: refused, naming it, before anything is unpickled
    unknown = _planted_zip(source, tmp_path / "unknown.zip", "evil", marker)
    with pytest.raises(UnsafeAgentError, match="'evil'"):
        load_model(unknown, "ppo")
    assert not marker.exists()
    # the same file under SB3's own loader runs the code: the test can fail
    PPO.load(unknown, device="cpu")
    assert marker.exists()


def test_zoo_yaml_reads_the_zoos_ordered_dicts_and_refuses_other_python_tags(tmp_path):
    data = {"n_envs": 8, "policy_kwargs": "dict(net_arch=[64, 64])", "env_kwargs": {"a": 1}}
    path = tmp_path / "config.yml"
    dump_zoo_yaml(data, path)
    assert path.read_text().startswith("!!python/object/apply:collections.OrderedDict")
    assert yaml.load(path.read_text(), Loader=yaml.UnsafeLoader) == OrderedDict(sorted(
        data.items()))  # what rl_zoo3's reader sees
    assert load_zoo_yaml(path) == data
    marker = tmp_path / "ran"
    evil = tmp_path / "evil.yml"
    evil.write_text(f"!!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ValueError, match="not a readable zoo YAML file"):
        load_zoo_yaml(evil)
    assert not marker.exists()


@pytest.mark.parametrize("source, expected", [
    ("dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0, ortho_init=True)",
     {"net_arch": [64, 64], "activation_fn": "Tanh", "log_std_init": -1.0, "ortho_init": True}),
    ("dict(net_arch=dict(pi=[256], vf=[256]), activation_fn=th.nn.ReLU)",
     {"net_arch": {"pi": [256], "vf": [256]}, "activation_fn": "ReLU"}),
    ("{'norm_obs': True, 'norm_reward': False}", {"norm_obs": True, "norm_reward": False}),
])
def test_python_kwargs_parse_and_print_back(source, expected):
    parsed = parse_python_kwargs(source, "policy_kwargs")
    assert parsed == expected
    assert parse_python_kwargs(python_kwargs_source(parsed), "policy_kwargs") == parsed


@pytest.mark.parametrize("source", [
    "dict(activation_fn=__import__('os').system('true'))", "os.system('true')",
    "dict(net_arch=[64] * 2)", "dict(activation_fn=nn.Module)", "lambda: 0", "dict(**x)",
])
def test_python_kwargs_refuse_anything_but_literals(source):
    with pytest.raises(ValueError, match="policy_kwargs"):
        parse_python_kwargs(source, "policy_kwargs")


def test_normalization_round_trips_as_plain_arrays(tmp_path):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import mt_gym  # noqa: F401
    from mt_gym.rl.safe_load import load_normalization, save_normalization

    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV)]), clip_obs=7.0)
    venv.reset()
    for _ in range(20):
        venv.step(np.array([[0.3, 0.0]]))
    save_normalization(venv, tmp_path / "vecnormalize.npz")
    stats = load_normalization(tmp_path / "vecnormalize.npz")
    np.testing.assert_array_equal(stats["obs_mean"], venv.obs_rms.mean)
    np.testing.assert_array_equal(stats["obs_var"], venv.obs_rms.var)
    assert stats["clip_obs"] == 7.0
    shutil.copy(tmp_path / "vecnormalize.npz", tmp_path / "bad.npz")
    np.savez(tmp_path / "bad.npz", obs_mean=np.zeros(6))
    with pytest.raises(ValueError, match="missing"):
        load_normalization(tmp_path / "bad.npz")
