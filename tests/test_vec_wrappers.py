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
