"""The benchmark cost against hand-computed sums, the env's rollout and its termination rule."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mt_gym  # noqa: F401  (registers the env)
from mt_gym.controllers import SwitchedLQR
from mt_gym.cost import BenchmarkCost
from mt_gym.evaluation import rollout
from mt_gym.plant import PlantParams

DT = 0.01


def test_defaults_are_the_feasible_bound_and_the_env_effort_ratio():
    c = BenchmarkCost()
    assert c.error_ref == PlantParams().error_bound
    assert c.termination_error == PlantParams().error_bound
    assert c.termination_rate == pytest.approx(1.0 + 2 * 0.01)


@pytest.mark.parametrize(
    "kwargs, field",
    [({"effort_weight": -1.0}, "effort_weight"), ({"horizon": 0.0}, "horizon"),
     ({"error_ref": float("nan")}, "error_ref"), ({"termination_error": -1.0}, "termination_error"),
     ({"horizon": "3"}, "horizon")],
)
def test_invalid_values_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        BenchmarkCost(**kwargs)


def test_horizon_must_be_whole_periods():
    with pytest.raises(ValueError, match="horizon"):
        BenchmarkCost(horizon=0.105).steps(DT)


def test_constant_episode_matches_the_integral_in_closed_form():
    # x̃1 constant and u constant: J = T (e²/e_ref² + ρ (u1² + u2²)) exactly.
    c = BenchmarkCost(horizon=0.5)
    e, u = 0.07, np.array([0.3, 0.6])
    states = np.zeros((51, 6))
    states[:, 0] = e
    J = c.evaluate(states, np.tile(u, (50, 1)), DT)
    assert J == pytest.approx(0.5 * (e**2 / c.error_ref**2 + 0.01 * (u**2).sum()), rel=1e-12)


def test_linear_error_is_integrated_by_the_trapezoid_rule():
    # x̃1(t) = a t sampled: the trapezoid sum of t² over N intervals is a² h³ Σ (k² + (k+1)²)/2.
    c = BenchmarkCost(horizon=0.3, effort_weight=0.0)
    n, a = 30, 0.2
    states = np.zeros((n + 1, 6))
    states[:, 0] = a * DT * np.arange(n + 1)
    k = np.arange(n)
    expected = a**2 * DT**3 * (0.5 * (k**2 + (k + 1) ** 2)).sum() / c.error_ref**2
    assert c.evaluate(states, np.zeros((n, 2)), DT) == pytest.approx(expected, rel=1e-12)


def test_env_rollout_cost_equals_the_trapezoid_of_trajectory_ise():
    env = gym.make("AgonistAntagonist-v0")
    traj = rollout(env, SwitchedLQR(), options={"error": 0.05})
    c = BenchmarkCost()
    effort = DT * 0.01 * (traj.actions**2).sum()
    assert c.of_trajectory(traj) == pytest.approx(traj.ise() / c.error_ref**2 + effort, rel=1e-12)


def test_terminated_episode_is_charged_the_rest_of_the_horizon():
    c = BenchmarkCost(horizon=0.05)
    states = np.zeros((4, 6))
    states[:, 0] = [0.1, 0.12, 0.13, np.nan]  # terminates (diverges) on step 3
    u = np.full((3, 2), 0.5)
    J = c.evaluate(states, u, DT, terminated=True)
    first_two = sum(c.stage(states[k, 0], states[k + 1, 0], 0.5, 0.5, DT) for k in range(2))
    assert J == pytest.approx(first_two + (5 - 3 + 1) * DT * c.termination_rate, rel=1e-12)
    assert np.isfinite(J)


def test_wrong_lengths_are_refused():
    c = BenchmarkCost(horizon=0.05)
    with pytest.raises(ValueError, match="horizon"):
        c.evaluate(np.zeros((4, 6)), np.zeros((3, 2)), DT, terminated=False)


@settings(max_examples=60, deadline=None)
@given(
    t=st.integers(1, 20),
    seed=st.integers(0, 2**32 - 1),
)
def test_terminating_is_never_cheaper_than_any_feasible_continuation(t, seed):
    # Same first t - 1 steps; one episode terminates on step t, the other stays feasible with
    # arbitrary errors and excitations: the terminated one costs at least as much.
    rng = np.random.default_rng(seed)
    c = BenchmarkCost(horizon=0.2)
    n = 20
    bound = c.termination_error
    errors = rng.uniform(-bound, bound, n + 1)
    u = rng.uniform(0.0, 1.0, (n, 2))
    feasible = c.evaluate_batch(errors, u, DT)
    terminated = c.evaluate_batch(errors, u, DT, termination_step=t)
    assert terminated >= feasible - 1e-15


def test_batch_equals_single_evaluations():
    rng = np.random.default_rng(3)
    c = BenchmarkCost(horizon=0.1)
    errors = rng.uniform(-0.1, 0.1, (5, 11))
    u = rng.uniform(0, 1, (5, 10, 2))
    t = np.array([0, 1, 4, 10, 0])
    batch = c.evaluate_batch(errors, u, DT, t)
    for i in range(5):
        states = np.zeros((11, 6))
        states[:, 0] = errors[i]
        if t[i]:
            single = c.evaluate(states[: t[i] + 1], u[i, : t[i]], DT, terminated=True)
        else:
            single = c.evaluate(states, u[i], DT)
        assert batch[i] == pytest.approx(single, rel=1e-12)


def test_env_termination_feeds_the_rule():
    # A rest start near the bound with a full agonist push leaves the feasible range.
    env = gym.make("AgonistAntagonist-v0")

    class Push:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.array([0.0, 1.0], dtype=np.float32), None

    traj = rollout(env, Push(), options={"error": 0.13})
    assert traj.terminated
    c = BenchmarkCost()
    n = len(traj.actions)
    expected = c.evaluate_batch(
        np.concatenate((traj.states[:, 0], np.zeros(300 - n))),
        np.concatenate((traj.actions, np.zeros((300 - n, 2)))), DT, n)
    assert c.of_trajectory(traj) == pytest.approx(float(expected))
    assert c.of_trajectory(traj) >= (300 - n + 1) * DT * c.termination_rate
