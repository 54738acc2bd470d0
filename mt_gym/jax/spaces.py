"""The one space the env needs, with gymnax's ``spaces.Box`` interface (``sample``, ``contains``,
``low``, ``high``, ``shape``, ``dtype``)."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

__all__ = ["Box"]


class Box:
    """A box ``low <= x <= high`` of ``shape``, as ``gymnax.environments.spaces.Box``.

    Parameters
    ----------
    low, high : float or array
        Bounds, broadcast to ``shape``.
    shape : tuple of int
    dtype : numpy dtype
    """

    def __init__(self, low: Any, high: Any, shape: tuple[int, ...], dtype: Any = jnp.float32) -> None:
        self.low = jnp.broadcast_to(jnp.asarray(low, dtype=dtype), shape)
        self.high = jnp.broadcast_to(jnp.asarray(high, dtype=dtype), shape)
        self.shape = tuple(shape)
        self.dtype = dtype

    def sample(self, rng: jax.Array) -> jax.Array:
        """A uniform draw from the box."""
        return jax.random.uniform(rng, self.shape, dtype=self.dtype, minval=self.low,
                                  maxval=self.high)

    def contains(self, x: jax.Array) -> jax.Array:
        """Whether ``x`` lies in the box (a boolean array of shape ())."""
        return jnp.logical_and(jnp.all(x >= self.low), jnp.all(x <= self.high))

    def __repr__(self) -> str:
        return f"Box(shape={self.shape}, dtype={jnp.dtype(self.dtype).name})"
