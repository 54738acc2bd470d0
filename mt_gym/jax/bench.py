"""The JAX env as a contestant of ``mt-gym bench-env`` (:mod:`mt_gym.speed`).

``N`` copies of ``AgonistAntagonist-v0`` under random excitations, as the native vector env is
measured there: one ``jax.jit`` of a ``lax.scan`` over ``vmap(env.step)`` (the auto-reset
included), keys split per step as PureJaxRL does. The compilation is timed apart; each timed
run continues from the states the last one left.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..ids import ENV_ID
from .env import EnvState, make

__all__ = ["vector_contestant"]


def vector_contestant(n_envs: int, env_steps: int, seed: int) -> tuple[Callable[[], float], float]:
    """``(timed, compile_s)``: ``timed()`` runs ``max(env_steps // n_envs, 20)`` steps of
    ``n_envs`` envs and returns env-steps/s; ``compile_s`` [s] is the compilation's time.

    The env computes in float64, set for these calls only (``jax.enable_x64``)."""
    steps = max(env_steps // n_envs, 20)
    with jax.enable_x64(True):
        env, params = make(ENV_ID)
        # 16 batches of uniform excitations, cycled, as the native env's contestant does
        actions = jnp.asarray(np.random.default_rng(seed).uniform(0, 1, (16, n_envs, 2)))

        def run(states: EnvState, key: jax.Array) -> tuple[EnvState, jax.Array]:
            def body(states: EnvState, step: tuple[jax.Array, jax.Array]) -> tuple[EnvState, None]:
                k, t = step
                _, states, _, _, _ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                    jax.random.split(k, n_envs), states, actions[t % 16], params)
                return states, None

            key, k_steps = jax.random.split(key)
            states, _ = jax.lax.scan(body, states, (jax.random.split(k_steps, steps),
                                                    jnp.arange(steps)))
            return states, key

        key = jax.random.key(seed)
        _, states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(
            jax.random.split(key, n_envs), params)
        start = time.perf_counter()
        compiled = jax.jit(run).lower(states, key).compile()
        compile_s = time.perf_counter() - start
    carry = [states, key]

    def timed() -> float:
        with jax.enable_x64(True):
            begin = time.perf_counter()
            carry[:] = jax.block_until_ready(compiled(*carry))
            return steps * n_envs / (time.perf_counter() - begin)

    return timed, compile_s
