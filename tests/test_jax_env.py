"""The JAX env (``mt_gym.jax``) against the numpy one: the exact step, whole rollouts across
autoresets with and without the variants, the gradient of a closed-loop cost against central
differences, and ``jit`` + ``vmap`` over params.

The references are the numpy plant (:class:`mt_gym.plant.ExactStep`) and the gymnasium env,
driven closed-loop by the same feedback and, where the task draws, with the JAX env's own
random numbers (its start states, the uniform numbers of its resets and its normal draws), so
that both envs must produce the same episodes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

jax = pytest.importorskip("jax")
import gymnasium as gym  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import mt_gym  # noqa: E402,F401
from mt_gym.jax import make  # noqa: E402
from mt_gym.jax import plant as jplant  # noqa: E402
from mt_gym.jax.env import reset_draws, step_draws, step_keys  # noqa: E402
from mt_gym.plant import PlantParams, exact_step  # noqa: E402
from mt_gym.task import observation_scale  # noqa: E402
from mt_gym.variants import ParameterRandomization  # noqa: E402

from .conftest import relative_deviation, stabilising_gain  # noqa: E402


@pytest.fixture(autouse=True)
def _float64():
    """Every test in float64, set for its own duration only (as a user would with
    ``jax.enable_x64``), leaving the process's JAX configuration as it was."""
    with jax.enable_x64(True):
        yield

DT = 0.01
GAIN = stabilising_gain(DT)[0]  # on w = u1 - u2, from scipy only (conftest)


def _random_states(rng: np.random.Generator, n: int, params: PlantParams) -> np.ndarray:
    f0 = params.muscle1.max_isometric_force
    return np.column_stack([rng.uniform(-0.13, 0.13, n), rng.uniform(-2, 2, n),
                            rng.uniform(0, 3 * f0, n), rng.uniform(0, 3 * f0, n),
                            rng.uniform(0, 1, n), rng.uniform(0, 1, n)])


def test_exact_step_matches_numpy_per_step_over_random_plants(rng):
    """One step from 2000 random states and excitations, on the nominal plant and on 50 drawn
    plants (constants computed inside JAX under ``vmap``), against the numpy exact step."""
    x = _random_states(rng, 2000, PlantParams())
    u = rng.uniform(0, 1, (2000, 2))
    u[:100] = rng.integers(0, 2, (100, 2))  # the corners of the excitation box
    step = jax.jit(jax.vmap(jplant.exact_step, in_axes=(None, 0, 0)))
    nominal = PlantParams()
    for constants in (jax.jit(jplant.step_constants)(jplant.plant_arrays(nominal), DT),
                      jplant.constants_from_numpy(nominal, DT)):
        got = np.asarray(step(constants, jnp.asarray(x), jnp.asarray(u)))
        assert relative_deviation(got, exact_step(nominal, DT)(x, u)) <= 1e-12
    r = ParameterRandomization()
    plants = [r.sample(nominal, rng) for _ in range(50)]
    arrays = jax.tree_util.tree_map(lambda *a: jnp.stack(a),
                                    *[jplant.plant_arrays(p) for p in plants])
    constants = jax.jit(jax.vmap(jplant.step_constants, in_axes=(0, None)))(arrays, DT)
    per_plant = jax.jit(jax.vmap(jax.vmap(jplant.exact_step, in_axes=(None, 0, 0)),
                                 in_axes=(0, None, None)))
    got = np.asarray(per_plant(constants, jnp.asarray(x[:200]), jnp.asarray(u[:200])))
    worst = max(relative_deviation(got[i], exact_step(p, DT)(x[:200], u[:200]))
                for i, p in enumerate(plants))
    assert worst <= 1e-12
    # the force response of a held unit push, against the numpy step's
    fr = np.asarray(constants.force_response)
    ref = np.array([exact_step(p, DT).force_response for p in plants])
    assert np.abs(fr - ref).max() <= 1e-12 * np.abs(ref).max()


