import copy
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import mt_gym
from mt_gym.envs import AgonistAntagonistEnv
from mt_gym.plant import PlantParams, exact_step
from mt_gym.task import RewardWeights

from .conftest import relative_deviation

# Every test here runs with the compiled kernel and with the numpy fallback.
pytestmark = pytest.mark.usefixtures("kernel_mode")


def make(**kwargs):
    return gym.make("AgonistAntagonist-v0", **kwargs)


def test_registration_and_spaces():
    env = make()
    spec = gym.spec("AgonistAntagonist-v0")
    # no fixed count is registered: the entry point's HorizonLimit derives it from the horizon
    assert spec.max_episode_steps is None
    assert env.spec.max_episode_steps == env.unwrapped.max_episode_steps == 300
    assert spec.vector_entry_point == "mt_gym.envs:AgonistAntagonistVectorEnv"
    assert env.action_space == gym.spaces.Box(0.0, 1.0, (2,), np.float32)
    assert env.observation_space.dtype == np.float32 and env.observation_space.shape == (6,)


def test_make_with_module_prefix_works_without_importing_mt_gym():
    code = ("import gymnasium as gym; e = gym.make('mt_gym:AgonistAntagonist-v0'); "
            "print(type(e.unwrapped).__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "AgonistAntagonistEnv"


def test_gymnasium_env_checker_passes_with_render_check():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(make(render_mode="rgb_array").unwrapped)


def test_sb3_env_checker_only_warns_about_the_unit_action_box():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(make(), warn=True)
    messages = [str(w.message) for w in caught]
    assert messages and all("symmetric and normalized Box action space" in m for m in messages)


def test_reset_options_and_info_state():
    env = make()
    obs, info = env.reset(seed=0, options={"error": 0.05})
    np.testing.assert_array_equal(info["state"], [0.05, 0, 0, 0, 0, 0])
    assert info["state"].dtype == np.float64
    x = np.array([0.01, -0.2, 30.0, 10.0, 0.4, 0.1])
    obs, info = env.reset(options={"state": x})
    np.testing.assert_array_equal(info["state"], x)
    np.testing.assert_allclose(obs * env.unwrapped.obs_scale, x, rtol=1e-7)


@pytest.mark.parametrize("options, match", [
    ({"error": 0.2}, "error"), ({"error": np.nan}, "error"), ({"error": "big"}, "number"),
    ({"state": np.zeros(5)}, "shape"), ({"state": [0, 0, 0, 0, 1.5, 0]}, "activations"),
    ({"state": [0, 0, 0, 0, np.inf, 0]}, "finite"), ({"state": [0, 9.0, 0, 0, 0, 0]}, "outside"),
    ({"seed": 3}, "unknown"), ({"error": 0.0, "state": np.zeros(6)}, "at most one"),
])
def test_invalid_reset_options_raise(options, match):
    with pytest.raises(ValueError, match=match):
        make().reset(options=options)


def test_default_start_is_uniform_error_at_rest():
    env = make()
    starts = np.array([env.reset(seed=s)[1]["state"] for s in range(200)])
    assert np.all(starts[:, 1:] == 0.0)
    assert -0.1 <= starts[:, 0].min() < -0.08 and 0.08 < starts[:, 0].max() <= 0.1


def test_step_is_the_exact_plant_step_and_reward_is_the_documented_cost():
    env = make()
    _, info = env.reset(seed=1)
    x0 = info["state"]
    u = np.array([0.3, 0.05], dtype=np.float32)
    obs, reward, terminated, truncated, info = env.step(u)
    expected = exact_step(PlantParams(), 0.01)(x0, u.astype(np.float64))
    assert relative_deviation(info["state"], expected) < 1e-13
    scale = env.unwrapped.obs_scale
    np.testing.assert_allclose(obs, (expected / scale).astype(np.float32), rtol=1e-6)
    cost = (expected[0] / 0.13515) ** 2 + 0.1 * expected[1] ** 2 + 0.01 * (u.astype(float) ** 2).sum()
    assert reward == pytest.approx(-cost, rel=1e-12)
    assert reward == pytest.approx(-(info["cost_error"] + info["cost_velocity"] + info["cost_effort"]))
    assert not terminated and not truncated and info["cost_termination"] == 0.0


def test_finite_out_of_range_actions_are_clipped():
    env = make()
    env.reset(seed=0)
    a = copy.deepcopy(env)
    _, r1, *_, i1 = env.step(np.array([3.0, -1.0]))
    _, r2, *_, i2 = a.step(np.array([1.0, 0.0]))
    np.testing.assert_array_equal(i1["state"], i2["state"])
    assert r1 == r2


@pytest.mark.parametrize("bad, match", [
    (np.array([np.nan, 0.0]), "finite"), (np.array([0.0, np.inf]), "finite"),
    (np.zeros(3), "shape"), (np.zeros((1, 2)), "shape"), ("up", "real numbers"),
])
def test_bad_actions_raise_and_leave_the_state_untouched(bad, match):
    env = make()
    env.reset(seed=0)
    before = env.unwrapped.state.copy()
    with pytest.raises(ValueError, match=match):
        env.unwrapped.step(bad)
    np.testing.assert_array_equal(env.unwrapped.state, before)
    assert env.unwrapped._elapsed_steps == 0


def test_terminates_when_leaving_the_feasible_range_and_charges_the_rest_of_the_horizon():
    env = make()
    env.reset(options={"error": 0.13})
    for k in range(1, 300):  # noqa: B007 (k is the step count after the loop)
        _, reward, terminated, truncated, info = env.step(np.array([0.0, 1.0]))
        if terminated:
            break
    assert terminated and not truncated
    assert abs(info["state"][0]) > 0.13515
    assert info["cost_termination"] == pytest.approx(1.0 * (300 - k))
    assert reward <= -info["cost_termination"]


def test_truncates_at_the_horizon_via_time_limit():
    env = make(horizon=0.05, max_episode_steps=5)
    env.reset(options={"error": 0.0})
    flags = [env.step(np.zeros(2))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


def test_changing_control_dt_keeps_the_horizon_in_seconds():
    env = make(control_dt=0.001, max_episode_steps=3000)
    assert env.unwrapped.max_episode_steps == 3000
    env.reset(options={"error": 0.0})
    steps = 0
    while not env.step(np.zeros(2))[3]:
        steps += 1
    assert (steps + 1) * env.unwrapped.control_dt == pytest.approx(3.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(control_dt=0.0), "control_dt"), (dict(control_dt=np.nan), "control_dt"),
    (dict(horizon=-1.0), "horizon"), (dict(horizon=0.015), "whole number"),
    (dict(reset_error=0.2), "reset_error"), (dict(params="paper"), "params"),
    (dict(render_mode="ascii"), "render_mode"),
])
def test_invalid_constructor_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AgonistAntagonistEnv(**kwargs)


