"""Bad input to the envs: every value either raises one clear ValueError naming the field, or
gives finite, in-space observations and finite rewards. The numbered cases are the
reproductions of the reliability issue (item 8) and of the ecosystem issue (spec round trip,
time limit)."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mt_gym
from mt_gym import variants
from mt_gym.plant import MusculotendonParams, PlantParams
from mt_gym.task import RewardWeights, TerminationLimits

ENV = "AgonistAntagonist-v0"


# --- item 8: values the env cannot simulate meaningfully are refused ---------------------------

@pytest.mark.parametrize("kwargs, match", [
    (dict(control_dt=True), "control_dt must be a real number"),
    (dict(control_dt="0.01"), "control_dt must be a real number"),
    (dict(control_dt=0.01 + 0j), "control_dt must be a real number"),
    (dict(horizon=np.bool_(True)), "horizon must be a real number"),
    (dict(control_dt=10.0, horizon=10.0), "dt <= 0.9575 s"),
    (dict(control_dt=5e-324), "control_dt=5e-324 s is too small"),  # found by hypothesis
    (dict(params={"mass": None}), "PlantParams.mass must be a real number"),  # hypothesis
    (dict(control_dt=1000.0, horizon=1000.0), "dt <= 0.9575 s"),
    (dict(params=PlantParams(mass=3.8e-9)), "too long"),
    (dict(params=PlantParams(muscle1=MusculotendonParams(max_isometric_force=1e14))), "too long"),
    (dict(params={"mass": True}), "PlantParams.mass must be a real number"),
    (dict(params={"mass": "3.8"}), "PlantParams.mass must be a real number"),
    (dict(params={"weight": 3.8}), "params: unknown field 'weight'"),
    (dict(reward_weights={"error": 1.0, "speed": 0.0}), "reward_weights: unknown field 'speed'"),
    (dict(randomization={}), "randomization={} names no factor"),
    (dict(randomization=variants.ParameterRandomization.mismatch(mass=1e-9)), "randomization reaches"),
    (dict(randomization=variants.ParameterRandomization(
        max_isometric_force=variants.Uniform(0.5, 1e12))), "randomization reaches"),
    (dict(observation_delay=10**9), "observation_delay=1000000000 exceeds"),
])
def test_unsimulatable_settings_are_refused_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV, **kwargs).reset(seed=0)


def test_numpy_scalars_are_accepted_wherever_floats_are():
    env = gym.make(ENV, control_dt=np.float32(0.01), horizon=np.float64(3.0),
                   reset_error=np.float32(0.05), params=PlantParams(mass=np.float32(3.8)))
    assert env.unwrapped.control_dt == pytest.approx(0.01) and type(env.unwrapped.control_dt) is float
    assert type(env.unwrapped.params.mass) is float  # canonical, so specs serialise to JSON
    obs, _ = env.reset(seed=0, options={"error": np.float32(0.02)})
    assert obs[0] == pytest.approx(0.02 / 0.13515, rel=1e-6)
    env.step(np.array([0.2, 0.0], dtype=np.float16))
    env.step([np.int64(1), 0])


@pytest.mark.parametrize("action", [
    np.array([0.5 + 1j, 0.0]), np.array([True, False]), [True, 0.5], ["0.5", "0.5"],
    np.ma.masked_array([0.5, 0.5], mask=[True, False]), np.array(["0.5", "0.5"]),
    np.array([0.5, 0.5], dtype=object), None,
])
def test_non_real_actions_raise_and_leave_the_state_untouched(action):
    env = gym.make(ENV).unwrapped
    env.reset(seed=0)
    before = env.state
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    np.testing.assert_array_equal(env.state, before)


@pytest.mark.parametrize("options, match", [
    ({"error": "0.05"}, "must be a real number"), ({"error": True}, "must be a real number"),
    ({"error": 0.05j}, "must be a real number"), ({"state": "000000"}, "state"),
    ({"state": ["0.01", 0, 0, 0, 0, 0]}, "real numbers"), ({"state": [True, 0, 0, 0, 0, 0]},
                                                            "real numbers"),
])
def test_non_real_reset_options_are_refused(options, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV).reset(seed=0, options=options)


def test_vector_env_refuses_the_same_actions():
    venv = gym.make_vec(ENV, num_envs=3)
    venv.reset(seed=0)
    for bad in (np.full((3, 2), 0.5 + 0j), np.full((3, 2), True), [["0.5", "0.5"]] * 3):
        with pytest.raises(ValueError, match="action"):
            venv.step(bad)


# --- the time limit and the horizon are one fact ----------------------------------------------

def _episode_length(env: gym.Env) -> int:
    env.reset(seed=0, options={"error": 0.0})
    steps = 1
    while not env.step(np.zeros(2))[3]:
        steps += 1
    return steps


@pytest.mark.parametrize("env_id", list(mt_gym.ENV_IDS))
@pytest.mark.parametrize("control_dt, horizon", [(0.01, 3.0), (0.001, 0.5), (0.02, 1.0)])
def test_the_time_limit_is_derived_from_the_horizon(env_id, control_dt, horizon):
    env = gym.make(env_id, control_dt=control_dt, horizon=horizon)
    steps = round(horizon / control_dt)
    assert env.spec.max_episode_steps == steps
    assert _episode_length(env) == steps
    venv = gym.make_vec(env_id, num_envs=2, control_dt=control_dt, horizon=horizon)
    assert venv.max_episode_steps == steps


@pytest.mark.parametrize("max_episode_steps", [0, -2, 301])
def test_the_vector_env_refuses_a_time_limit_that_disagrees_with_the_horizon(max_episode_steps):
    with pytest.raises(ValueError, match="disagrees with horizon=3 s = 300 control periods"):
        gym.make_vec(ENV, num_envs=2, max_episode_steps=max_episode_steps)


# --- spec JSON round trip: every registered id and every variant object -----------------------

VARIANTS = {
    "sine": dict(reference=variants.SineReference(amplitude=0.02, frequency=0.25, phase=0.3)),
    "step": dict(reference=variants.StepReference(amplitude=-0.02, time=0.5), reset_error=0.05),
    "random": dict(reference=variants.RandomReference(amplitude=0.03, components=2), reset_error=0.05),
    "mismatch": dict(randomization=variants.ParameterRandomization.mismatch(mass=2.0)),
    "muscle mismatch": dict(randomization=variants.ParameterRandomization.mismatch(
        max_isometric_force=0.5, muscles=(1,))),
    "randomization": dict(randomization=variants.ParameterRandomization(
        mass=variants.LogUniform(0.5, 2.0), viscosity=variants.Uniform(0.8, 1.2),
        max_isometric_force=variants.Fixed(0.9),
        activation_time=None, deactivation_time=None, tendon_slack_length=None)),
    "impulse": dict(disturbance=variants.Disturbance("impulse", magnitude=0.5, start=0.1)),
    "noise force": dict(disturbance=variants.Disturbance("noise", magnitude=1.0, duration=1.0)),
    "sensing": dict(observation_noise=(0.01, 0.0, 0.0, 0.0, 0.02, 0.0), observation_delay=2),
    "plant": dict(params=PlantParams(mass=2.0, muscle2=MusculotendonParams(
        max_isometric_force=90.0))),
    "weights": dict(reward_weights=RewardWeights(1.0, 0.0, 0.05),
                    termination_limits=TerminationLimits(4.0, 4.0)),
}


def _trajectory(env: gym.Env, n: int = 40) -> np.ndarray:
    obs = [env.reset(seed=3)[0]]
    actions = np.random.default_rng(1).uniform(0, 1, (n, 2)).astype(np.float32)
    for a in actions:
        ob, reward, terminated, truncated, _ = env.step(a)
        obs.append(np.append(ob, reward))
        if terminated or truncated:
            break
    return np.concatenate(obs)


@pytest.mark.parametrize("env_id", list(mt_gym.ENV_IDS))
def test_registered_specs_round_trip_through_json(env_id):
    env = gym.make(env_id)
    again = gym.make(EnvSpec.from_json(env.spec.to_json()))
    assert again.unwrapped.variants == env.unwrapped.variants
    np.testing.assert_array_equal(_trajectory(again), _trajectory(env))


@pytest.mark.parametrize("name", list(VARIANTS))
def test_variant_specs_round_trip_through_json(name):
    env = gym.make(ENV, **VARIANTS[name])
    text = env.spec.to_json()
    json.loads(text)  # plain JSON, no Python objects
    again = gym.make(EnvSpec.from_json(text))
    assert again.unwrapped.variants == env.unwrapped.variants
    assert again.unwrapped.config == env.unwrapped.config
    np.testing.assert_array_equal(_trajectory(again), _trajectory(env))


# --- properties: any input raises ValueError or gives finite, in-space results ----------------

numbers_any = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12), st.booleans(),
    st.complex_numbers(max_magnitude=10), st.text(max_size=4), st.none(),
    st.floats(1e-4, 1.0).map(np.float32))


def _finite_in_space(env: gym.Env, obs: np.ndarray, reward: float | None = None) -> None:
    assert env.observation_space.contains(obs), obs
    if reward is not None:
        assert math.isfinite(reward)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(control_dt=st.one_of(st.sampled_from([0.001, 0.005, 0.01, 0.02, 0.1, 0.5]), numbers_any),
       reset_error=st.one_of(st.floats(0.001, 0.134), numbers_any),
       mass=st.one_of(st.floats(1e-3, 1e3), numbers_any),
       delay=st.one_of(st.integers(0, 5), numbers_any),
       noise=st.one_of(st.floats(0, 0.1), numbers_any))
def test_any_env_kwargs_raise_valueerror_or_simulate_finitely(control_dt, reset_error, mass, delay,
                                                               noise):
    try:
        dt = float(control_dt)
        steps = max(1, round(0.1 / dt)) if math.isfinite(dt) and dt > 0 else 1
    except (TypeError, ValueError, OverflowError):  # 0.1 / 5e-324 is inf
        steps = 1
    try:
        env = gym.make(ENV, control_dt=control_dt, reset_error=reset_error,
                       horizon=steps * control_dt if isinstance(control_dt, float) else 0.1,
                       params={"mass": mass},
                       observation_delay=delay, observation_noise=noise)
        obs, _ = env.reset(seed=0)
    except ValueError:
        return
    _finite_in_space(env, obs)
    for a in np.random.default_rng(0).uniform(-1, 2, (min(steps, 20), 2)):
        obs, reward, terminated, truncated, _ = env.step(a)
        _finite_in_space(env, obs, reward)
        if terminated or truncated:
            break


@settings(max_examples=200, deadline=None)
@given(st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=3),
    st.lists(numbers_any, min_size=2, max_size=2),
    st.tuples(st.floats(-1e300, 1e300), st.floats(-1e300, 1e300)).map(np.array),
    numbers_any))
def test_any_action_raises_valueerror_or_steps_finitely(action):
    env = gym.make(ENV).unwrapped
    env.reset(seed=0)
    before = env.state
    try:
        obs, reward, *_ = env.step(action)
    except ValueError:
        np.testing.assert_array_equal(env.state, before)
        return
    _finite_in_space(env, obs, reward)


@settings(max_examples=150, deadline=None)
@given(st.one_of(
    st.fixed_dictionaries({"error": numbers_any}),
    st.fixed_dictionaries({"error": st.floats(-0.2, 0.2)}),
    st.fixed_dictionaries({"state": st.lists(st.one_of(st.floats(-1, 1), numbers_any),
                                             min_size=5, max_size=7)}),
    st.dictionaries(st.text(max_size=5), numbers_any, max_size=2)))
def test_any_reset_options_raise_valueerror_or_start_in_space(options):
    env = gym.make(ENV)
    try:
        obs, info = env.reset(seed=0, options=options)
    except ValueError:
        return
    _finite_in_space(env, obs)
    assert np.isfinite(info["state"]).all()
