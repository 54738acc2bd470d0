import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from mt_gym.controllers import CoarseControlPeriodWarning, Policy, SwitchedTanhPD
from mt_gym.evaluation import rollout
from mt_gym.plant import PlantParams, dynamics, pd_linearization

from .conftest import eq14_reference


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.2, 0.2), st.floats(-3, 3), st.floats(1e-4, 10), st.floats(1e-3, 10),
       st.floats(0.1, 5), st.floats(0.1, 5))
def test_excitation_is_eqs_15_to_17(e, v, kp, kv, mu1, mu2):
    pd_value = kp * e - kv * v
    u = SwitchedTanhPD(kp=kp, kv=kv, mu1=mu1, mu2=mu2).excitation([e, v, 1.0, 2.0, 0.3, 0.4])
    expected = [np.tanh(mu1 * pd_value), 0.0] if pd_value >= 0 else [0.0, -np.tanh(mu2 * pd_value)]
    np.testing.assert_allclose(u, expected, rtol=1e-15)
    assert np.all((u >= 0) & (u <= 1))


def test_predict_has_the_sb3_signature_and_batches():
    env = gym.make("AgonistAntagonist-v0")
    pd = SwitchedTanhPD()
    assert isinstance(pd, Policy)
    obs, info = env.reset(options={"state": [0.05, -0.01, 1, 2, 0.1, 0.2]})
    action, state = pd.predict(obs, state=None, episode_start=np.array([True]), deterministic=True)
    assert state is None and action.shape == (2,) and action.dtype == np.float32
    np.testing.assert_allclose(action, pd.excitation(info["state"]), rtol=1e-6)
    batch, _ = pd.predict(np.stack([obs, obs, 0 * obs]))
    assert batch.shape == (3, 2)
    np.testing.assert_array_equal(batch[0], action)


def test_default_gains_make_both_linearisations_hurwitz():
    pd = SwitchedTanhPD()
    for A in pd_linearization(PlantParams(), kp=pd.kp, kv=pd.kv, mu1=pd.mu1, mu2=pd.mu2):
        assert np.linalg.eigvals(A).real.max() < 0


def test_invalid_gains_raise_naming_the_field():
    for field in ("kp", "kv", "mu1", "mu2", "control_dt"):
        with pytest.raises(ValueError, match=field):
            SwitchedTanhPD(**{field: -1.0})


def test_continuous_time_closed_loop_converges_with_excitations_in_unit_interval():
    pd = SwitchedTanhPD()
    params = PlantParams()

    def closed_loop(t, x):
        return eq14_reference(x, pd.excitation(x))

    def switching(t, x):
        return pd.kp * x[0] - pd.kv * x[1]

    sol = solve_ivp(closed_loop, (0.0, 60.0), [0.05, 0, 0, 0, 0, 0], method="Radau",
                    rtol=1e-9, atol=1e-12, events=switching, dense_output=True)
    assert sol.success
    t = np.linspace(0, 60, 6001)
    x = sol.sol(t).T
    u = pd.excitation(x)
    assert np.all((u >= 0) & (u <= 1)) and u.max() < 0.02  # "small", as the paper says
    assert abs(x[-1, 0]) < 1e-4 and np.all(np.abs(x[t > 40, 0]) < 1e-3)
    assert len(sol.t_events[0]) >= 1  # it does switch between regions 1 and 2
    np.testing.assert_allclose(dynamics(x[0], u[0], params), closed_loop(0, x[0]))


def test_sampled_at_its_control_period_it_converges_and_at_10_ms_it_diverges():
    pd = SwitchedTanhPD()
    fine = gym.make("AgonistAntagonist-v0", control_dt=pd.control_dt, horizon=40.0,
                    max_episode_steps=40_000)
    traj = rollout(fine, pd, options={"error": 0.05})
    assert traj.truncated and not traj.terminated and abs(traj.states[-1, 0]) < 1e-3
    coarse = gym.make("AgonistAntagonist-v0", horizon=40.0, max_episode_steps=4000)
    with pytest.warns(CoarseControlPeriodWarning, match="control period"):
        traj = rollout(coarse, pd, options={"error": 0.05})
    assert traj.terminated


def test_no_warning_at_or_below_the_declared_period():
    pd = SwitchedTanhPD()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pd.check_control_period(pd.control_dt)
        pd.check_control_period(pd.control_dt / 2)
