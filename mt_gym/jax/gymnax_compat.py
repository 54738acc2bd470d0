"""The two step conventions of gymnax-style code, for :class:`mt_gym.jax.AgonistAntagonist`.

The env's ``step(key, state, action, params)`` returns five values, ``(obs, state, reward, done,
info)``: gymnax's API before 1.0, which PureJaxRL's wrappers (``purejaxrl/wrappers.py``:
``GymnaxWrapper``, ``LogWrapper``, ``FlattenObservationWrapper``, ``ClipAction``,
``NormalizeVecObservation``) are written for, so they wrap the env as it is. gymnax 1.0 returns
six, ``(obs, state, reward, terminated, truncated, info)``, and its own wrappers
(``gymnax.wrappers.LogWrapper``, ``FlattenObservationWrapper``) expect those:

* :class:`SixValueStep` gives the env (or a five-value wrapper of it) gymnax 1.0's step:
  ``terminated`` and ``truncated`` from the ``info`` the env fills, which also carries
  ``final_observation`` as gymnax 1.0's does;
* :class:`FiveValueStep` is the way back (``done = terminated | truncated``), as
  ``gymnax.wrappers.LegacyStepAPIWrapper``: a six-value stack under a five-value wrapper.

Neither imports gymnax (module docstring of :mod:`mt_gym.jax`). Like gymnax's wrappers they
forward every other attribute to the env they wrap, hold no state, and are pure functions of
their arguments (``jit`` and ``vmap`` them from outside)::

    env, params = mt_gym.jax.make("AgonistAntagonist-v0")
    env = gymnax.wrappers.LogWrapper(SixValueStep(env))       # gymnax 1.0's wrappers
    env = purejaxrl.wrappers.LogWrapper(env)                  # PureJaxRL's: the env as it is

``tests/packaging/check_gymnax.sh`` runs gymnax 1.0.1's wrappers on the env this way in a
virtual environment of its own (gymnax pins ``gymnasium<1.4``).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

__all__ = ["FiveValueStep", "SixValueStep"]


class _Wrapper:
    """Forwards every attribute but ``reset`` and ``step`` to the wrapped env (gymnax's
    ``GymnaxWrapper``)."""

    def __init__(self, env: Any) -> None:
        self._env = env

    def __getattr__(self, name: str) -> Any:
        if name == "_env":  # not set yet (copy, unpickling): no recursion
            raise AttributeError(name)
        return getattr(self._env, name)

    def reset(self, key: jax.Array, params: Any = None) -> tuple[jax.Array, Any]:
        """The wrapped env's reset, unchanged."""
        return self._env.reset(key, params)


class SixValueStep(_Wrapper):
    """gymnax 1.0's ``step -> (obs, state, reward, terminated, truncated, info)`` for an env
    with the five-value step whose ``info`` holds ``terminated`` and ``truncated`` (this
    package's env, and the five-value wrappers of it, which pass its ``info`` on)."""

    def step(self, key: jax.Array, state: Any, action: jax.Array, params: Any = None
             ) -> tuple[jax.Array, Any, jax.Array, jax.Array, jax.Array, dict[str, Any]]:
        """The wrapped env's step, ``done`` split into ``terminated`` and ``truncated``."""
        obs, state, reward, _, info = self._env.step(key, state, action, params)
        return obs, state, reward, info["terminated"], info["truncated"], info


class FiveValueStep(_Wrapper):
    """The five-value ``step -> (obs, state, reward, done, info)`` of an env with gymnax 1.0's
    six, ``done = terminated | truncated`` (``info`` keeps both)."""

    def step(self, key: jax.Array, state: Any, action: jax.Array, params: Any = None
             ) -> tuple[jax.Array, Any, jax.Array, jax.Array, dict[str, Any]]:
        """The wrapped env's step, ``terminated`` and ``truncated`` joined into ``done``."""
        obs, state, reward, terminated, truncated, info = self._env.step(key, state, action,
                                                                         params)
        return obs, state, reward, jnp.logical_or(terminated, truncated), info
