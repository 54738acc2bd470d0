"""``AgonistAntagonist-v0`` in JAX: the exact plant step under ``jit``, ``vmap`` and ``grad``.

Install with the ``jax`` extra (``pip install "mt_gym[jax]"``); nothing else in mt_gym imports
JAX. The env follows gymnax's interface: frozen dataclasses registered as pytrees for the
constants (:class:`EnvParams`) and the state (:class:`EnvState`), ``env.reset(key, params)``,
``env.step(key, state, action, params) -> (obs, state, reward, done, info)`` with gymnax's
auto-reset, ``env.default_params``, ``env.observation_space(params)``,
``env.action_space(params)`` and ``make(name) -> (env, params)`` like ``gymnax.make``. It does
not import gymnax: gymnax 1.0.1 requires ``gymnasium<1.4``, and mt_gym is on gymnasium 1.4, so
depending on it would downgrade the core; the interface is small enough to follow without the
package, and code written for gymnax envs (PureJaxRL's loops) runs on this env unchanged.

The plant is stepped in float64, as the numpy env is (its unstable mode, ``+19.2 1/s``,
amplifies round-off, and float32 would not reproduce the numpy env's episodes). JAX computes
in float32 unless told otherwise, and mt_gym.jax does not change that global setting for you:
enable float64 at the start of the program,

>>> import jax
>>> jax.config.update("jax_enable_x64", True)  # doctest: +SKIP

(or set ``JAX_ENABLE_X64=1``), or run mt_gym.jax inside ``with jax.enable_x64(True):``. In
float32 mode :func:`make` and every reset and step refuse to run (``RuntimeError``) rather than
compute in another precision.

Variants: every variant of the numpy env is supported through :func:`make`'s keyword
arguments (``randomization``, including a fixed mismatch, ``reference`` of every kind,
``disturbance`` of every kind, ``observation_noise``, ``observation_delay`` fixed or drawn
per episode); the reset options of the numpy env become :meth:`AgonistAntagonist.start`
(a given start state). What has no counterpart: rendering (``render_mode`` is refused).
"""

from .env import AgonistAntagonist, EnvParams, EnvState, make, registered_envs, reset_draws, step_draws
from .plant import PlantArrays, StepArrays, exact_step, plant_arrays, step_constants

__all__ = ["AgonistAntagonist", "EnvParams", "EnvState", "PlantArrays", "StepArrays",
           "exact_step", "make", "plant_arrays", "registered_envs", "reset_draws",
           "step_constants", "step_draws"]
