r"""PPO in one compiled program, in the PureJaxRL style: env, rollout, GAE and update in a
single ``jax.jit``, ``vmap`` over seeds.

:func:`make_train` returns ``train(key)``; one ``lax.scan`` over the updates holds the rollout
scan (``vmap`` over the envs), the advantages and the epochs of minibatch updates, so
``jax.jit(jax.vmap(train))(keys)`` trains many seeds at once. The task and its shaping are the
settings of the stable-baselines3 PPO of ``agents/hyperparams/ppo.yml``: the policy acts on
``w ∈ [-1, 1]`` mapped onto the excitations ``(max(w, 0), max(-w, 0))``, the reward weights
are the benchmark cost's (error 1, velocity 0, effort 0.01), starts at rest within 130 mm,
and the precision shaping ``-w_abs |x̃1|/e_s + b 1[|x̃1| < 1 mm]``; observations and rewards
are normalised by running statistics (as ``VecNormalize``), and a truncated episode bootstraps
from the value of its last state (the state does not hold the time, so a truncation is not
an end of the task).

With :attr:`PPOConfig.residual` the policy is instead the switched LQR plus the actor's
centred correction, ``w = o · s + f(o) - f(0)``, on the observation as the env gives it, so
the target stays the loop's equilibrium; :attr:`PPOConfig.starts` lets episodes start moving.

The network is plain JAX (a dict of arrays), and the trained policy is exported by
:func:`export_policy` to an ``.npz`` of weights and observation statistics that
:class:`mt_gym.controllers.MLPPolicy` evaluates in numpy, without JAX.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..controllers import MLPPolicy
from ..ids import ENV_ID
from .bptt import centred, lqr_skip, mlp
from .env import make
from .starts import StartDistribution

__all__ = ["PPOConfig", "export_policy", "init_network", "make_train", "policy"]

Array = Any


@dataclass(frozen=True)
class PPOConfig:
    """Hyperparameters of :func:`make_train`."""

    total_timesteps: int = 2_000_000
    """env steps per seed"""
    num_envs: int = 64
    """envs stepped in parallel (``vmap``)"""
    num_steps: int = 64
    """steps per env and rollout"""
    update_epochs: int = 10
    """passes over each rollout"""
    num_minibatches: int = 16
    """minibatches per pass"""
    learning_rate: float = 3e-4
    """Adam's step size, annealed linearly to 0"""
    gamma: float = 0.99
    """discount"""
    gae_lambda: float = 0.95
    """GAE's λ"""
    clip_eps: float = 0.2
    """PPO's ratio clip"""
    vf_coef: float = 0.5
    """weight of the value loss"""
    ent_coef: float = 0.0
    """weight of the entropy bonus"""
    max_grad_norm: float = 0.5
    """global gradient-norm clip"""
    hidden: int = 64
    """units of each of the two tanh layers (actor and critic apart)"""
    log_std_init: float = -1.0
    """initial log standard deviation of the Gaussian on ``w``"""
    reset_error: float = 0.13
    """half-width [m] of the start error"""
    band: float = 1e-3
    """precision band δ [m]"""
    band_bonus: float = 0.05
    """reward per step inside the band"""
    abs_weight: float = 0.1
    """weight of ``|x̃1|/e_s`` in the shaping"""
    env_id: str = ENV_ID
    """the task"""
    starts: StartDistribution | None = None
    """where episodes start after the first (``None``: the env's own rest starts within
    :attr:`reset_error`); with moving starts the policy meets the states of the benchmark's
    ``random-k`` cases from the first step of an episode"""
    residual: bool = False
    """the policy corrects the switched LQR: ``w = o · s + f(o) - f(0)`` on the observation as
    the env gives it (not normalised), ``s`` the LQR's gain (:func:`mt_gym.jax.bptt.lqr_skip`)
    and ``f`` the actor; the target at rest stays an equilibrium (no offset to rest at)"""

    @property
    def num_updates(self) -> int:
        return self.total_timesteps // (self.num_envs * self.num_steps)

    @property
    def minibatch_size(self) -> int:
        return self.num_envs * self.num_steps // self.num_minibatches


