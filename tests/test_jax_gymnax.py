"""The JAX env under wrappers written for gymnax envs, without gymnax: PureJaxRL's five-value
wrappers on the env as it is, gymnax 1.0's six-value ones through
:class:`mt_gym.jax.gymnax_compat.SixValueStep`, and :class:`FiveValueStep` back.

The wrappers below are written here the way ``purejaxrl/wrappers.py`` and
``gymnax/wrappers/purerl.py`` (gymnax 1.0.1) write theirs: the same classes, signatures, state
fields and ``jit`` of ``step``/``reset`` with ``self`` static, so that the env meets what those
files ask of it. ``tests/packaging/check_gymnax.sh`` runs gymnax 1.0.1's own wrappers on it.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any

import numpy as np
import pytest

jax = pytest.importorskip("jax")
import jax.numpy as jnp  # noqa: E402

from mt_gym.jax import make  # noqa: E402
from mt_gym.jax.gymnax_compat import FiveValueStep, SixValueStep  # noqa: E402

from .packaging.compiled_apart import close  # noqa: E402


@pytest.fixture(autouse=True)
def _float64():
    with jax.enable_x64(True):
        yield


def _struct(cls: type) -> type:
    """``flax.struct.dataclass`` without flax: a frozen dataclass registered as a pytree."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    jax.tree_util.register_pytree_node(
        cls, lambda s: ([getattr(s, n) for n in names], None), lambda _, xs: cls(*xs))
    return cls


# -- PureJaxRL's wrappers: five values ------------------------------------------------------------

class GymnaxWrapper:
    def __init__(self, env: Any) -> None:
        self._env = env

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)


class FlattenObservationWrapper(GymnaxWrapper):
    @partial(jax.jit, static_argnums=(0,))
    def reset(self, key, params=None):
        obs, state = self._env.reset(key, params)
        return jnp.reshape(obs, (-1,)), state

    @partial(jax.jit, static_argnums=(0,))
    def step(self, key, state, action, params=None):
        obs, state, reward, done, info = self._env.step(key, state, action, params)
        return jnp.reshape(obs, (-1,)), state, reward, done, info


@_struct
class LogEnvState:
    env_state: Any
    episode_returns: Any
    episode_lengths: Any
    returned_episode_returns: Any
    returned_episode_lengths: Any
    timestep: Any


class LogWrapper(GymnaxWrapper):
    @partial(jax.jit, static_argnums=(0,))
    def reset(self, key, params=None):
        obs, env_state = self._env.reset(key, params)
        return obs, LogEnvState(env_state, 0, 0, 0, 0, 0)

    @partial(jax.jit, static_argnums=(0,))
    def step(self, key, state, action, params=None):
        obs, env_state, reward, done, info = self._env.step(key, state.env_state, action, params)
        ret, length = state.episode_returns + reward, state.episode_lengths + 1
        state = LogEnvState(env_state, ret * (1 - done), length * (1 - done),
                            state.returned_episode_returns * (1 - done) + ret * done,
                            state.returned_episode_lengths * (1 - done) + length * done,
                            state.timestep + 1)
        info["returned_episode_returns"] = state.returned_episode_returns
        info["returned_episode_lengths"] = state.returned_episode_lengths
        info["timestep"] = state.timestep
        info["returned_episode"] = done
        return obs, state, reward, done, info


class ClipAction(GymnaxWrapper):
    def __init__(self, env: Any, low: float = -1.0, high: float = 1.0) -> None:
        super().__init__(env)
        self.low, self.high = low, high

    def step(self, key, state, action, params=None):
        return self._env.step(key, state, jnp.clip(action, self.low, self.high), params)


class VecEnv(GymnaxWrapper):
    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self.reset = jax.vmap(self._env.reset, in_axes=(0, None))
        self.step = jax.vmap(self._env.step, in_axes=(0, 0, 0, None))


@_struct
class NormalizeVecObsEnvState:
    mean: Any
    var: Any
    count: Any
    env_state: Any


