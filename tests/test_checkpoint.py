"""The state of the envs that a training checkpoint holds (:mod:`mt_gym.rl.checkpoint`): an env
set to another's state, after a round trip through the checkpoint's npz file, continues exactly
as that env does, across autoresets, for the plain task and every variant."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mt_gym  # noqa: F401
from mt_gym.envs import AgonistAntagonistVectorEnv

#: The plain task and each variant (noise, delay and a disturbance together).
KWARGS = {
    "plain": {},
    "tracking": {"reference": {"kind": "random"}, "reset_error": 0.05},
    "randomized": {"randomization": True},
    "sensing": {"observation_noise": 0.01, "observation_delay": 2,
                "disturbance": {"kind": "noise", "magnitude": 1.0}},
    "random-delay": {"observation_delay": [0, 3]},  # a delay drawn per episode
}


def _round_trip(state, tmp_path):
    from mt_gym.rl.checkpoint import _read_npz, _write_npz

    _write_npz(tmp_path / "state.npz", {"env": state})
    return _read_npz(tmp_path / "state.npz")["env"]


def _actions(n_steps, shape, seed=0):
    return np.random.default_rng(seed).uniform(0, 1, (n_steps, *shape)).astype(np.float32)


@pytest.mark.parametrize("name", list(KWARGS))
def test_vector_env_set_to_a_saved_state_continues_bit_for_bit(name, tmp_path):
    pytest.importorskip("stable_baselines3")
    env = AgonistAntagonistVectorEnv(num_envs=3, **KWARGS[name])
    env.reset(seed=4)
    actions = _actions(400, (3, 2))  # random excitations: episodes end and autoreset
    for a in actions[:150]:
        env.step(a)
    state = _round_trip(env.get_state(), tmp_path)
    other = AgonistAntagonistVectorEnv(num_envs=3, **KWARGS[name])
    other.reset(seed=99)  # another episode and generators, all replaced by the state
    other.set_state(state)
    ends = 0
    for a in actions[150:]:
        first, second = env.step(a), other.step(a)
        for x, y in zip(first[:4], second[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        ends += int((first[2] | first[3]).sum())
        for key in first[4]:
            np.testing.assert_array_equal(np.asarray(first[4][key] if key != "params" else
                                                     list(first[4][key].values())),
                                          np.asarray(second[4][key] if key != "params" else
                                                     list(second[4][key].values())))
    assert ends > 0  # the autoresets after the restore are the same too


@pytest.mark.parametrize("name", list(KWARGS))
def test_single_env_set_to_a_saved_state_continues_bit_for_bit(name, tmp_path):
    pytest.importorskip("stable_baselines3")
    env = gym.make("AgonistAntagonist-v0", **KWARGS[name]).unwrapped
    env.reset(seed=4)
    actions = _actions(200, (2,))
    for a in actions[:20]:
        env.step(a)
    state = _round_trip(env.get_state(), tmp_path)
    other = gym.make("AgonistAntagonist-v0", **KWARGS[name]).unwrapped
    other.reset(seed=99)
    other.set_state(state)
    for a in actions[20:]:
        first, second = env.step(a), other.step(a)
        np.testing.assert_array_equal(first[0], second[0])
        assert first[1:4] == second[1:4]
        if first[2]:
            break
    for _ in range(2):  # the next episodes draw from the same generator state
        np.testing.assert_array_equal(env.reset()[0], other.reset()[0])


def test_a_state_of_other_variants_is_refused():
    env = AgonistAntagonistVectorEnv(num_envs=2, randomization=True)
    env.reset(seed=0)
    plain = AgonistAntagonistVectorEnv(num_envs=2)
    plain.reset(seed=0)
    with pytest.raises(ValueError, match="other variants"):
        plain.set_state(env.get_state())
    with pytest.raises(gym.error.ResetNeeded):
        AgonistAntagonistVectorEnv(num_envs=2).get_state()


@pytest.mark.parametrize("env_id", ["AgonistAntagonist-v0", "AgonistAntagonistRandomized-v0"])
def test_native_vector_training_resumed_from_a_checkpoint_equals_one_run(tmp_path, env_id):
    """PPO on 8 native sub-envs (the shipped files' stack: SB3VecEnv, the vector wrappers,
    VecMonitor, VecNormalize), nominal and randomised: 512 steps, then resumed from their
    final checkpoint to 1024, gives the weights of one 1024-step run, bit for bit."""
    pytest.importorskip("stable_baselines3")
    import torch
    import yaml
    from stable_baselines3.common.save_util import load_from_zip_file

    from mt_gym.rl.training import TrainConfig, train

    hp = tmp_path / "ppo.yml"
    hp.write_text(yaml.safe_dump({env_id: {
        "n_envs": 8, "n_timesteps": 1024, "policy": "MlpPolicy", "n_steps": 64,
        "batch_size": 128, "n_epochs": 2, "normalize": {"norm_obs": True, "norm_reward": True},
        "env_wrapper": [{"mt_gym.rl.wrappers.PrecisionReward": {"band": 0.001}},
                        "mt_gym.rl.wrappers.SignedExcitation"],
        "policy_kwargs": {"net_arch": [8]}}}))

    def run(folder, n_timesteps, resume=""):
        return train(TrainConfig(env_id=env_id, hyperparams=str(hp), n_timesteps=n_timesteps,
                                 runs_dir=str(tmp_path / folder / "runs"),
                                 out_dir=str(tmp_path / folder / "agents"), overwrite=True,
                                 eval_freq=512, checkpoint_freq=512, n_validation=1,
                                 progress=False, tensorboard=False, resume=resume))

    run("two", 512)
    run_two = run("two", 1024, resume="latest")
    run_one = run("one", 1024)
    _, one, _ = load_from_zip_file(run_one / "final_model.zip", device="cpu", load_data=False)
    _, two, _ = load_from_zip_file(run_two / "final_model.zip", device="cpu", load_data=False)
    for key, value in one["policy"].items():
        assert torch.equal(value, two["policy"][key]), key
    opt = [p["policy.optimizer"]["state"] for p in (one, two)]
    assert all(torch.equal(opt[0][i]["exp_avg_sq"], opt[1][i]["exp_avg_sq"]) for i in opt[0])
    with np.load(run_one / "final_vecnormalize.npz") as a, \
            np.load(run_two / "final_vecnormalize.npz") as b:
        assert all(np.array_equal(a[k], b[k]) for k in a.files)


def test_a_checkpoint_interrupted_while_written_leaves_the_previous_one_whole(tmp_path,
                                                                               monkeypatch):
    """Killed between the files of a new checkpoint: ``progress.json`` still names the previous
    step's files, all there and unchanged; the next checkpoint removes what the cut one left."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from mt_gym.rl import checkpoint

    venv = DummyVecEnv([lambda: gym.make("AgonistAntagonist-v0")])
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0,
                policy_kwargs={"net_arch": [8]}, device="cpu")
    model.learn(64)
    checkpoint.save_checkpoint(tmp_path, model, {"validation": None})
    folder = tmp_path / "checkpoint"
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    model.learn(64, reset_num_timesteps=False)

    def killed(path, tree):
        raise KeyboardInterrupt  # after the new model file, before its state

    monkeypatch.setattr(checkpoint, "_write_npz", killed)
    with pytest.raises(KeyboardInterrupt):
        checkpoint.save_checkpoint(tmp_path, model, {"validation": None})
    monkeypatch.undo()
    assert (folder / "model_128.zip").is_file()  # the cut checkpoint's first file ...
    progress = checkpoint.read_progress(tmp_path)  # ... is not the recorded one
    assert progress["num_timesteps"] == 64
    assert all((folder / name).read_bytes() == before[name] for name in before)
    checkpoint.save_checkpoint(tmp_path, model, {"validation": None})
    assert sorted(p.name for p in folder.iterdir()) == \
        ["model_128.zip", "progress.json", "state_128.npz"]
    assert checkpoint.read_progress(tmp_path)["num_timesteps"] == 128
