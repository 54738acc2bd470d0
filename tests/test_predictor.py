"""Delay-compensated LQR: with a d-period observation delay on the design plant, its predictor
recovers the true state and the loop reproduces the undelayed LQR's trajectory to the round-off
of the float32 observations; without the predictor the same delay destabilises the LQR."""

import gymnasium as gym
import numpy as np
import pytest

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.controllers import DelayCompensatedLQR, SwitchedLQR
from mt_gym.evaluation import rollout
from mt_gym.plant import PlantParams
from mt_gym.task import observation_scale

SCALE = observation_scale(PlantParams())
START = {"state": np.array([0.08, 0.1, 3.0, 1.0, 0.05, 0.02])}


@pytest.mark.parametrize("delay", [1, 2, 3])
def test_predictor_reproduces_the_undelayed_loop(delay):
    plain = rollout(gym.make("AgonistAntagonist-v0"), SwitchedLQR(), options=START)
    env = gym.make("AgonistAntagonist-v0", observation_delay=delay)
    comp = rollout(env, DelayCompensatedLQR(delay=delay), options=START)
    assert not comp.terminated and comp.states.shape == plain.states.shape
    # float32 observations differ in their last bit between the two loops; the closed loop is
    # stable, so the difference stays at that level (1e-7 of the observation scale)
    np.testing.assert_allclose(comp.states / SCALE, plain.states / SCALE, rtol=0, atol=1e-6)
    np.testing.assert_allclose(comp.actions, plain.actions, rtol=0, atol=1e-6)
    assert abs(comp.states[-1, 0]) < 1e-6


@pytest.mark.parametrize("delay", [2, 3])
def test_the_plain_lqr_fails_under_the_same_delay(delay):
    env = gym.make("AgonistAntagonist-v0", observation_delay=delay)
    assert rollout(env, SwitchedLQR(), options=START).terminated


def test_predicted_state_is_the_true_state():
    delay = 2
    ctrl = DelayCompensatedLQR(delay=delay)
    env = gym.make("AgonistAntagonist-v0", observation_delay=delay)
    obs, info = env.reset(options=START)
    action, _ = ctrl.predict(obs, episode_start=np.array([True]))
    for _ in range(40):
        obs, _, terminated, _, info = env.step(action)
        # the history holds the actions since the observed state; the prediction is the state now
        np.testing.assert_allclose(ctrl.predicted_state(obs)[0] / SCALE, info["state"] / SCALE,
                                   rtol=0, atol=1e-6)
        assert not terminated
        action, _ = ctrl.predict(obs, episode_start=np.array([False]))


def test_delay_zero_is_the_switched_lqr():
    obs = np.random.default_rng(0).uniform(-0.5, 0.5, (5, 6)).astype(np.float32)
    obs[:, 4:] = np.abs(obs[:, 4:])
    ctrl = DelayCompensatedLQR(delay=0)
    for _ in range(3):
        np.testing.assert_array_equal(ctrl.predict(obs)[0], SwitchedLQR().predict(obs)[0])


def test_episode_start_clears_only_its_row():
    ctrl = DelayCompensatedLQR(delay=1)
    obs = np.array([[0.3, 0, 0, 0, 0, 0], [-0.2, 0, 0, 0, 0, 0]], dtype=np.float32)
    first, _ = ctrl.predict(obs, episode_start=np.array([True, True]))
    second, _ = ctrl.predict(obs, episode_start=np.array([False, True]))
    np.testing.assert_array_equal(second[1], first[1])  # a new episode: no history
    assert not np.array_equal(second[0], first[0])      # one period of the start action


@pytest.mark.parametrize("delay", [-1, 1.5, True])
def test_bad_delay(delay):
    with pytest.raises(ValueError, match="DelayCompensatedLQR.delay"):
        DelayCompensatedLQR(delay=delay)
