import gymnasium as gym
import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from mt_gym.rl.sb3_vec_env import SB3VecEnv  # noqa: E402

from .conftest import relative_deviation  # noqa: E402

KWARGS = dict(horizon=0.3, max_episode_steps=30, reset_error=0.12)
VARIANTS = dict(randomization=True, observation_noise=0.01,
                reference={"kind": "sine", "amplitude": 0.02, "frequency": 0.5}, reset_error=0.1)


def _dummy(n, rescale, kwargs=KWARGS):
    def make():
        env = gym.make("AgonistAntagonist-v0", **kwargs)
        bound = np.ones(2, dtype=np.float32)
        return gym.wrappers.RescaleAction(env, -bound, bound) if rescale else env

    return DummyVecEnv([make for _ in range(n)])


@pytest.mark.parametrize("rescale,variants", [(False, False), (True, False), (True, True)])
def test_adapter_reproduces_dummy_vec_env_across_episode_ends(rescale, variants):
    n = 5
    kwargs = {**KWARGS, **VARIANTS} if variants else KWARGS
    ours = SB3VecEnv(n, rescale_actions=rescale, full_info=True, **kwargs)
    ref = _dummy(n, rescale, kwargs)
    for venv in (ours, ref):
        venv.seed(42)
    np.testing.assert_allclose(ours.reset(), ref.reset(), rtol=1e-6)
    rng = np.random.default_rng(1)
    low, high = ref.action_space.low, ref.action_space.high
    ends = 0
    for _ in range(120):
        actions = rng.uniform(low, high, (n, 2)).astype(np.float32)
        actions[:2] = low  # zero excitation at rest: these sub-envs run to their time limit
        o1, r1, d1, i1 = ours.step(actions)
        o2, r2, d2, i2 = ref.step(actions)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(r1, r2, rtol=1e-5, atol=1e-9)
        assert r1.dtype == r2.dtype == np.float32
        for a, b in zip(i1, i2, strict=True):
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            assert ("terminal_observation" in a) == ("terminal_observation" in b)
            if "terminal_observation" in a:
                np.testing.assert_allclose(a["terminal_observation"], b["terminal_observation"],
                                           rtol=1e-6, atol=1e-12)
            assert relative_deviation(a["state"], b["state"]) < 1e-11
            assert a["cost_error"] == pytest.approx(b["cost_error"], rel=1e-9, abs=1e-15)
            if variants:
                assert a["params"] == b["params"]
                assert a["reference_offset"] == pytest.approx(b["reference_offset"], rel=1e-12)
        ends += int(d1.sum())
    assert ends > 5


def test_vec_env_api_and_bad_input():
    venv = SB3VecEnv(3)
    assert venv.get_attr("control_dt") == [0.01] * 3
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 3
    assert venv.seed(7) == [7, 8, 9]
    venv.reset()
    with pytest.raises(AttributeError):
        venv.set_attr("control_dt", 0.001)
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((3, 2), np.nan))
    with pytest.raises(ValueError, match="AgonistAntagonistVectorEnv"):
        SB3VecEnv(gym.make("AgonistAntagonist-v0"))


def test_ppo_trains_through_the_adapter(tmp_path):
    from stable_baselines3 import PPO

    venv = SB3VecEnv(8, rescale_actions=True)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    obs = venv.reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (8, 2) and np.all(np.abs(actions) <= 1.0)