def test_reward_weights_validate_and_apply():
    with pytest.raises(ValueError, match="velocity"):
        RewardWeights(velocity=-1.0)
    env = make(reward_weights=RewardWeights(error=0.0, velocity=0.0, effort=1.0))
    env.reset(seed=0)
    assert env.step(np.array([0.5, 0.5]))[1] == pytest.approx(-0.5)


def _episode(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        out.append(np.append(obs, [r, te, tr]))
    return out


def test_same_seed_same_episode_and_pickle_deepcopy_roundtrip():
    actions = np.random.default_rng(0).uniform(0, 1, (50, 2)).astype(np.float32)
    env = make()
    first = np.concatenate(_episode(env, 5, actions)[1:])
    np.testing.assert_array_equal(first, np.concatenate(_episode(make(), 5, actions)[1:]))
    env.reset(seed=9)
    env.step(actions[0])
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        np.testing.assert_array_equal(clone.unwrapped.state, env.unwrapped.state)
        a = clone.step(actions[1])
        b = copy.deepcopy(env).step(actions[1])
        np.testing.assert_array_equal(a[0], b[0])
    assert not np.shares_memory(env.unwrapped.state, env.step(actions[2])[4]["state"])


def test_render_rgb_array_shows_the_activation():
    env = make(render_mode="rgb_array")
    env.reset(options={"state": [0.05, 0, 0, 0, 0.0, 0.0]})
    rest = env.render()
    env.reset(options={"state": [0.05, 0, 0, 0, 1.0, 0.0]})
    active = env.render()
    assert rest.shape == (200, 600, 3) and rest.dtype == np.uint8
    red = lambda img: np.sum((img[..., 0] > 200) & (img[..., 1] < 60))  # noqa: E731
    assert red(active) > red(rest) + 500


def test_render_without_pygame_raises_dependency_not_installed(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)
    env = AgonistAntagonistEnv(render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(gym.error.DependencyNotInstalled, match="mt_gym\\[render\\]"):
        env.render()


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1),
       st.lists(st.tuples(st.floats(-1, 2), st.floats(-1, 2)), min_size=1, max_size=80))
def test_observations_are_finite_and_inside_the_space(seed, actions):
    env = make()
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array(a, dtype=np.float32))
        assert env.observation_space.contains(obs) and np.all(np.isfinite(obs))
        assert np.isfinite(reward) and np.all(info["state"][4:] >= 0) and np.all(info["state"][4:] <= 1)
        if terminated or truncated:
            break


def test_version_is_exposed():
    assert mt_gym.__version__