def test_exprel_is_smooth_through_zero():
    z = jnp.array([-1e-3, -1e-6, 0.0, 1e-8, 2e-5, 0.3])
    np.testing.assert_allclose(np.asarray(jax.jit(jplant.exprel)(z)),
                               [np.expm1(v) / v if v else 1.0 for v in np.asarray(z)],
                               rtol=1e-14)
    slopes = jax.jit(jax.vmap(jax.grad(jplant.exprel)))(z)
    assert np.all(np.isfinite(np.asarray(slopes)))
    assert abs(float(slopes[2]) - 0.5) < 1e-12


def _feedback(x, episode):
    """The test's closed loop: the stabilising LQR on ``w = u1 - u2`` in even episodes, a
    constant push (terminating) in odd ones; the same formula in numpy and in JAX."""
    lib = np if isinstance(x, np.ndarray) else jnp
    w = -(x @ lib.asarray(GAIN))
    u = lib.stack([lib.clip(w, 0, 1), lib.clip(-w, 0, 1)])
    push = lib.asarray([0.9, 0.0])
    return lib.where(episode % 2 == 0, u, push)


def _jax_rollout(env, params, steps, key):
    """``steps`` auto-resetting steps of the closed loop, recording what the numpy env must
    reproduce: the state and draws of every step and reset."""
    obs0, state0 = jax.jit(env.reset)(key, params)

    def body(carry, k):
        state, episode = carry
        u = _feedback(state.x, episode)
        key_step, key_reset = step_keys(k, params)
        obs, state, reward, done, info = env.step(k, state, u, params)
        record = dict(u=u, obs=obs, reward=reward, done=done, x_next=info["state"],
                      terminated=info["terminated"], truncated=info["truncated"],
                      start=state.x, step_normals=step_draws(key_step, params),
                      reset_uniforms=reset_draws(key_reset, params)[0],
                      reset_normals=reset_draws(key_reset, params)[1])
        return (state, episode + done), record

    keys = jax.random.split(jax.random.key(1), steps)
    _, records = jax.jit(lambda s: jax.lax.scan(body, (s, 0), keys))(state0)
    return obs0, state0, {k: np.asarray(v) for k, v in records.items()}


class _Feeder:
    """Stands in for the numpy env's generators: hands out the JAX env's numbers."""

    def __init__(self):
        self.uniforms = None
        self.normals = None

    # np.random.Generator, as the env's reset uses it
    def random(self, shape):
        return np.asarray(self.uniforms, dtype=float).reshape(shape)

    def integers(self, *args, **kwargs):
        return 0

    # NormalDraws, as VariantBatch uses it
    def take(self, index=None):
        return np.asarray(self.normals, dtype=float).reshape(1, -1)

    def give_back(self, index):
        raise AssertionError("a single env never gives draws back")

    def seed(self, slot, rng):
        pass