def _update(state: Any, obs: Any) -> tuple[Any, Any, Any]:
    batch_mean, batch_var, batch_count = jnp.mean(obs, 0), jnp.var(obs, 0), obs.shape[0]
    delta, total = batch_mean - state.mean, state.count + batch_count
    m2 = (state.var * state.count + batch_var * batch_count
          + jnp.square(delta) * state.count * batch_count / total)
    return state.mean + delta * batch_count / total, m2 / total, total


class NormalizeVecObservation(GymnaxWrapper):
    def reset(self, key, params=None):
        obs, state = self._env.reset(key, params)
        state = NormalizeVecObsEnvState(jnp.zeros_like(obs), jnp.ones_like(obs), 1e-4, state)
        mean, var, count = _update(state, obs)
        return (obs - mean) / jnp.sqrt(var + 1e-8), NormalizeVecObsEnvState(
            mean, var, count, state.env_state)

    def step(self, key, state, action, params=None):
        obs, env_state, reward, done, info = self._env.step(key, state.env_state, action, params)
        mean, var, count = _update(state, obs)
        return ((obs - mean) / jnp.sqrt(var + 1e-8),
                NormalizeVecObsEnvState(mean, var, count, env_state), reward, done, info)


# -- gymnax 1.0.1's LogWrapper: six values --------------------------------------------------------

@_struct
class LogEnvState6:
    env_state: Any
    episode_returns: Any
    episode_lengths: Any
    returned_episode_returns: Any
    returned_episode_lengths: Any
    returned_episode_valid: Any


class LogWrapper6(GymnaxWrapper):
    @partial(jax.jit, static_argnames=("self",))
    def reset(self, key, params=None):
        obs, env_state = self._env.reset(key, params)
        return obs, LogEnvState6(env_state, jnp.array(0, jnp.float32), jnp.array(0, jnp.int32),
                                 jnp.array(0, jnp.float32), jnp.array(0, jnp.int32),
                                 jnp.array(False))

    @partial(jax.jit, static_argnames=("self",))
    def step(self, key, state, action, params=None):
        obs, env_state, reward, terminated, truncated, info = self._env.step(
            key, state.env_state, action, params)
        done = jnp.logical_or(terminated, truncated)
        ret, length = state.episode_returns + reward, state.episode_lengths + 1
        state = LogEnvState6(env_state, ret * (1 - done), length * (1 - done),
                             state.returned_episode_returns * (1 - done) + ret * done,
                             state.returned_episode_lengths * (1 - done) + length * done,
                             jnp.logical_or(state.returned_episode_valid, done))
        info["returned_episode_returns"] = state.returned_episode_returns
        info["returned_episode_lengths"] = state.returned_episode_lengths
        info["returned_episode"] = done
        return obs, state, reward, terminated, truncated, info


# -- the checks -----------------------------------------------------------------------------------

N_ENVS, STEPS = 3, 40
# full agonist excitation from 5 mm: the episode terminates within the window, so the
# auto-reset and the episode counters are exercised
ACTION = jnp.array([1.0, 0.0])


def _env():
    return make("AgonistAntagonist-v0", horizon=0.2)


def _reference(env, params, keys):
    """The env alone, ``vmap``-ed: per step the obs, reward, done, info's state."""
    obs, state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys[0], params)
    step = jax.jit(jax.vmap(env.step, in_axes=(0, 0, None, None)))
    out = []
    for k in range(1, STEPS + 1):
        obs, state, reward, done, info = step(keys[k], state, ACTION, params)
        out.append((np.asarray(obs), np.asarray(reward), np.asarray(done),
                    np.asarray(info["terminated"]), np.asarray(info["state"])))
    return out


def _keys():
    base = jax.random.split(jax.random.key(3), (STEPS + 1) * N_ENVS)
    return base.reshape((STEPS + 1, N_ENVS))


