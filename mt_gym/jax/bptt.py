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
median of ``J / J*`` asks. With :attr:`BPTTConfig.linear_weight` the loss also charges the
network's bend from its own linearisation at the target (:func:`nonlinearity`), on
observations drawn in a box about the target: the linear gain stays free, and the
certificate's quadratic ``V``, which comes from that linearisation, keeps decreasing along the
loop on a wider region (``mt-gym certify``). The start states are drawn every iteration with
JAX keys, never the benchmark's own cases: rest starts with a uniform error within 130 mm, and
moving starts from the distribution of the benchmark's ``random-k`` cases.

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

__all__ = ["BPTTConfig", "export_controller", "lqr_skip", "make_train", "nonlinearity"]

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
    linear_weight: float = 0.0
    """weight of the linearity penalty (:func:`nonlinearity`) added to the loss (the losses
    returned include it); 0: none, and the starts' keys are those of a run without it"""
    linear_extent: tuple[float, ...] = (0.2, 0.3, 0.6, 0.6, 0.5, 0.5)
    """half-widths, in observation units, of the box about the target where that penalty is
    sampled (activations drawn in ``[0, extent]``, the physical ones)"""
    linear_samples: int = 256
    """observations drawn in that box every step"""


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


def nonlinearity(layers: list[dict[str, Array]], obs: Array) -> Array:
    """Mean square of the correction's departure from its own linearisation at the target,
    ``f(o) - f(0) - ∂f/∂o(0) · o``, over observations ``obs`` (n, 6).

    The certificate (:mod:`mt_gym.analysis.certificate`) proves stability for the linearisation
    at the target and then grows the level set of its quadratic ``V`` as long as the nonlinear
    loop decreases ``V``. Without this penalty the trained networks' counterexamples lay a few
    millimetres off target, unsaturated, where the excitation was far from its linearisation's
    (twice it, or of the other sign): the bend, not the plant or the clip, ended the region.
    Penalising the bend near the target, never the linear gain that the small errors' cost
    asks for, keeps the linear ``V`` valid farther out.
    """
    zero = jnp.zeros(obs.shape[-1])
    gain = jax.jacfwd(lambda o: centred(layers, o)[0])(zero)
    bend = jax.vmap(lambda o: centred(layers, o)[0])(obs) - obs @ gain
    return jnp.mean(bend**2)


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

    extent = jnp.asarray(c.linear_extent)
    lower = jnp.where(jnp.arange(6) >= 4, 0.0, -extent)  # activations are non-negative

    def loss(theta: dict[str, Any], x0: Array, near: Array) -> Array:
        value = jnp.mean(jnp.log(jax.vmap(cost, in_axes=(None, 0))(theta, x0)))
        if c.linear_weight > 0.0:
            value = value + c.linear_weight * nonlinearity(theta["layers"], near)
        return value

    schedule = optax.cosine_decay_schedule(c.learning_rate, c.iterations)
    optimiser = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(schedule))

    def train(key: Array) -> tuple[dict[str, Any], Array]:
        key, k_init = jax.random.split(key)
        theta = _init(k_init, c)

        def iteration(carry: tuple[Any, ...], k: Array) -> tuple[tuple[Any, ...], Array]:
            theta, opt_state = carry
            k_starts, near = k, jnp.zeros((0, 6))
            if c.linear_weight > 0.0:  # without the penalty the starts' keys stay as they were
                k_starts, k_near = jax.random.split(k)
                near = jax.random.uniform(k_near, (c.linear_samples, 6), minval=lower,
                                          maxval=extent)
            value, grads = jax.value_and_grad(loss)(theta, c.starts.sample(k_starts, c.batch, f0),
                                                    near)
            updates, opt_state = optimiser.update(grads, opt_state, theta)
            return (optax.apply_updates(theta, updates), opt_state), value

        (theta, _), losses = jax.lax.scan(iteration, (theta, optimiser.init(theta)),
                                          jax.random.split(key, c.iterations))
        return theta, losses

    return train, cost


def export_controller(theta: dict[str, Any], path: str | Path, control_dt: float = 0.01) -> Path:
    """Write ``theta`` to an ``.npz`` that :class:`mt_gym.controllers.MLPPolicy` loads (the
    observation used as it is, :meth:`~mt_gym.controllers.MLPPolicy.on_observations`), its
    network centred (:meth:`~mt_gym.controllers.MLPPolicy.centred`) as
    :func:`signed_excitation` centres it."""
    layers = theta["layers"]
    policy = MLPPolicy.on_observations(
        [np.asarray(layer["w"], dtype=np.float64) for layer in layers],
        [np.asarray(layer["b"], dtype=np.float64) for layer in layers], control_dt,
        np.asarray(theta["skip"], dtype=np.float64))
    return policy.centred().save(path)