def _compare(name, kwargs, steps=1000):
    env, params = make(name, **kwargs)
    obs0, state0, rec = _jax_rollout(env, params, steps, jax.random.key(7))
    np_env = gym.make(name, **kwargs)
    base = np_env.unwrapped
    feeder = _Feeder()
    variants = base._batch is not None
    if variants:
        base.np_random = feeder
        if base._batch._noise is not None:
            base._batch._noise = feeder
        feeder.uniforms, feeder.normals = jax.jit(reset_draws)(jax.random.key(7), params)
        obs, _ = np_env.reset()
    else:
        obs, _ = np_env.reset(options={"state": np.asarray(state0.x)})
    np.testing.assert_array_equal(obs, np.asarray(obs0))
    episode, worst_state, worst_reward, episodes = 0, 0.0, 0.0, 1
    kinds = set()
    for k in range(steps):
        u = _feedback(np.asarray(base.state), episode)
        np.testing.assert_allclose(u, rec["u"][k], rtol=1e-9, atol=1e-12)
        feeder.normals = rec["step_normals"][k]
        obs, reward, terminated, truncated, info = np_env.step(u)
        worst_state = max(worst_state, relative_deviation(rec["x_next"][k], info["state"]))
        worst_reward = max(worst_reward, abs(rec["reward"][k] - reward) / max(abs(reward), 1e-3))
        assert (terminated, truncated) == (rec["terminated"][k], rec["truncated"][k]), k
        if terminated or truncated:
            kinds.add("terminated" if terminated else "truncated")
            episode += 1
            episodes += 1
            if variants:
                feeder.uniforms, feeder.normals = rec["reset_uniforms"][k], rec["reset_normals"][k]
                obs, _ = np_env.reset()
            else:
                obs, _ = np_env.reset(options={"state": rec["start"][k]})
            np.testing.assert_allclose(base.state, rec["start"][k], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(obs, rec["obs"][k], rtol=2e-6, atol=2e-6)
    return worst_state, worst_reward, episodes, kinds


def test_rollout_with_autoresets_matches_the_numpy_env():
    worst_state, worst_reward, episodes, kinds = _compare("AgonistAntagonist-v0", {})
    assert kinds == {"terminated", "truncated"} and episodes >= 4
    assert worst_state <= 1e-10 and worst_reward <= 1e-10


@pytest.mark.parametrize(("name", "kwargs"), [
    ("AgonistAntagonistRandomized-v0",
     dict(reference={"kind": "random", "rest_fraction": 0.3}, reset_error=0.05,
          disturbance={"kind": "noise", "magnitude": 2.0}, observation_noise=0.01,
          observation_delay=[0, 3])),
    ("AgonistAntagonist-v0",
     dict(randomization=ParameterRandomization.mismatch(mass=1.5, max_isometric_force=0.8,
                                                        muscles=(1,)),
          reference={"kind": "step", "amplitude": 0.02, "time": 1.0}, reset_error=0.05,
          disturbance={"kind": "impulse", "magnitude": 0.4, "start": 0.5},
          observation_delay=2)),
    ("AgonistAntagonist-v0",
     dict(reference={"kind": "sine", "amplitude": 0.02, "frequency": 0.5, "phase": 0.3},
          reset_error=0.05, disturbance={"kind": "step", "magnitude": 3.0, "start": 1.0,
                                         "duration": 0.5},
          observation_noise=[0.01, 0.02, 0.0, 0.0, 0.01, 0.0])),
], ids=["every-variant", "mismatch-impulse-delay", "sine-step-noise"])
def test_rollout_with_variants_matches_the_numpy_env(name, kwargs):
    worst_state, worst_reward, episodes, kinds = _compare(name, kwargs)
    assert kinds == {"terminated", "truncated"} and episodes >= 4
    assert worst_state <= 1e-10 and worst_reward <= 1e-10


def _closed_loop_cost(gain, mass, x0, params, env):
    """``J`` of :class:`mt_gym.BenchmarkCost` (trapezoidal error, held effort) of the feedback
    ``w = -gain · x`` over the 3 s episode at 10 ms, on the plant of mass ``mass``."""
    params = params.with_plant(mass=mass)
    cost = mt_gym.BenchmarkCost()
    _, state = env.start(jax.random.key(0), x0, params)

    def body(state, _):
        w = -(state.x @ gain)
        u = jnp.stack([jnp.clip(w, 0, 1), jnp.clip(-w, 0, 1)])
        _, nxt, _, _, _ = env.step_env(jax.random.key(0), state, u, params)
        return nxt, cost.stage(state.x[0], nxt.x[0], u[0], u[1], DT)

    _, stages = jax.lax.scan(body, state, None, length=cost.steps(DT))
    return jnp.sum(stages)


def test_gradient_of_closed_loop_cost_matches_central_differences():
    env, params = make("AgonistAntagonist-v0")
    x0 = jnp.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    gain, mass = jnp.asarray(GAIN), jnp.asarray(3.8)
    J = jax.jit(lambda g, m: _closed_loop_cost(g, m, x0, params, env))
    grad = jax.jit(jax.grad(lambda g, m: _closed_loop_cost(g, m, x0, params, env),
                            argnums=(0, 1)))
    g_gain, g_mass = (np.asarray(g) for g in grad(gain, mass))
    # the closed loop itself against the numpy env: the same J
    from mt_gym.evaluation import rollout

    class Feedback:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            w = -(np.asarray(obs, float) * observation_scale(PlantParams())) @ GAIN
            return np.array([np.clip(w, 0, 1), np.clip(-w, 0, 1)]), None

    traj = rollout(gym.make("AgonistAntagonist-v0"), Feedback(), options={"state": np.asarray(x0)})
    assert abs(float(J(gain, mass)) - mt_gym.BenchmarkCost().of_trajectory(traj)) <= 1e-6 * float(
        J(gain, mass))
    worst = 0.0
    for i in range(6):
        h = 1e-6 * max(abs(GAIN[i]), 1.0)
        e = jnp.zeros(6).at[i].set(h)
        fd = (J(gain + e, mass) - J(gain - e, mass)) / (2 * h)
        worst = max(worst, abs(g_gain[i] - fd) / np.abs(g_gain).max())
    h = 1e-6 * 3.8
    fd = (J(gain, mass + h) - J(gain, mass - h)) / (2 * h)
    worst = max(worst, abs(g_mass - fd) / abs(fd))
    assert worst <= 1e-5


def test_jit_and_vmap_over_params_run_many_plants():
    """A sweep over masses through ``vmap`` over params equals one run per mass."""
    env, params = make("AgonistAntagonist-v0")
    masses = jnp.array([2.0, 3.8, 7.0])
    batch = jax.jit(jax.vmap(lambda m: params.with_plant(mass=m)))(masses)
    x0 = jnp.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])

    def run(p):
        _, state = env.start(jax.random.key(0), x0, p)

        def body(state, k):
            w = -(state.x @ jnp.asarray(GAIN))
            u = jnp.stack([jnp.clip(w, 0, 1), jnp.clip(-w, 0, 1)])
            _, state, reward, done, _ = env.step(k, state, u, p)
            return state, reward

        return jax.lax.scan(body, state, jax.random.split(jax.random.key(1), 50))

    final, rewards = jax.jit(jax.vmap(run))(batch)
    for i, m in enumerate(np.asarray(masses)):
        plant = dataclasses.replace(PlantParams(), mass=float(m))
        np_env = gym.make("AgonistAntagonist-v0", params=plant)
        _, _ = np_env.reset(options={"state": np.asarray(x0)})
        for k in range(50):
            x = np_env.unwrapped.state
            w = -(x @ GAIN)
            _, reward, *_ = np_env.step(np.array([np.clip(w, 0, 1), np.clip(-w, 0, 1)]))
            assert abs(reward - float(rewards[i, k])) <= 1e-10 * max(abs(reward), 1e-3)
        assert relative_deviation(np.asarray(final.x[i]), np_env.unwrapped.state) <= 1e-10


