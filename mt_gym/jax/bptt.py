r"""A controller trained by gradient descent through the exact plant (backpropagation through
time over the whole 3 s episode).

The policy is a state feedback that a small network corrects,

.. math:: w = \mathrm{clip}\big(o \cdot s + f_\theta(o) - f_\theta(0),\ -1,\ 1\big), \qquad
          (u_1, u_2) = (\max(w, 0), \max(-w, 0)),

on the observation ``o = x / obs_scale``, with ``s`` started at the switched LQR's gain
(:class:`mt_gym.controllers.SwitchedLQR`) and the network's output layer at zero, so training
starts from the LQR. The network enters as ``f_θ(o) - f_θ(0)``: at the target at rest it adds
nothing, so the target stays the loop's equilibrium, as it is the LQR's, and the trained
controller has no offset to rest at (an uncentred ``f_θ(0)`` is a constant excitation, which
holds the mass off target). The loss is the mean over a batch of start states of ``log J``, with ``J``
the benchmark cost (:class:`mt_gym.BenchmarkCost`: trapezoidal error, held effort, and the
termination charge), computed by :meth:`mt_gym.jax.AgonistAntagonist.step_env` on the exact
step of eq. (14); ``log`` weighs every start alike, whatever its scale, which is what the
median of ``J / J*`` asks. The start states are drawn every iteration with JAX keys, never the
benchmark's own cases: rest starts with a uniform error within 130 mm, and moving starts from
the distribution of the benchmark's ``random-k`` cases.

The excitation clip is kept as it is, in the forward pass and in the gradient: where the
excitation saturates the gradient through it is zero (no straight-through estimate), and a
terminated episode's charge is piecewise constant in the parameters, so only its steps before
the termination pass gradient. The trained policy is exported, like the PPO's, to an ``.npz``
for the numpy :class:`mt_gym.controllers.MLPPolicy`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..controllers import MLPPolicy, SwitchedLQR
from ..controllers.lqr import DIFFERENCE_MAP
from ..cost import BenchmarkCost
from ..ids import ENV_ID
from ..task import observation_scale
from .env import make
from .starts import StartDistribution

__all__ = ["BPTTConfig", "export_controller", "lqr_skip", "make_train"]

Array = Any


@dataclass(frozen=True)
class BPTTConfig:
    """Settings of :func:`make_train`."""

    iterations: int = 500
    """gradient steps"""
    batch: int = 128
    """start states per step"""
    learning_rate: float = 3e-3
    """Adam's step size (cosine-decayed)"""
    hidden: int = 32
    """units of each of the network's two tanh layers"""
    starts: StartDistribution = StartDistribution()
    """the training's start states, drawn afresh every step (a log-uniform rest error, which
    draws small errors more often, left the 130 mm cases terminating: the termination charge
    passes no gradient, so only starts near the bound teach the policy to stay inside)"""


def lqr_skip() -> np.ndarray:
    """The switched LQR's ``w = o · s`` on observations: ``s`` (6,)."""
    lqr = SwitchedLQR()
    gain = -(DIFFERENCE_MAP.T @ lqr.gain[0])  # w = x · gain on physical states
    return observation_scale(lqr.params) * gain


def _init(key: Array, config: BPTTConfig) -> dict[str, Any]:
    k1, k2 = jax.random.split(key)
    h = config.hidden
    glorot = jax.nn.initializers.glorot_normal()
    return {"skip": jnp.asarray(lqr_skip()),
            "layers": [{"w": glorot(k1, (6, h), jnp.float64), "b": jnp.zeros(h)},
                       {"w": glorot(k2, (h, h), jnp.float64), "b": jnp.zeros(h)},
                       {"w": jnp.zeros((h, 1)), "b": jnp.zeros(1)}]}


def mlp(layers: list[dict[str, Array]], x: Array) -> Array:
    """Tanh layers and a linear output (``{"w", "b"}`` each): the network of both trainers."""
    for layer in layers[:-1]:
        x = jnp.tanh(x @ layer["w"] + layer["b"])
    return x @ layers[-1]["w"] + layers[-1]["b"]


