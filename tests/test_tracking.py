"""Tracking LQRs: the feed-forward against the closed-form steady motion of a ramp and the exact
motion of a parabola and of a cubic, and the loops in the tracking env against the linear difference model,
which is exact for a pair with τact -> τdact (then eq. 1 loses its bilinear term and the
differences obey the LTI model)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.controllers import AccelerationTrackingLQR, JerkTrackingLQR, SwitchedLQR, TrackingLQR
from mt_gym.controllers.lqr import difference_model
from mt_gym.controllers.tracking import (
    exosystem,
    parabola_exosystem,
    polynomial_exosystem,
    regulator_gains,
)
from mt_gym.evaluation import rollout
from mt_gym.plant import PlantParams
from mt_gym.task import VELOCITY_SCALE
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


def _estimates(rdot: np.ndarray) -> np.ndarray:
    """(r̈, r⃛) of JerkTrackingLQR's docstring from the rates ṙ_0..ṙ_n, written out by hand:
    a_k = (ṙ_k - ṙ_{k-1})/h, r⃛ = (a_k - a_{k-1})/h, r̈ = a_k + r⃛ h/2, 0 where missing."""
    out = np.zeros((len(rdot), 2))
    for k in range(1, len(rdot)):
        a = (rdot[k] - rdot[k - 1]) / DT
        jerk = (a - (rdot[k - 1] - rdot[k - 2]) / DT) / DT if k >= 2 else 0.0
        out[k] = a + jerk * DT / 2, jerk
    return out


def _linear_prediction(ctrl: TrackingLQR | AccelerationTrackingLQR | JerkTrackingLQR, e0: float,
                       n: int) -> np.ndarray:
    """x̃1 of the unsaturated linear loop, z_{k+1} = Ad z + Bd w + e1 Δr, over n steps; for
    the acceleration tracker with r̈ the increment of the rate (0 at k = 0), for the jerk one
    with :func:`_estimates`."""
    Ad, Bd = difference_model(ctrl.lqr.params, DT)
    K = ctrl.lqr.gain[0]
    w_ = 2 * np.pi * SINE.frequency
    t = np.arange(n + 1) * DT
    r, rdot = SINE.amplitude * np.sin(w_ * t), SINE.amplitude * w_ * np.cos(w_ * t)
    v = np.column_stack((r, rdot))
    if isinstance(ctrl, AccelerationTrackingLQR):
        v = np.column_stack((v, np.r_[0.0, np.diff(rdot) / DT]))
    elif isinstance(ctrl, JerkTrackingLQR):
        v = np.column_stack((v, _estimates(rdot)))
    z = np.array([e0, 0.0, 0.0, 0.0])
    out = [z[0]]
    for k in range(n):
        w = -K @ z + ctrl.feedforward @ v[k]
        assert abs(w) < 1.0
        z = Ad @ z + Bd[:, 0] * w
        z[0] += r[k + 1] - r[k]
        out.append(z[0])
    return np.array(out)


@pytest.mark.parametrize("design", ["ramp", "sine", "acceleration", "jerk"])
def test_env_loop_is_the_linear_loop(design):
    p = _linear_plant()
    lqr = SwitchedLQR(params=p)
    ctrl = {"acceleration": AccelerationTrackingLQR, "jerk": JerkTrackingLQR}.get(
        design, lambda lqr: TrackingLQR(frequency=0.25 if design == "sine" else 0.0, lqr=lqr))(
        lqr=lqr)
    env = gym.make("AgonistAntagonist-v0", params=p, reference=SINE)
    traj = rollout(env, ctrl, options={"error": 0.01})
    predicted = _linear_prediction(ctrl, 0.01, len(traj.actions))
    np.testing.assert_allclose(traj.states[:, 0], predicted, rtol=0, atol=1e-8)
    last = predicted[-101:]
    rms = np.sqrt(np.mean(last**2))
    if design == "sine":  # the exosystem's own kind of reference: the error decays to zero
        assert rms < 1e-8
    elif design == "ramp":  # a ramp model of a sine: a steady error of order h ω² A / loop speed
        assert 1e-5 < rms < 1e-3
    elif design == "acceleration":  # a parabola: the sine's jerk and the estimate's lag of h/2
        assert 1e-7 < rms < 1e-5
    else:  # a cubic, estimated at the step: the sine's fourth derivative, under 2 % of the above
        assert 1e-8 < rms < 3e-7


def _exosystem_loop(ctrl, S: np.ndarray, Pi: np.ndarray, v: np.ndarray, steps: int = 300
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The tracker's unsaturated linear loop on a reference of its own exosystem ``S``, from
    5 mm off the steady motion ``z = Π v``: the final ``(z, v)``."""
    Ad, Bd = difference_model(ctrl.lqr.params, DT)
    z = Pi @ v + np.array([0.005, 0.0, 0.0, 0.0])
    for _ in range(steps):
        w = -ctrl.lqr.gain[0] @ z + ctrl.feedforward @ v
        v_next = S @ v
        z = Ad @ z + Bd[:, 0] * w + np.r_[v_next[0] - v[0], 0.0, 0.0, 0.0]
        v = v_next
    return z, v


