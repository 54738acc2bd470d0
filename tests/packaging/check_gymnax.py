"""mt_gym.jax against gymnax 1.0.1 itself, run by ``check_gymnax.sh`` in a venv of its own.

gymnax 1.0.1 pins ``gymnasium<1.4``, so it cannot share mt_gym's environment; this script runs
where it is installed, with mt_gym on the path, and checks:

1. the env has gymnax's ``Environment`` methods with their parameters (``reset``, ``step``,
   ``reset_env``, ``step_env``, ``observation_space``, ``action_space``, ``default_params``,
   ``name``, ``num_actions``, ``discount``, ``get_obs``), and its spaces ``gymnax.spaces.Box``'s
   attributes;
2. a subclass of ``gymnax.environments.environment.Environment`` whose ``step_env`` and
   ``reset_env`` are the env's (``terminated`` from its ``info``) steps as the env does, under
   gymnax's own ``step`` (its auto-reset and key split), ``jit`` and ``vmap``;
3. gymnax's ``LogWrapper`` and ``FlattenObservationWrapper`` run on
   ``mt_gym.jax.gymnax_compat.SixValueStep(env)`` under ``jit`` and ``vmap``, with the env's
   rewards, flags and observations, and log its episodes; gymnax's ``LegacyStepAPIWrapper``
   over it gives back the env's own five-value step.

Flags must be equal, numbers equal to their type's round-off (each program is compiled apart).
"""

from __future__ import annotations

import inspect
import sys
from pathlib import Path

import gymnasium
import gymnax
import jax
import jax.numpy as jnp
import numpy as np
from gymnax.environments import environment, spaces
from gymnax.wrappers import FlattenObservationWrapper, LegacyStepAPIWrapper, LogWrapper

jax.config.update("jax_enable_x64", True)

import mt_gym.jax as mj  # noqa: E402
from mt_gym.jax.gymnax_compat import SixValueStep  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compiled_apart import close  # noqa: E402

STEPS, N = 40, 3
ACTION = jnp.array([1.0, 0.0])  # terminates within the window: auto-resets are exercised


def say(text: str) -> None:
    print(f"  {text}", flush=True)


def interface(env: mj.AgonistAntagonist, params: mj.EnvParams) -> None:
    for name in ("reset", "step", "reset_env", "step_env", "observation_space", "action_space",
                 "get_obs", "discount"):
        theirs = list(inspect.signature(getattr(environment.Environment, name)).parameters)
        ours = list(inspect.signature(getattr(type(env), name)).parameters)
        # gymnax's get_obs takes an optional key after params; the env's observation draws
        # nothing at observation time, so it has none
        theirs = [p for p in theirs if not (name == "get_obs" and p == "key")]
        assert ours == theirs, (name, ours, theirs)
    for name in ("default_params", "name", "num_actions"):
        assert isinstance(getattr(environment.Environment, name), property), name
        getattr(env, name)
    assert env.num_actions == 2 and env.name == "AgonistAntagonist-v0"
    for space in (env.observation_space(params), env.action_space(params)):
        box = spaces.Box(np.asarray(space.low), np.asarray(space.high), space.shape, space.dtype)
        for attr in ("low", "high", "shape", "dtype"):
            np.testing.assert_array_equal(np.asarray(getattr(space, attr)),
                                          np.asarray(getattr(box, attr)))
        x = space.sample(jax.random.key(0))
        assert x.shape == box.sample(jax.random.key(0)).shape and bool(space.contains(x))
        assert bool(box.contains(x))
    say("gymnax's Environment methods, parameters and Box attributes")


class Subclassed(environment.Environment):
    """gymnax's base class around the env's own transition (gymnax 1.0's ``step_env`` returns
    ``terminated``; the base class adds the time limit from ``state.time`` and
    ``params.max_steps_in_episode``, which the env's state and params have)."""

    def __init__(self, env: mj.AgonistAntagonist) -> None:
        self._ours = env

    @property
    def default_params(self) -> mj.EnvParams:
        return self._ours.default_params

    def step_env(self, key, state, action, params):
        obs, state, reward, _, info = self._ours.step_env(key, state, action, params)
        return obs, state, reward, info["terminated"], info

    def reset_env(self, key, params):
        return self._ours.reset_env(key, params)

    def observation_space(self, params):
        return self._ours.observation_space(params)

    def action_space(self, params):
        return self._ours.action_space(params)


