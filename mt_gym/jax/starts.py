"""Training start states drawn in JAX: at rest, and moving as the benchmark's ``random-k``
cases are drawn (:func:`mt_gym.benchmark.cases.random_states`: ``x̃1 ~ U(-e, e)``,
``x2 ~ U(-v, v)``, ``a_p ~ U(0, a)``, tendon forces near their isometric steady state
``F0M a_p (1 + U(-0.2, 0.2))``), from JAX keys: never the benchmark's own cases, which numpy
draws from its seed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

__all__ = ["StartDistribution"]

Array = Any


@dataclass(frozen=True)
class StartDistribution:
    """A share ``rest_fraction`` of the starts at rest with a uniform error in
    ``±rest_error`` [m], the others moving within ``±moving_error`` [m], ``±moving_speed``
    [m/s] and activations up to ``moving_activation``."""

    rest_fraction: float = 0.5
    rest_error: float = 0.13
    moving_error: float = 0.12
    moving_speed: float = 0.3
    moving_activation: float = 0.3

    def sample(self, key: Array, n: int, max_isometric_force: Array) -> Array:
        """``n`` physical start states, shape (n, 6), for muscles of ``max_isometric_force``
        (2,) [N]."""
        k = jax.random.split(key, 6)
        rest = jnp.zeros((n, 6)).at[:, 0].set(
            jax.random.uniform(k[0], (n,), minval=-self.rest_error, maxval=self.rest_error))
        a = jax.random.uniform(k[1], (n, 2), maxval=self.moving_activation)
        forces = max_isometric_force * a * (
            1.0 + jax.random.uniform(k[2], (n, 2), minval=-0.2, maxval=0.2))
        moving = jnp.concatenate((
            jax.random.uniform(k[3], (n, 1), minval=-self.moving_error,
                               maxval=self.moving_error),
            jax.random.uniform(k[4], (n, 1), minval=-self.moving_speed,
                               maxval=self.moving_speed),
            forces, a), axis=1)
        at_rest = jax.random.uniform(k[5], (n, 1)) < self.rest_fraction
        return jnp.where(at_rest, rest, moving)
