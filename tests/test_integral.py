"""The tracking LQR with integral action and the predictor for trackers: integral action removes
the steady error a constant input bias leaves the LQR with (on the discrete difference model,
against its closed-form steady state), the anti-windup rules hold, and behind the predictor a
delayed loop reproduces the undelayed one on the design plant."""

import gymnasium as gym
import numpy as np
import pytest

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.controllers import (
    IntegralTrackingLQR,
    PredictedObservation,
    SwitchedLQR,
    TrackingLQR,
)
from mt_gym.controllers.integral import integral_gain
from mt_gym.controllers.lqr import difference_model
from mt_gym.evaluation import rollout
from mt_gym.plant import PlantParams
from mt_gym.task import observation_scale
from mt_gym.variants import StepReference

SCALE = observation_scale(PlantParams())
START = {"state": np.array([0.04, 0.05, 2.0, 1.0, 0.05, 0.02])}


def _closed_loop(K, bias, steps=20000):
    """The difference model under ``w = -K (z, q) + bias`` from rest 1 cm off: the final state."""
    lqr = SwitchedLQR()
    Ad, Bd = difference_model(lqr.params, lqr.control_dt)
    z, q = np.array([0.01, 0.0, 0.0, 0.0]), 0.0
    for _ in range(steps):
        w = -K[0, :4] @ z - (K[0, 4] * q if K.shape[1] > 4 else 0.0) + bias
        z, q = Ad @ z + Bd[:, 0] * w, q + lqr.control_dt * z[0]
    return z


def test_integral_action_removes_the_error_a_constant_bias_leaves():
    lqr = SwitchedLQR()
    Ad, Bd = difference_model(lqr.params, lqr.control_dt)
    bias = 0.02
    # the LQR's steady state solves z = Ad z + Bd (bias - K z): an error proportional to the bias
    steady = np.linalg.solve(np.eye(4) - Ad + Bd @ lqr.gain, Bd[:, 0] * bias)
    plain = _closed_loop(lqr.gain, bias)
    np.testing.assert_allclose(plain, steady, rtol=1e-9, atol=1e-15)
    assert abs(steady[0]) > 1e-4
    integral = _closed_loop(integral_gain(lqr, 1.0), bias)
    assert abs(integral[0]) < 1e-12 * abs(steady[0]) / 1e-4


def test_the_error_states_keep_the_lqr_gain_and_the_augmented_loop_is_stable():
    lqr = SwitchedLQR()
    K = integral_gain(lqr, 1.0)
    np.testing.assert_array_equal(K[:, :4], lqr.gain)
    Ad, Bd = difference_model(lqr.params, lqr.control_dt)
    A = np.zeros((5, 5))
    A[:4, :4], A[4, 0], A[4, 4] = Ad, lqr.control_dt, 1.0
    B = np.vstack((Bd, [[0.0]]))
    assert np.abs(np.linalg.eigvals(A - B @ K)).max() < 1.0
    assert K[0, 4] < 0.0  # a positive error integral pushes the agonist (w > 0)


def test_anti_windup_holds_the_integral_while_saturated_or_far():
    ctrl = IntegralTrackingLQR(band=0.002)
    ctrl.reset(4)
    h = ctrl.lqr.control_dt
    x = np.zeros((4, 6))
    x[:, 0] = [0.001, 0.05, 0.001, -0.001]  # near; far; near, saturated by the speed; near
    x[2, 1] = -1.0
    w = ctrl.signed_excitation(x, np.zeros((4, 2)))
    assert abs(w[1]) < 1.0 < w[2]
    np.testing.assert_array_equal(ctrl._q, [0.001 * h, 0.0, 0.0, -0.001 * h])
    ctrl.reset(4, np.array([True, False, False, False]))
    np.testing.assert_array_equal(ctrl._q, [0.0, 0.0, 0.0, -0.001 * h])


def test_integral_tracker_follows_a_step_of_the_target_to_zero_error():
    env = gym.make("AgonistAntagonist-v0", reference=StepReference(amplitude=0.01, time=0.5),
                   horizon=6.0, max_episode_steps=600)
    traj = rollout(env, IntegralTrackingLQR(), options=START)
    assert not traj.terminated and abs(traj.states[-1, 0]) < 1e-5


@pytest.mark.parametrize("tracker", [TrackingLQR, IntegralTrackingLQR])
@pytest.mark.parametrize("delay", [1, 3])
def test_predictor_reproduces_the_undelayed_loop(tracker, delay):
    plain = rollout(gym.make("AgonistAntagonist-v0"), tracker(), options=START)
    env = gym.make("AgonistAntagonist-v0", observation_delay=delay)
    comp = rollout(env, PredictedObservation(tracker(), delay=delay), options=START)
    assert not comp.terminated and comp.states.shape == plain.states.shape
    # as the LQR's predictor: the float32 observations differ in their last bit
    np.testing.assert_allclose(comp.states / SCALE, plain.states / SCALE, rtol=0, atol=1e-6)


def test_predictor_moves_a_ramp_target_on_exactly():
    ctrl = PredictedObservation(TrackingLQR(), delay=2)
    ctrl.reset(1)
    ctrl._history[0] = [np.zeros(2), np.zeros(2)]   # at rest, nothing applied: only r moves
    obs = np.zeros((1, 8))
    obs[0, 7] = 0.05                                 # ṙ = 0.05 m/s
    out = ctrl.predicted(obs)
    h = ctrl.lqr.control_dt
    assert out[0, 0] * SCALE[0] == pytest.approx(2 * h * 0.05, rel=1e-12)
    assert out[0, 6] * SCALE[0] == pytest.approx(2 * h * 0.05, rel=1e-12)
    assert out[0, 7] == obs[0, 7]


def test_bad_settings_are_refused_naming_the_field():
    with pytest.raises(ValueError, match="IntegralTrackingLQR.integral"):
        IntegralTrackingLQR(integral=0.0)
    with pytest.raises(ValueError, match="PredictedObservation.controller"):
        PredictedObservation(controller=object())
    with pytest.raises(ValueError, match="PredictedObservation.delay"):
        PredictedObservation(delay=-1)
