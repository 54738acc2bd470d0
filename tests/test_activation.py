"""ActivationCompensated: the activation's rate under the compensated excitation is the linear
model's (eq. 1 against the closed form), it is the identity where the model is linear
(τact = τdact), and on the nominal plant it removes most of the tracking error that the linear
designs leave."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.controllers import ActivationCompensated, JerkTrackingLQR, SwitchedLQR
from mt_gym.evaluation import rollout
from mt_gym.plant import PlantParams
from mt_gym.plant.dynamics import dynamics
from mt_gym.variants import SineReference


def _states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 6))
    x[:, 0] = rng.uniform(-0.05, 0.05, n)
    x[:, 1] = rng.uniform(-0.1, 0.1, n)
    x[:, 4:] = rng.uniform(0.0, 0.3, (n, 2))
    return x


def test_the_activation_rate_is_the_linear_models():
    # eq. (1) under the compensated excitation u: ȧ = -(c1 + c2 u) a + c3 u = -c1 a + c3 v,
    # the design's linear rate for its excitation v, wherever u is not clipped
    p = PlantParams()
    ctrl = ActivationCompensated(SwitchedLQR(params=p))
    x = _states(200)
    v = SwitchedLQR(params=p).excitation(x)
    u = ctrl.compensate(v, x[:, 4:6])
    inside = (u < 1.0).all(axis=1)
    assert inside.sum() > 150
    rate = dynamics(x, u, p)[:, 4:]
    for j, m in enumerate((p.muscle1, p.muscle2)):
        np.testing.assert_allclose(rate[inside, j],
                                   (-m.c1 * x[:, 4 + j] + m.c3 * v[:, j])[inside],
                                   rtol=1e-12, atol=1e-12)
    assert np.all(u >= v - 1e-15) and np.all((u == 0) == (v == 0))


def test_it_is_the_controller_where_the_model_is_linear():
    m = PlantParams().muscle1
    m = dataclasses.replace(m, deactivation_time=m.activation_time * (1 + 1e-12))
    p = PlantParams(muscle1=m, muscle2=m)
    obs = gym.make("AgonistAntagonist-v0", params=p).observation_space.sample()[None]
    inner = SwitchedLQR(params=p)
    np.testing.assert_allclose(ActivationCompensated(inner).predict(obs)[0],
                               inner.predict(obs)[0], rtol=1e-6)


def test_it_keeps_the_controllers_memory_and_period():
    inner = JerkTrackingLQR()
    ctrl = ActivationCompensated(inner)
    assert ctrl.control_dt == inner.control_dt and ctrl.params is inner.params
    obs = np.zeros((2, 8), np.float32)
    obs[:, 7] = [0.01, 0.02]
    ctrl.predict(obs, episode_start=np.array([True, True]))
    assert np.isfinite(inner._rates[:, 0]).all()
    ctrl.predict(obs, episode_start=np.array([False, True]))
    assert np.isfinite(inner._rates[0]).all() and np.isnan(inner._rates[1, 1])
    with pytest.raises(ValueError, match="ActivationCompensated.controller"):
        ActivationCompensated(object())  # type: ignore[arg-type]


def test_on_the_nominal_plant_it_removes_most_of_the_linear_designs_error():
    sine = SineReference(amplitude=0.02, frequency=0.25)
    env = gym.make("AgonistAntagonist-v0", reference=sine)
    rms = {}
    for name, ctrl in (("jerk", JerkTrackingLQR()), ("compensated", ActivationCompensated(
            JerkTrackingLQR()))):
        last = rollout(env, ctrl, options={"error": 0.0}).states[-101:, 0]
        rms[name] = np.sqrt(np.mean(last**2))
    # what the linear design leaves on the sine is the activation's bilinear term
    assert rms["compensated"] < rms["jerk"] / 20
