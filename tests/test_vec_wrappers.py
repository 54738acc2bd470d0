"""The training stack on the native vector env reproduces the DummyVecEnv stack."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from mt_gym.rl.env_factory import NATIVE_MIN_ENVS, make_training_vec_env, native_supported  # noqa: E402
from mt_gym.rl.hyperparams import load_hyperparams  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = "AgonistAntagonist-v0"


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_native_stack_equals_dummy_stack_with_the_shipped_wrappers(algo):
    hp = load_hyperparams(ROOT / "agents" / "hyperparams" / f"{algo}.yml", ENV, algo)
    assert native_supported(hp) and hp.env_wrapper  # the shipped files use both wrappers
    hp = dataclasses.replace(hp, n_envs=5, normalize=None,
                             env_kwargs={**hp.env_kwargs, "horizon": 0.3})
    ours = make_training_vec_env(hp, seed=3, native=True)
    ref = make_training_vec_env(hp, seed=3, native=False)
    assert type(ours).__name__ == "VecMonitor" and type(ref).__name__ == "DummyVecEnv"
    assert ours.action_space == ref.action_space
    np.testing.assert_allclose(ours.reset(), ref.reset(), rtol=1e-6)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(120):
        actions = rng.uniform(-1, 1, (5,) + ref.action_space.shape).astype(np.float32)
        o1, r1, d1, i1 = ours.step(actions)
        o2, r2, d2, i2 = ref.step(actions)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(r1, r2, rtol=1e-5, atol=1e-7)
        for a, b in zip(i1, i2, strict=True):
            assert a["reward_shaping"] == pytest.approx(b["reward_shaping"], rel=1e-9, abs=1e-12)
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            if "episode" in b:  # Monitor and VecMonitor report the same episode returns
                assert a["episode"]["r"] == pytest.approx(b["episode"]["r"], rel=1e-5)
                assert a["episode"]["l"] == b["episode"]["l"]
        ends += int(d1.sum())
    assert ends >= 10


def test_default_stack_is_native_only_where_it_is_faster():
    hp = load_hyperparams(ROOT / "agents" / "hyperparams" / "ppo.yml", ENV, "ppo")
    many = make_training_vec_env(dataclasses.replace(hp, n_envs=NATIVE_MIN_ENVS), seed=0)
    few = make_training_vec_env(dataclasses.replace(hp, n_envs=1), seed=0)
    assert type(many.venv).__name__ == "VecMonitor"  # under VecNormalize
    assert type(few.venv).__name__ == "DummyVecEnv"


def test_moving_starts_are_drawn_alike_on_both_stacks_and_within_their_ranges():
    """``MovingStarts`` over the residual stack: the native stack starts the same episodes from
    the same moving states as DummyVecEnv over single envs (across autoresets), about the
    stated share of them, inside the stated ranges."""
    from mt_gym.rl.hyperparams import parse_hyperparams

    section = {"n_envs": 4, "n_timesteps": 1000, "policy": "MlpPolicy",
               "env_kwargs": {"horizon": 0.2},
               "env_wrapper": [{"mt_gym.rl.wrappers.MovingStarts": {"fraction": 0.5}},
                               "mt_gym.rl.wrappers.ResidualLQR"]}
    hp = parse_hyperparams({ENV: section}, ENV, "ppo")
    ours = make_training_vec_env(hp, seed=5, native=True)
    ref = make_training_vec_env(hp, seed=5, native=False)
    starts = [ours.reset()]
    np.testing.assert_allclose(starts[0], ref.reset(), rtol=1e-6)
    rng = np.random.default_rng(2)
    for _ in range(400):
        a = rng.uniform(-1, 1, (4, 1)).astype(np.float32)
        o1, _, d1, _ = ours.step(a)
        o2, _, d2, _ = ref.step(a)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-9)
        starts.append(o1[d1])
    starts = np.concatenate(starts)
    moving = starts[np.abs(starts[:, 1]) > 0]  # a rest start has x2 = 0
    assert len(starts) >= 60 and 0.3 < len(moving) / len(starts) < 0.7
    from mt_gym.plant import PlantParams
    from mt_gym.task import observation_scale

    x = moving * observation_scale(PlantParams())
    assert np.all(np.abs(x[:, 0]) <= 0.12) and np.all(np.abs(x[:, 1]) <= 0.3)
    assert np.all((x[:, 4:] >= 0) & (x[:, 4:] <= 0.3))


def test_moving_starts_arguments_are_checked():
    import gymnasium as gym

    from mt_gym.rl.wrappers import MovingStarts

    for kwargs, field in (({"fraction": 1.5}, "fraction"), ({"speed": 0.0}, "speed")):
        with pytest.raises(ValueError, match=field):
            MovingStarts(gym.make(ENV), **kwargs)