def test_purejaxrl_wrappers_take_the_env_as_it_is():
    """PureJaxRL's continuous-control stack (``LogWrapper(FlattenObservationWrapper(env))``,
    ``ClipAction``, ``VecEnv``, ``NormalizeVecObservation``) on the env, stepped in a
    ``lax.scan`` as PureJaxRL's loop does: rewards, dones and states are the env's own, the
    observations its own normalised by the running statistics, and the logged episode returns
    and lengths those of the episodes the env ended."""
    env, params = _env()
    stacked = NormalizeVecObservation(VecEnv(ClipAction(
        LogWrapper(FlattenObservationWrapper(env)), low=0.0, high=1.0)))
    keys = _keys()
    obs, state = stacked.reset(keys[0], params)

    def body(state, key):
        obs, state, reward, done, info = stacked.step(key, state, jnp.tile(ACTION * 2.0, (N_ENVS, 1)),
                                                      params)
        return state, (obs, reward, done, info, state.mean, state.var)

    _, (obs, reward, done, info, mean, var) = jax.jit(
        lambda s, k: jax.lax.scan(body, s, k))(state, keys[1:])
    ref = _reference(env, params, keys)
    ref_obs, ref_reward, ref_done, ref_term, ref_x = (np.stack(a) for a in zip(*ref, strict=True))
    assert ref_done.any() and ref_term.any()  # episodes end in the window
    close(reward, ref_reward)
    close(done, ref_done)
    close(info["state"], ref_x)
    np.testing.assert_allclose(np.asarray(obs), (ref_obs - np.asarray(mean))
                               / np.sqrt(np.asarray(var) + 1e-8), rtol=1e-5, atol=1e-5)
    # the episode counters: the return and length of each episode the env ended
    for i in range(N_ENVS):
        ends = np.flatnonzero(ref_done[:, i])
        starts = np.concatenate(([0], ends[:-1] + 1))
        for s, e in zip(starts, ends, strict=True):
            assert int(info["returned_episode_lengths"][e, i]) == e - s + 1
            assert float(info["returned_episode_returns"][e, i]) == pytest.approx(
                float(ref_reward[s:e + 1, i].sum()), rel=1e-12)
    assert np.asarray(info["returned_episode"]).tolist() == ref_done.tolist()


def test_six_value_step_feeds_gymnax_1_wrappers_and_five_value_step_undoes_it():
    """``SixValueStep``: terminated and truncated as the env's info states them, the rest the
    env's step; gymnax 1.0.1's ``LogWrapper`` over it logs the env's episodes;
    ``FiveValueStep(SixValueStep(env))`` is the env's step; ``final_observation`` is the
    observation before the auto-reset."""
    env, params = _env()
    six = SixValueStep(env)
    logged = LogWrapper6(six)
    five = FiveValueStep(six)
    keys = _keys()[:, 0]
    _, s_env = env.reset(keys[0], params)
    _, s_log = logged.reset(keys[0], params)
    _, s_five = five.reset(keys[0], params)
    assert six.num_actions == 2 and six.name == env.name
    assert six.observation_space(params).shape == env.observation_space(params).shape
    step_env, step_five, step_only = jax.jit(env.step), jax.jit(five.step), jax.jit(env.step_env)
    ended = 0
    for k in range(1, STEPS + 1):
        o_env, s_env_next, r_env, d_env, i_env = step_env(keys[k], s_env, ACTION, params)
        o6, s6, r6, term, trunc, i6 = logged.step(keys[k], s_log, ACTION, params)
        o5, s5, r5, d5, _ = step_five(keys[k], s_five, ACTION, params)
        for a, b in ((o_env, o6), (r_env, r6), (o_env, o5), (r_env, r5), (d_env, d5)):
            close(a, b)
        assert bool(term) == bool(i_env["terminated"]) and bool(trunc) == bool(i_env["truncated"])
        assert bool(jnp.logical_or(term, trunc)) == bool(d_env)
        close(i6["final_observation"], step_only(keys[k], s_env, ACTION, params)[0])
        if bool(d_env):
            ended += 1
            assert bool(s6.returned_episode_valid) and bool(i6["returned_episode"])
        jax.tree_util.tree_map(close, s6.env_state, s_env_next)
        s_env, s_log, s_five = s_env_next, s6, s5
    assert ended >= 1