def test_make_refuses_what_the_numpy_env_refuses_and_float32():
    with pytest.raises(ValueError, match="unknown env id"):
        make("CartPole-v1")
    with pytest.raises(ValueError, match="reset_error"):
        make("AgonistAntagonist-v0", reset_error=0.2)
    with pytest.raises(ValueError, match="render_mode"):
        make("AgonistAntagonist-v0", render_mode="rgb_array")
    with jax.enable_x64(False):
        with pytest.raises(RuntimeError, match="float64"):
            make("AgonistAntagonist-v0")


def test_spaces_and_gymnax_interface():
    env, params = make("AgonistAntagonistTracking-v0")
    np_env = gym.make("AgonistAntagonistTracking-v0")
    space = env.observation_space(params)
    np.testing.assert_array_equal(np.asarray(space.low), np_env.observation_space.low)
    np.testing.assert_array_equal(np.asarray(space.high), np_env.observation_space.high)
    assert env.action_space(params).shape == (2,) and env.num_actions == 2
    obs, state = jax.jit(env.reset)(jax.random.key(3), params)
    assert bool(space.contains(obs))
    a = env.action_space(params).sample(jax.random.key(4))
    assert bool(env.action_space(params).contains(a))
    assert float(env.discount(state, params)) == 1.0