# -- the network ---------------------------------------------------------------------------------


def _dense(key: Array, n_in: int, n_out: int, scale: float) -> dict[str, Array]:
    w = jax.nn.initializers.orthogonal(scale)(key, (n_in, n_out), jnp.float32)
    return {"w": w, "b": jnp.zeros(n_out, jnp.float32)}


def init_network(key: Array, n_obs: int, config: PPOConfig) -> dict[str, Any]:
    """Actor and critic, two tanh layers each, orthogonal initialisation (as SB3's)."""
    k = jax.random.split(key, 6)
    h, root2 = config.hidden, float(np.sqrt(2.0))
    return {
        "actor": [_dense(k[0], n_obs, h, root2), _dense(k[1], h, h, root2),
                  _dense(k[2], h, 1, 0.01)],
        "critic": [_dense(k[3], n_obs, h, root2), _dense(k[4], h, h, root2),
                   _dense(k[5], h, 1, 1.0)],
        "log_std": jnp.full((1,), config.log_std_init, jnp.float32),
    }


def policy(net: dict[str, Any], obs: Array, skip: Array | None = None
           ) -> tuple[Array, Array, Array]:
    """``(mean, log_std, value)`` for normalised observations; with the LQR's ``skip`` (the
    residual policy of :attr:`PPOConfig.residual`) the mean is ``o · s + f(o) - f(0)``."""
    if skip is None:
        mean = mlp(net["actor"], obs)
    else:
        mean = centred(net["actor"], obs) + (obs @ skip)[..., None]
    return mean, net["log_std"], mlp(net["critic"], obs)[..., 0]