def subclass(env: mj.AgonistAntagonist, params: mj.EnvParams) -> None:
    sub = Subclassed(env)
    keys = jax.random.split(jax.random.key(1), (STEPS + 1, N))
    reset = jax.vmap(sub.reset, in_axes=(0, None))
    step = jax.jit(jax.vmap(sub.step, in_axes=(0, 0, None, None)))
    ours_step = jax.jit(jax.vmap(env.step_env, in_axes=(0, 0, None, None)))
    ours_reset = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))
    obs, state = reset(keys[0], params)
    _, mine = ours_reset(keys[0], params)
    ends = 0
    for k in range(1, STEPS + 1):
        obs, state, reward, terminated, truncated, info = step(keys[k], state, ACTION, params)
        # gymnax's step: the env's step_env with the first half of its key split, and a reset
        # with the second where the episode ended
        k_step, k_reset = jax.vmap(jax.random.split, out_axes=1)(keys[k])
        o_st, s_st, r_st, d_st, i_st = ours_step(k_step, mine, ACTION, params)
        o_re, s_re = ours_reset(k_reset, params)
        close(reward, r_st)
        close(terminated, i_st["terminated"])
        close(truncated, i_st["truncated"])
        close(info["final_observation"], o_st)
        done = np.asarray(d_st)
        close(obs, np.where(done[:, None], np.asarray(o_re), np.asarray(o_st)))
        mine = jax.tree_util.tree_map(lambda a, b, d=d_st: jnp.where(
            jnp.reshape(d, (-1,) + (1,) * (jnp.ndim(a) - 1)), a, b), s_re, s_st)
        ends += int(done.sum())
    assert ends > 0
    say(f"gymnax.Environment subclass on the env's step_env: {STEPS} steps of {N} envs under "
        f"jit and vmap, {ends} auto-resets, the env's rewards, flags and observations")


def wrappers(env: mj.AgonistAntagonist, params: mj.EnvParams) -> None:
    six = SixValueStep(env)
    logged, flat, legacy = LogWrapper(six), FlattenObservationWrapper(six), \
        LegacyStepAPIWrapper(six)
    keys = jax.random.split(jax.random.key(2), (STEPS + 1, N))
    vreset = lambda e: jax.jit(jax.vmap(e.reset, in_axes=(0, None)))  # noqa: E731
    vstep = lambda e: jax.jit(jax.vmap(e.step, in_axes=(0, 0, None, None)))  # noqa: E731
    _, s_log = vreset(logged)(keys[0], params)
    _, s_flat = vreset(flat)(keys[0], params)
    _, s_leg = vreset(legacy)(keys[0], params)
    _, s_env = vreset(env)(keys[0], params)
    step_log, step_flat, step_leg, step_env = vstep(logged), vstep(flat), vstep(legacy), \
        vstep(env)
    returns = np.zeros(N)
    episodes = 0
    for k in range(1, STEPS + 1):
        o, s_env, r, d, i = step_env(keys[k], s_env, ACTION, params)
        o_l, s_log, r_l, t_l, tr_l, i_l = step_log(keys[k], s_log, ACTION, params)
        o_f, s_flat, r_f, t_f, tr_f, _ = step_flat(keys[k], s_flat, ACTION, params)
        o_g, s_leg, r_g, d_g, _ = step_leg(keys[k], s_leg, ACTION, params)
        for a in (o_l, o_f, o_g):
            close(a, o)
        for a in (r_l, r_f, r_g):
            close(a, r)
        for t, tr in ((t_l, tr_l), (t_f, tr_f)):
            close(t, i["terminated"])
            close(tr, i["truncated"])
        close(d_g, d)
        returns += np.asarray(r)
        done = np.asarray(d)
        for j in np.flatnonzero(done):  # gymnax's LogWrapper sums in float32
            assert abs(float(i_l["returned_episode_returns"][j]) - returns[j]) \
                <= 1e-5 * abs(returns[j]) + 1e-5, (k, j)
        returns[done] = 0.0
        episodes += int(done.sum())
    assert episodes > 0
    try:
        flat.observation_space(params)
        flat_space = "FlattenObservationWrapper.observation_space works"
    except AssertionError:  # it asserts isinstance(space, gymnax.environments.spaces.Box)
        flat_space = ("FlattenObservationWrapper.observation_space asserts gymnax's own Box "
                      "class (the env's Box has its interface, not its class)")
    say(f"gymnax's LogWrapper, FlattenObservationWrapper and LegacyStepAPIWrapper on "
        f"SixValueStep(env): {STEPS} steps of {N} envs under jit and vmap, {episodes} episodes "
        f"logged, the env's observations, rewards and flags; {flat_space}")


def main() -> int:
    print(f"check_gymnax: gymnax {getattr(gymnax, '__version__', '1.0.1')} with gymnasium "
          f"{gymnasium.__version__}, jax {jax.__version__}", flush=True)
    env, params = mj.make("AgonistAntagonist-v0", horizon=0.2)
    interface(env, params)
    subclass(env, params)
    wrappers(env, params)
    print("check_gymnax: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
