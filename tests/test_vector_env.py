import gymnasium as gym
import numpy as np
import pytest

from mt_gym.envs import AgonistAntagonistVectorEnv

from .conftest import relative_deviation

# Every test here runs with the compiled kernel and with the numpy fallback.
pytestmark = pytest.mark.usefixtures("kernel_mode")


def _singles(n, seed, **kwargs):
    envs = [gym.make("AgonistAntagonist-v0", **kwargs) for _ in range(n)]
    return envs, [e.reset(seed=seed + i)[0] for i, e in enumerate(envs)]


def test_make_vec_gives_the_native_vector_env():
    venv = gym.make_vec("AgonistAntagonist-v0", num_envs=1024)
    assert isinstance(venv.unwrapped if hasattr(venv, "unwrapped") else venv,
                      AgonistAntagonistVectorEnv)
    assert venv.num_envs == 1024 and venv.max_episode_steps == 300
    obs, info = venv.reset(seed=0)
    assert obs.shape == (1024, 6) and obs.dtype == np.float32 and info["state"].shape == (1024, 6)


def test_vector_env_equals_single_envs_across_autoresets():
    n, seed, horizon = 6, 100, 0.3  # short episodes: several truncations and terminations
    kwargs = dict(horizon=horizon, max_episode_steps=30, reset_error=0.12)
    venv = AgonistAntagonistVectorEnv(num_envs=n, **kwargs)
    envs, single_obs = _singles(n, seed, **kwargs)
    obs, _ = venv.reset(seed=seed)
    np.testing.assert_allclose(obs, np.array(single_obs), rtol=1e-6)  # float32 rounding
    rng = np.random.default_rng(0)
    needs_reset = np.zeros(n, dtype=bool)
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(150):
        actions = rng.uniform(0, 1, (n, 2)).astype(np.float32)
        actions[rng.random(n) < 0.3] = [1.0, 0.0]  # push some envs out of their range
        actions[:2] = 0.0  # at rest, zero excitation is an equilibrium: these run to truncation
        obs, rew, term, trunc, info = venv.step(actions)
        for i, env in enumerate(envs):
            if needs_reset[i]:  # NEXT_STEP autoreset: this step returns the reset observation
                o, inf = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = env.step(actions[i])
            # The single env evaluates the same exact map on floats, the vector env with matrix
            # products: equal up to round-off, which the unstable open loop (+19 1/s) may grow
            # by a few hundred over an episode of 0.3 s.
            assert relative_deviation(info["state"][i], inf["state"]) < 1e-11
            np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-12)
            assert (rew[i], term[i], trunc[i]) == (pytest.approx(r, rel=1e-12, abs=1e-15), te, tr)
            needs_reset[i] = te or tr
            ends["terminated"] += te
            ends["truncated"] += tr
    assert ends["terminated"] > 3 and ends["truncated"] > 3


def test_seed_list_and_reset_mask():
    venv = AgonistAntagonistVectorEnv(num_envs=3)
    obs, _ = venv.reset(seed=[7, 8, 9])
    single = gym.make("AgonistAntagonist-v0").reset(seed=8)[1]["state"]
    np.testing.assert_array_equal(venv.state[1], single)
    before = venv.state.copy()
    obs, _ = venv.reset(options={"reset_mask": np.array([False, True, False]), "error": 0.02})
    np.testing.assert_array_equal(venv.state[[0, 2]], before[[0, 2]])
    np.testing.assert_array_equal(venv.state[1], [0.02, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError, match="3 seeds"):
        venv.reset(seed=[1, 2])


def test_bad_actions_raise_and_leave_every_sub_env_untouched():
    venv = AgonistAntagonistVectorEnv(num_envs=4)
    venv.reset(seed=0)
    before = venv.state.copy()
    bad = np.full((4, 2), 0.5)
    bad[2, 1] = np.nan
    for actions, match in ((bad, "finite"), (np.zeros((3, 2)), "shape")):
        with pytest.raises(ValueError, match=match):
            venv.step(actions)
    np.testing.assert_array_equal(venv.state, before)
    assert np.all(venv.steps == 0)


def test_vector_render_returns_one_frame_per_sub_env():
    venv = AgonistAntagonistVectorEnv(num_envs=2, render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].shape == (200, 600, 3)
