"""The JAX PPO (``mt_gym.jax.ppo``): its exported policy evaluated in numpy against the JAX
network, scored by the benchmark's runner, and a tiny training run over two seeds at once
(``slow``: the one program's compilation takes tens of seconds on two CPUs)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

jax = pytest.importorskip("jax")
pytest.importorskip("optax")
import jax.numpy as jnp  # noqa: E402

from mt_gym.benchmark.cases import benchmark_cases  # noqa: E402
from mt_gym.benchmark.episodes import run_policy  # noqa: E402
from mt_gym.controllers import MLPPolicy  # noqa: E402
from mt_gym.cost import BenchmarkCost  # noqa: E402
from mt_gym.jax import bptt, ppo  # noqa: E402
from mt_gym.task import observation_scale  # noqa: E402


@pytest.fixture(autouse=True)
def _float64():
    with jax.enable_x64(True):
        yield


def _network():
    config = ppo.PPOConfig()
    net = ppo.init_network(jax.random.key(3), 6, config)
    # larger output weights than the initialisation's, so that w saturates on some inputs
    net["actor"][-1]["w"] = net["actor"][-1]["w"] * 300.0
    stats = (jnp.array([0.1, 0.0, 0.2, 0.1, 0.05, 0.02]), jnp.array([0.2, 0.5, 1.0, 2.0, 0.1, 0.1]),
             100.0)
    return net, stats


def test_exported_policy_in_numpy_equals_the_jax_network(tmp_path):
    net, stats = _network()
    path = ppo.export_policy(net, stats, tmp_path / "policy.npz")
    policy = MLPPolicy.load(path)
    obs = np.random.default_rng(0).uniform(-2, 2, (500, 6)).astype(np.float32)
    mean = np.asarray(jax.jit(lambda o: ppo.policy(net, ppo._normalise(o, stats))[0])(obs))[:, 0]
    w = np.clip(mean, -1, 1)
    assert 0 < np.mean(np.abs(w) == 1) < 1  # both saturated and interior actions compared
    u, _ = policy.predict(obs)
    np.testing.assert_allclose(u[:, 0], np.clip(w, 0, 1), atol=1e-5)
    np.testing.assert_allclose(u[:, 1], np.clip(-w, 0, 1), atol=1e-5)
    single, _ = policy.predict(obs[0])
    np.testing.assert_array_equal(single, u[0])
    assert policy.control_dt == 0.01
    # a file with an object array is refused (no pickle is ever read)
    bad = tmp_path / "bad.npz"
    np.savez(bad, w0=np.array([object()], dtype=object))
    with pytest.raises(ValueError):
        MLPPolicy.load(bad)


def test_residual_policy_exported_acts_as_the_jax_one_and_rests_at_the_target(tmp_path):
    """The residual PPO's mean ``o · s + f(o) - f(0)`` and its numpy export agree, and at the
    target at rest both give ``w = 0``: the target stays an equilibrium whatever the network."""
    net, _ = _network()
    for i, layer in enumerate(net["actor"]):  # biases off zero, so that f(0) is not 0
        layer["b"] = jax.random.normal(jax.random.key(10 + i), layer["b"].shape) * 0.3
    skip = jnp.asarray(bptt.lqr_skip())
    policy = MLPPolicy.load(ppo.export_policy(net, None, tmp_path / "r.npz", residual=True))
    obs = np.random.default_rng(2).uniform(-1, 1, (500, 6)).astype(np.float32)
    mean = np.asarray(jax.jit(lambda o: ppo.policy(net, o, skip)[0])(obs))[:, 0]
    w = np.clip(mean, -1, 1)
    assert 0 < np.mean(np.abs(w) == 1) < 1
    np.testing.assert_allclose(policy.signed_excitation(obs), w, atol=1e-5)
    assert abs(float(ppo.policy(net, jnp.zeros(6, jnp.float32), skip)[0][0])) < 1e-6
    assert abs(float(policy.signed_excitation(np.zeros((1, 6)))[0])) < 1e-15
    # uncentred, the same network rests off the target: a constant excitation at x = 0
    assert abs(float(MLPPolicy.load(ppo.export_policy(net, (np.zeros(6), np.ones(6), 1.0),
                                                      tmp_path / "u.npz")).signed_excitation(
        np.zeros((1, 6)))[0])) > 1e-3


def test_exported_policy_is_scored_by_the_benchmark_without_jax(tmp_path):
    net, stats = _network()
    path = ppo.export_policy(net, stats, tmp_path / "policy.npz")
    code = ("import sys; from mt_gym.controllers import MLPPolicy; "
            "from mt_gym.benchmark.cases import benchmark_cases; "
            "from mt_gym.benchmark.episodes import run_policy; from mt_gym.cost import BenchmarkCost; "
            f"run = run_policy('p', 'jax-ppo', MLPPolicy.load({str(path)!r}), 0.01, "
            "benchmark_cases()[:2], BenchmarkCost()); "
            "print(len(run.rows), 'jax' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["2", "False"]
    run = run_policy("p", "jax-ppo", MLPPolicy.load(path), 0.01, benchmark_cases()[:2],
                     BenchmarkCost())
    assert all(np.isfinite(r["J"]) for r in run.rows)


@pytest.mark.slow
def test_tiny_training_over_two_seeds_runs_and_exports(tmp_path):
    config = ppo.PPOConfig(total_timesteps=2 * 8 * 32, num_envs=8, num_steps=32,
                           update_epochs=2, num_minibatches=2)
    keys = jax.random.split(jax.random.key(0), 2)
    nets, stats, metrics = jax.jit(jax.vmap(ppo.make_train(config)))(keys)
    assert metrics["loss"].shape == (2, config.num_updates)
    assert np.all(np.isfinite(np.asarray(metrics["loss"])))
    # the two seeds differ
    assert not np.allclose(np.asarray(nets["actor"][0]["w"][0]), np.asarray(nets["actor"][0]["w"][1]))
    net = jax.tree_util.tree_map(lambda a: a[1], nets)
    policy = MLPPolicy.load(ppo.export_policy(net, tuple(s[1] for s in stats), tmp_path / "p.npz"))
    u, _ = policy.predict(np.zeros(6, np.float32))
    assert u.shape == (2,) and np.all((0 <= u) & (u <= 1))


def test_bptt_cost_at_its_start_is_the_switched_lqr_benchmark_cost(tmp_path):
    """Training starts from the switched LQR: its JAX cost is the numpy benchmark's J of the
    LQR, and its export acts as the LQR does."""
    from mt_gym.controllers import SwitchedLQR

    config = bptt.BPTTConfig()
    theta = bptt._init(jax.random.key(0), config)
    _, cost = bptt.make_train(config)
    cases = benchmark_cases()[:3] + benchmark_cases()[-2:]  # rest starts and moving ones
    lqr = SwitchedLQR()

    class Float64LQR:  # the JAX loop acts in float64, the LQR's predict in float32
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return lqr.excitation(np.asarray(obs, float) * observation_scale(lqr.params)), None

    reference = run_policy("lqr", "lqr", Float64LQR(), 0.01, cases, BenchmarkCost())
    J = jax.jit(jax.vmap(cost, in_axes=(None, 0)))(theta, jnp.asarray([c.state for c in cases]))
    np.testing.assert_allclose(np.asarray(J), [r["J"] for r in reference.rows], rtol=1e-9)
    policy = MLPPolicy.load(bptt.export_controller(theta, tmp_path / "bptt.npz"))
    obs = np.random.default_rng(1).uniform(-1, 1, (200, 6)) * [1, 0.3, 1, 1, 0.5, 0.5]
    obs[:, 4:] = np.abs(obs[:, 4:])
    u, _ = policy.predict(obs)
    np.testing.assert_allclose(u, lqr.predict(obs)[0], atol=1e-6)


def test_bptt_nonlinearity_is_the_bend_of_the_correction_from_its_linear_part():
    """The linearity penalty is zero at the LQR start (output layer zero) and for any linear
    gain the correction has at the target, and positive where the network bends."""
    config = bptt.BPTTConfig()
    theta = bptt._init(jax.random.key(0), config)
    obs = jax.random.uniform(jax.random.key(1), (64, 6), minval=-0.5, maxval=0.5)
    assert float(bptt.nonlinearity(theta["layers"], obs)) == 0.0
    layers = [dict(layer) for layer in theta["layers"]]
    layers[-1] = {"w": jnp.full((config.hidden, 1), 0.3), "b": jnp.ones(1)}
    bend = float(bptt.nonlinearity(layers, obs))
    assert bend > 0.0
    # tiny observations: tanh is linear there, so the bend vanishes faster than the gain term
    assert float(bptt.nonlinearity(layers, 1e-3 * obs)) < 1e-9 * bend


@pytest.mark.slow
def test_bptt_tiny_training_with_the_linearity_penalty_runs():
    config = bptt.BPTTConfig(iterations=2, batch=2, linear_weight=10.0, linear_samples=8)
    train, _ = bptt.make_train(config)
    theta, losses = jax.jit(train)(jax.random.key(0))
    assert losses.shape == (2,) and np.all(np.isfinite(np.asarray(losses)))
    assert not np.allclose(np.asarray(theta["layers"][-1]["w"]), 0.0)