def centred(layers: list[dict[str, Array]], x: Array) -> Array:
    """``f(x) - f(0)`` of :func:`mlp`: a correction that adds nothing at the target at rest."""
    return mlp(layers, x) - mlp(layers, jnp.zeros_like(x))


def signed_excitation(theta: dict[str, Any], obs: Array) -> Array:
    """``w`` of the module docstring for one observation (6,)."""
    return jnp.clip(centred(theta["layers"], obs)[0] + obs @ theta["skip"], -1.0, 1.0)


def make_train(config: BPTTConfig) -> tuple[Any, Any]:
    """``(train, cost)``: ``train(key) -> (theta, losses)`` to ``jit``, and
    ``cost(theta, x0) -> J`` [s] of one start state (the benchmark's cost on the JAX env)."""
    env, params = make(ENV_ID)
    benchmark = BenchmarkCost()
    dt = float(params.control_dt)
    steps = benchmark.steps(dt)
    f0 = params.plant.max_isometric_force
    c = config

    def cost(theta: dict[str, Any], x0: Array) -> Array:
        _, state = env.start(jax.random.key(0), x0, params)

        def body(carry: tuple[Any, Array], _: Any) -> tuple[tuple[Any, Array], Array]:
            state, alive = carry
            # the env's float32 observation, as the exported policy will see it
            obs = (state.x / params.obs_scale).astype(jnp.float32).astype(jnp.float64)
            w = signed_excitation(theta, obs)
            u = jnp.stack((jnp.clip(w, 0.0, 1.0), jnp.clip(-w, 0.0, 1.0)))
            _, nxt, _, _, info = env.step_env(jax.random.key(0), state, u, params)
            stage = benchmark.stage(state.x[0], nxt.x[0], u[0], u[1], dt)
            ended = info["terminated"] & alive
            # the termination step and the rest of the horizon at the termination rate
            charge = (steps - state.time) * dt * benchmark.termination_rate
            out = jnp.where(ended, charge, jnp.where(alive, stage, 0.0))
            return (nxt, alive & ~info["terminated"]), out

        _, stages = jax.lax.scan(body, (state, jnp.asarray(True)), None, length=steps)
        return jnp.sum(stages)

    def loss(theta: dict[str, Any], x0: Array) -> Array:
        return jnp.mean(jnp.log(jax.vmap(cost, in_axes=(None, 0))(theta, x0)))

    schedule = optax.cosine_decay_schedule(c.learning_rate, c.iterations)
    optimiser = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(schedule))

    def train(key: Array) -> tuple[dict[str, Any], Array]:
        key, k_init = jax.random.split(key)
        theta = _init(k_init, c)

        def iteration(carry: tuple[Any, ...], k: Array) -> tuple[tuple[Any, ...], Array]:
            theta, opt_state = carry
            value, grads = jax.value_and_grad(loss)(theta, c.starts.sample(k, c.batch, f0))
            updates, opt_state = optimiser.update(grads, opt_state, theta)
            return (optax.apply_updates(theta, updates), opt_state), value

        (theta, _), losses = jax.lax.scan(iteration, (theta, optimiser.init(theta)),
                                          jax.random.split(key, c.iterations))
        return theta, losses

    return train, cost


def export_controller(theta: dict[str, Any], path: str | Path, control_dt: float = 0.01) -> Path:
    """Write ``theta`` to an ``.npz`` that :class:`mt_gym.controllers.MLPPolicy` loads (the
    observation used as it is: mean 0, variance 1), its network centred
    (:meth:`~mt_gym.controllers.MLPPolicy.centred`) as :func:`signed_excitation` centres it."""
    layers = theta["layers"]
    policy = MLPPolicy([np.asarray(layer["w"], dtype=np.float64) for layer in layers],
                       [np.asarray(layer["b"], dtype=np.float64) for layer in layers],
                       np.zeros(6), np.full(6, 1.0 - 1e-8), control_dt,
                       np.asarray(theta["skip"], dtype=np.float64))
    return policy.centred().save(path)