def _log_prob(mean: Array, log_std: Array, w: Array) -> Array:
    z = (w - mean) / jnp.exp(log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


# -- running statistics (VecNormalize) ------------------------------------------------------------


def _merge(stats: tuple[Array, Array, Array], batch: Array) -> tuple[Array, Array, Array]:
    """Chan's parallel update of ``(mean, var, count)`` with a batch (rows)."""
    mean, var, count = stats
    b_mean, b_var, b_count = batch.mean(0), batch.var(0), batch.shape[0]
    delta = b_mean - mean
    total = count + b_count
    new_mean = mean + delta * b_count / total
    m2 = var * count + b_var * b_count + delta**2 * count * b_count / total
    return new_mean, m2 / total, total


def _normalise(obs: Array, stats: tuple[Array, Array, Array]) -> Array:
    return jnp.clip((obs - stats[0]) / jnp.sqrt(stats[1] + 1e-8), -10.0, 10.0).astype(jnp.float32)


# -- training --------------------------------------------------------------------------------------


def make_train(config: PPOConfig) -> Any:
    """``train(key) -> (network, obs_stats, metrics)``, a pure function to ``jit`` (and
    ``vmap`` over keys). ``metrics`` holds per update the mean episode return of the shaped
    reward (``return``) and the fraction of episodes that ended terminated (``terminated``)."""
    env, params = make(config.env_id, reset_error=config.reset_error,
                       reward_weights={"error": 1.0, "velocity": 0.0, "effort": 0.01})
    n_obs = env.observation_space(params).shape[0]
    error_scale = params.obs_scale[0]
    c = config
    skip = jnp.asarray(lqr_skip(), jnp.float32) if c.residual else None

    def normalise(obs: Array, stats: tuple[Array, Array, Array]) -> Array:
        # the residual's LQR acts on the observation itself: nothing to normalise
        return obs.astype(jnp.float32) if c.residual else _normalise(obs, stats)

    def env_step(key: Array, state: Any, w: Array) -> tuple[Any, ...]:
        u = jnp.concatenate((jnp.clip(w, 0.0, 1.0), jnp.clip(-w, 0.0, 1.0)))
        if c.starts is None:
            obs, state, reward, done, info = env.step(key, state, u, params)
        else:  # the env's auto-reset, from a start of c.starts
            k_step, k_draw, k_start = jax.random.split(key, 3)
            obs, stepped, reward, done, info = env.step_env(k_step, state, u, params)
            x0 = c.starts.sample(k_draw, 1, params.plant.max_isometric_force)[0]
            obs_start, started = env.start(k_start, x0, params)
            state = jax.tree_util.tree_map(lambda a, b: jnp.where(done, a, b), started, stepped)
            obs = jnp.where(done, obs_start, obs)
        error = jnp.abs(info["state"][0])
        reward = reward - c.abs_weight * error / error_scale + c.band_bonus * (
            (error < c.band) & ~info["terminated"])
        final = (info["state"] / params.obs_scale).astype(jnp.float32)
        return obs, state, reward.astype(jnp.float32), done, info["terminated"], \
            info["truncated"], final

    schedule = optax.linear_schedule(c.learning_rate, 0.0, c.num_updates * c.update_epochs
                                     * c.num_minibatches)
    optimiser = optax.chain(optax.clip_by_global_norm(c.max_grad_norm),
                            optax.adam(schedule, eps=1e-5))

    def train(key: Array) -> tuple[Any, Any, dict[str, Array]]:
        key, k_net, k_env = jax.random.split(key, 3)
        net = init_network(k_net, n_obs, c)
        opt_state = optimiser.init(net)
        obs, env_state = jax.vmap(env.reset, in_axes=(0, None))(
            jax.random.split(k_env, c.num_envs), params)
        obs_stats = _merge((jnp.zeros(n_obs), jnp.ones(n_obs), 1e-4), obs.astype(jnp.float64))
        ret_stats = (jnp.zeros(()), jnp.ones(()), 1e-4)
        returns = jnp.zeros(c.num_envs)
        episode_return = jnp.zeros(c.num_envs)

        def update(carry: tuple[Any, ...], _: Any) -> tuple[tuple[Any, ...], dict[str, Array]]:
            net, opt_state, env_state, obs, obs_stats, ret_stats, returns, episode_return, \
                key = carry

            def rollout_step(carry: tuple[Any, ...], _: Any) -> tuple[tuple[Any, ...], Any]:
                env_state, obs, returns, episode_return, key = carry
                key, k_act, k_env = jax.random.split(key, 3)
                x = normalise(obs, obs_stats)
                mean, log_std, value = policy(net, x, skip)
                w = mean + jnp.exp(log_std) * jax.random.normal(k_act, mean.shape, jnp.float32)
                log_prob = _log_prob(mean, log_std, w)
                obs_next, env_state, reward, done, terminated, truncated, final = jax.vmap(
                    env_step)(jax.random.split(k_env, c.num_envs), env_state, w)
                returns = returns * c.gamma + reward
                episode_return = episode_return + reward
                finished = (done, terminated, episode_return)
                episode_return = jnp.where(done, 0.0, episode_return)
                record = (obs, x, w, log_prob, value, reward, done, truncated & ~terminated,
                          normalise(final, obs_stats), returns, finished)
                returns = jnp.where(done, 0.0, returns)
                return (env_state, obs_next, returns, episode_return, key), record

            (env_state, obs_next, returns, episode_return, key), batch = jax.lax.scan(
                rollout_step, (env_state, obs, returns, episode_return, key), None,
                c.num_steps)
            raw, x, w, log_prob, value, reward, done, cut, final, ret, finished = batch
            # VecNormalize's statistics, from what this rollout saw
            obs_stats = _merge(obs_stats, raw.reshape(-1, n_obs).astype(jnp.float64))
            ret_stats = _merge(ret_stats, ret.reshape(-1, 1).astype(jnp.float64)[:, 0])
            scale = (1.0 / jnp.sqrt(ret_stats[1] + 1e-8)).astype(jnp.float32)
            reward = jnp.clip(reward * scale, -10.0, 10.0)
            # a truncated episode goes on beyond the horizon: bootstrap from its last state
            reward = reward + c.gamma * cut * policy(net, final, skip)[2]
            last_value = policy(net, normalise(obs_next, obs_stats), skip)[2]

            def gae(carry: tuple[Array, Array], step: tuple[Array, ...]
                    ) -> tuple[tuple[Array, Array], Array]:
                advantage, next_value = carry
                done_t, value_t, reward_t = step
                delta = reward_t + c.gamma * next_value * (1.0 - done_t) - value_t
                advantage = delta + c.gamma * c.gae_lambda * (1.0 - done_t) * advantage
                return (advantage, value_t), advantage

            _, advantages = jax.lax.scan(gae, (jnp.zeros_like(last_value), last_value),
                                         (done.astype(jnp.float32), value, reward),
                                         reverse=True)
            targets = advantages + value

            def epoch(carry: tuple[Any, ...], _: Any) -> tuple[tuple[Any, ...], Array]:
                net, opt_state, key = carry
                key, k_perm = jax.random.split(key)
                size = c.num_envs * c.num_steps
                perm = jax.random.permutation(k_perm, size)
                data = jax.tree_util.tree_map(
                    lambda a: a.reshape((size,) + a.shape[2:])[perm].reshape(
                        (c.num_minibatches, c.minibatch_size) + a.shape[2:]),
                    (x, w, log_prob, value, advantages, targets))

                def minibatch(carry: tuple[Any, ...], mb: tuple[Array, ...]
                              ) -> tuple[tuple[Any, ...], Array]:
                    net, opt_state = carry

                    def loss(net: dict[str, Any]) -> Array:
                        xb, wb, lp_old, v_old, adv, tgt = mb
                        mean, log_std, v = policy(net, xb, skip)
                        ratio = jnp.exp(_log_prob(mean, log_std, wb) - lp_old)
                        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                        actor = -jnp.minimum(ratio * adv, jnp.clip(
                            ratio, 1 - c.clip_eps, 1 + c.clip_eps) * adv).mean()
                        critic = 0.5 * jnp.mean((v - tgt) ** 2)
                        entropy = jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e))
                        return actor + c.vf_coef * critic - c.ent_coef * entropy

                    value_loss, grads = jax.value_and_grad(loss)(net)
                    updates, opt_state = optimiser.update(grads, opt_state, net)
                    return (optax.apply_updates(net, updates), opt_state), value_loss

                (net, opt_state), losses = jax.lax.scan(minibatch, (net, opt_state), data)
                return (net, opt_state, key), losses.mean()

            (net, opt_state, key), losses = jax.lax.scan(epoch, (net, opt_state, key), None,
                                                         c.update_epochs)
            ended, terminated, total = finished
            count = jnp.maximum(ended.sum(), 1)
            metrics = {"return": jnp.sum(jnp.where(ended, total, 0.0)) / count,
                       "terminated": jnp.sum(terminated) / count, "loss": losses.mean()}
            return (net, opt_state, env_state, obs_next, obs_stats, ret_stats, returns,
                    episode_return, key), metrics

        carry = (net, opt_state, env_state, obs, obs_stats, ret_stats, returns, episode_return,
                 key)
        carry, metrics = jax.lax.scan(update, carry, None, c.num_updates)
        return carry[0], carry[4], metrics

    return train


def export_policy(net: dict[str, Any], obs_stats: tuple[Array, Array, Array], path: str | Path,
                  control_dt: float = 0.01, residual: bool = False) -> Path:
    """Write the deterministic policy (the Gaussian's mean, clipped to [-1, 1], mapped onto the
    excitations) to an ``.npz`` that :class:`mt_gym.controllers.MLPPolicy` loads: the actor's
    layers, the observation statistics and the control period; for a ``residual`` policy
    (:attr:`PPOConfig.residual`) the LQR's gain as the skip, no normalisation, and the network
    centred (:meth:`~mt_gym.controllers.MLPPolicy.centred`) as :func:`policy` centres it."""
    layers = net["actor"]
    weights = [np.asarray(layer["w"], dtype=np.float64) for layer in layers]
    biases = [np.asarray(layer["b"], dtype=np.float64) for layer in layers]
    if not residual:
        return MLPPolicy(weights, biases, np.asarray(obs_stats[0], dtype=np.float64),
                         np.asarray(obs_stats[1], dtype=np.float64), control_dt).save(path)
    return MLPPolicy.on_observations(weights, biases, control_dt, lqr_skip()).centred().save(path)