def test_parabola_feedforward_is_its_exact_motion_and_extends_the_ramp():
    p = PlantParams()
    Ad, Bd = difference_model(p, DT)
    S = parabola_exosystem(DT)
    t = np.arange(4) * DT
    v = np.column_stack((0.3 * t**2 / 2 + 0.1 * t, 0.3 * t + 0.1, np.full(4, 0.3)))
    np.testing.assert_allclose(v[1:], v[:-1] @ S.T, rtol=0, atol=1e-15)
    Pi, Gamma = regulator_gains(Ad, Bd, S)
    ramp_Pi, ramp_Gamma = regulator_gains(Ad, Bd, exosystem(0.0, DT))
    # a parabola of zero acceleration is a ramp: the first two columns are the ramp design's
    np.testing.assert_allclose(Pi[:, :2], ramp_Pi, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Gamma[:, :2], ramp_Gamma, rtol=1e-9, atol=1e-12)
    # the tracker's loop, from a start off the steady motion z = Π v, tracks a parabola with
    # an error that decays to zero (the linear model; the open plant alone is unstable)
    ctrl = AccelerationTrackingLQR(lqr=SwitchedLQR(params=p))
    np.testing.assert_allclose(ctrl.feedforward, Gamma[0] + ctrl.lqr.gain[0] @ Pi, rtol=1e-12)
    z, v = _exosystem_loop(ctrl, S, Pi, np.array([0.01, -0.02, 0.05]))
    assert abs(z[0]) < 1e-12
    np.testing.assert_allclose(z, Pi @ v, rtol=0, atol=1e-11)


