"""Tracking LQR: its feed-forward against the closed-form steady motion of a ramp, and its loop in
the tracking env against the linear difference model, which is exact for a pair with
τact -> τdact (then eq. 1 loses its bilinear term and the differences obey the LTI model)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.controllers import SwitchedLQR, TrackingLQR
from mt_gym.controllers.lqr import difference_model
from mt_gym.controllers.tracking import exosystem, regulator_gains
from mt_gym.evaluation import rollout
from mt_gym.plant import PlantParams
from mt_gym.variants import SineReference

DT = 0.01
SINE = SineReference(amplitude=0.02, frequency=0.25)


def _linear_plant() -> PlantParams:
    # β -> 1, c2 = (1 - β)/τact -> 0 (the model needs β < 1; 1e-9 leaves c2 a u below 1e-8/s)
    m = PlantParams().muscle1
    m = dataclasses.replace(m, deactivation_time=m.activation_time * (1 + 1e-9))
    return PlantParams(muscle1=m, muscle2=m)


def test_ramp_feedforward_is_the_steady_motion_of_a_ramp():
    # x̃1 ≡ 0 at rate ṙ: x2 = ṙ, F1 - F2 = Fv ṙ (no acceleration), 2k ṙ - b s + g d = 0,
    # c3 w = c1 d (eqs. 1, 6, 8 at steady state)
    p = PlantParams()
    m = p.muscle1
    Pi, Gamma = regulator_gains(*difference_model(p, DT), exosystem(0.0, DT))
    s = p.viscosity
    d = (m.force_decay_rate * s - 2 * m.stiffness) / m.force_rate_per_activation
    np.testing.assert_allclose(Pi[:, 1], [0.0, 1.0, s, d], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Gamma[0, 1], m.c1 / m.c3 * d, rtol=1e-9)
    np.testing.assert_allclose(Pi[:, 0], 0.0, atol=1e-9)  # an offset of r needs no motion
    np.testing.assert_allclose(Gamma[0, 0], 0.0, atol=1e-9)


def test_sine_exosystem_is_the_exact_rotation():
    w = 2 * np.pi * 0.25
    t = np.arange(5) * DT
    v = np.stack((np.sin(w * t), w * np.cos(w * t)), axis=1)
    S = exosystem(0.25, DT)
    np.testing.assert_allclose(v[1:], v[:-1] @ S.T, rtol=0, atol=1e-14)
    np.testing.assert_allclose(exosystem(1e-9, DT), exosystem(0.0, DT), atol=1e-12)


def _linear_prediction(ctrl: TrackingLQR, e0: float, n: int) -> np.ndarray:
    """x̃1 of the unsaturated linear loop, z_{k+1} = Ad z + Bd w + e1 Δr, over n steps."""
    Ad, Bd = difference_model(ctrl.lqr.params, DT)
    K = ctrl.lqr.gain[0]
    w_ = 2 * np.pi * SINE.frequency
    t = np.arange(n + 1) * DT
    r, rdot = SINE.amplitude * np.sin(w_ * t), SINE.amplitude * w_ * np.cos(w_ * t)
    z = np.array([e0, 0.0, 0.0, 0.0])
    out = [z[0]]
    for k in range(n):
        w = -K @ z + ctrl.feedforward @ (r[k], rdot[k])
        assert abs(w) < 1.0
        z = Ad @ z + Bd[:, 0] * w
        z[0] += r[k + 1] - r[k]
        out.append(z[0])
    return np.array(out)


@pytest.mark.parametrize("frequency", [0.0, 0.25])
def test_env_loop_is_the_linear_loop(frequency):
    p = _linear_plant()
    ctrl = TrackingLQR(frequency=frequency, lqr=SwitchedLQR(params=p))
    env = gym.make("AgonistAntagonist-v0", params=p, reference=SINE)
    traj = rollout(env, ctrl, options={"error": 0.01})
    predicted = _linear_prediction(ctrl, 0.01, len(traj.actions))
    np.testing.assert_allclose(traj.states[:, 0], predicted, rtol=0, atol=1e-8)
    last = predicted[-101:]
    rms = np.sqrt(np.mean(last**2))
    if frequency == 0.25:  # the exosystem's own kind of reference: the error decays to zero
        assert rms < 1e-8
    else:  # a ramp model of a sine: a steady error of the order of h ω² A / closed-loop speed
        assert 1e-5 < rms < 1e-3


def test_tracking_on_the_nominal_plant():
    env = gym.make("AgonistAntagonist-v0", reference=SINE)
    rms = {}
    for name, ctrl in (("lqr", _Blind()), ("ramp", TrackingLQR()),
                       ("sine", TrackingLQR(frequency=0.25))):
        last = rollout(env, ctrl, options={"error": 0.0}).states[-101:, 0]
        rms[name] = np.sqrt(np.mean(last**2))
    # the feedback alone lags the target by more than the 1 mm band; feed-forward does not
    assert rms["lqr"] > 1e-3 > 5 * rms["ramp"]
    assert rms["ramp"] > 5 * rms["sine"]


class _Blind:
    """The switched LQR on the six base entries only (blind to the reference)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return SwitchedLQR().predict(np.asarray(obs)[..., :6])


def test_without_reference_entries_it_is_the_lqr():
    obs = np.array([[0.2, 0.1, 0.0, 0.0, 0.1, 0.0], [-0.1, 0.0, 0.0, 0.0, 0.0, 0.0]], np.float32)
    np.testing.assert_array_equal(TrackingLQR().predict(obs)[0], SwitchedLQR().predict(obs)[0])


@pytest.mark.parametrize("frequency", [-1.0, float("nan"), True])
def test_bad_frequency(frequency):
    with pytest.raises(ValueError, match="TrackingLQR.frequency"):
        TrackingLQR(frequency=frequency)