def test_cubic_feedforward_is_its_exact_motion_and_extends_the_parabola():
    p = PlantParams()
    Ad, Bd = difference_model(p, DT)
    S = polynomial_exosystem(DT, 3)
    t = np.arange(4) * DT
    c = np.array([0.01, 0.1, 0.3, -2.0])  # r, ṙ, r̈, r⃛ at t = 0
    v = np.column_stack((c[0] + c[1] * t + c[2] * t**2 / 2 + c[3] * t**3 / 6,
                         c[1] + c[2] * t + c[3] * t**2 / 2, c[2] + c[3] * t, np.full(4, c[3])))
    np.testing.assert_allclose(v[1:], v[:-1] @ S.T, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(polynomial_exosystem(DT, 2), parabola_exosystem(DT))
    Pi, Gamma = regulator_gains(Ad, Bd, S)
    par_Pi, par_Gamma = regulator_gains(Ad, Bd, parabola_exosystem(DT))
    np.testing.assert_allclose(Pi[:, :3], par_Pi, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Gamma[:, :3], par_Gamma, rtol=1e-9, atol=1e-12)
    ctrl = JerkTrackingLQR(lqr=SwitchedLQR(params=p))
    np.testing.assert_allclose(ctrl.feedforward, Gamma[0] + ctrl.lqr.gain[0] @ Pi, rtol=1e-12)
    z, v = _exosystem_loop(ctrl, S, Pi, c)
    assert abs(z[0]) < 1e-11
    np.testing.assert_allclose(z, Pi @ v, rtol=0, atol=1e-10)


def test_jerk_estimates_are_the_formulas_per_row_and_cleared_at_episode_start():
    still = [0.0] * 6
    rates = np.array([[0.01, -0.02], [0.012, -0.02], [0.015, -0.019], [0.019, -0.017]])
    obs = [np.array([still + [0.0, a], still + [0.0, b]]) for a, b in rates]
    ctrl = JerkTrackingLQR()
    ctrl.reset(2)
    for k, o in enumerate(obs):
        ctrl.reset(2, np.array([False, k == 2]))  # row 1 starts over at k = 2
        v = ctrl.reference(o, np.array([1.0]))
    observed = rates * VELOCITY_SCALE
    np.testing.assert_allclose(v[0, 2:], _estimates(observed[:, 0])[-1], rtol=1e-12)
    np.testing.assert_allclose(v[1, 2:], _estimates(observed[2:, 1])[-1], rtol=1e-12)
    assert v[1, 3] == 0.0 != v[0, 3]  # two rates since its start: no jerk yet
    # through predict: an episode's second step is the acceleration tracker's action
    jerk, accel = JerkTrackingLQR(), AccelerationTrackingLQR()
    single = [o.astype(np.float32) for o in obs]
    for c in (jerk, accel):
        c.predict(single[0], episode_start=np.array([True, True]))
    np.testing.assert_allclose(jerk.predict(single[1])[0], accel.predict(single[1])[0], rtol=1e-6)


def test_acceleration_estimate_is_per_row_and_cleared_at_episode_start():
    still = [0.0] * 6
    obs = np.array([still + [0.0, 0.01], still + [0.0, -0.02]], np.float32)
    later = obs.copy()
    later[:, 7] += 0.001
    ctrl, ramp = AccelerationTrackingLQR(), TrackingLQR()
    first, _ = ctrl.predict(obs, episode_start=np.array([True, True]))
    # no last rate yet: the ramp design's action
    np.testing.assert_allclose(first, ramp.predict(obs)[0], rtol=1e-6)
    second, _ = ctrl.predict(later, episode_start=np.array([False, True]))
    # row 0 sees the increment, r̈ = 0.001 VELOCITY_SCALE / h; row 1 starts over
    np.testing.assert_allclose(second[1], ramp.predict(later[1])[0], rtol=1e-6)
    fresh = AccelerationTrackingLQR()
    fresh.predict(obs[0], episode_start=np.array([True]))
    np.testing.assert_array_equal(second[0], fresh.predict(later[0])[0])
    assert second[0, 0] > ramp.predict(later[0])[0][0] > 0


def test_tracking_on_the_nominal_plant():
    env = gym.make("AgonistAntagonist-v0", reference=SINE)
    rms = {}
    for name, ctrl in (("lqr", _Blind()), ("ramp", TrackingLQR()),
                       ("sine", TrackingLQR(frequency=0.25)),
                       ("acceleration", AccelerationTrackingLQR()),
                       ("jerk", JerkTrackingLQR())):
        last = rollout(env, ctrl, options={"error": 0.0}).states[-101:, 0]
        rms[name] = np.sqrt(np.mean(last**2))
    # the feedback alone lags the target by more than the 1 mm band; feed-forward does not
    assert rms["lqr"] > 1e-3 > 5 * rms["ramp"]
    assert rms["ramp"] > 5 * rms["sine"]
    # the ramp's error is the sine's unmodelled acceleration: feeding it forward removes most
    assert rms["ramp"] > 5 * rms["acceleration"]
    # with the jerk as well, the error of the design told the sine's frequency: what is left is
    # the nonlinear plant's, which no linear design removes
    assert rms["acceleration"] > 1.5 * rms["jerk"]
    assert rms["jerk"] == pytest.approx(rms["sine"], rel=0.05)


class _Blind:
    """The switched LQR on the six base entries only (blind to the reference)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return SwitchedLQR().predict(np.asarray(obs)[..., :6])


@pytest.mark.parametrize("tracker", [TrackingLQR, AccelerationTrackingLQR, JerkTrackingLQR])
def test_without_reference_entries_it_is_the_lqr(tracker):
    obs = np.array([[0.2, 0.1, 0.0, 0.0, 0.1, 0.0], [-0.1, 0.0, 0.0, 0.0, 0.0, 0.0]], np.float32)
    np.testing.assert_array_equal(tracker().predict(obs)[0], SwitchedLQR().predict(obs)[0])


@pytest.mark.parametrize("frequency", [-1.0, float("nan"), True])
def test_bad_frequency(frequency):
    with pytest.raises(ValueError, match="TrackingLQR.frequency"):
        TrackingLQR(frequency=frequency)
