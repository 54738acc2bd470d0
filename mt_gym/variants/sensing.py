"""Imperfect sensing: additive observation noise and a measurement delay, and the per-episode
stream of normal draws that noise (of the sensors or of a white-noise force) comes from.

The sensors are the six entries of the base observation (the scaled state). At every sample
``k`` the env measures ``m_k = x_k / obs_scale + σ ⊙ n_k`` with ``n_k ~ N(0, I)``, and observes
``m_{k-d}`` (``m_0`` while ``k < d``): noise in observation units, delay ``d`` in control periods,
fixed, or drawn per episode from ``{d_min, …, d_max}`` (``observation_delay: [d_min, d_max]``,
for training a policy that must cope with any delay in a range).
The reference entries of the tracking variant are commands, not measurements: never noisy,
never delayed. ``info["state"]`` is always the true, current state.

Per-step randomness comes from a noise generator of its own, seeded from the env's
``np_random`` when the env is seeded (one ``integers`` draw, before any reset's draws) and
continued across episodes, so a sub-env of the vector env reproduces the single env seeded
alike. Draws are taken in blocks: ``Generator.standard_normal((b, n))`` gives the same numbers
as ``b`` calls of size ``n``. A delay range draws each episode's delay from one uniform number
of the reset's draws (:meth:`SensorModel.delays_from`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ..checks import is_integer, is_real, require_finite, require_int
from .blocks import next_in_blocks

__all__: list[str] = ["NormalDraws", "SensorModel"]


@dataclass(frozen=True)
class SensorModel:
    """Observation noise and delay.

    Parameters
    ----------
    noise_std : tuple of 6 floats
        ``σ`` of each sensor in observation units (the state divided by ``obs_scale``:
        0.01 is 1.35 mm of error, 0.01 m/s, 1 N of force, 0.01 of activation), ``>= 0``.
    delay : int
        ``d``, in control periods, ``>= 0``; the largest delay for a range.
    min_delay : int or None
        ``d_min`` of a delay drawn per episode from ``{min_delay, …, delay}``; ``None``: the
        delay is always ``delay``.
    """

    noise_std: tuple[float, ...] = (0.0,) * 6
    delay: int = 0
    min_delay: int | None = None

    def __post_init__(self) -> None:
        std = self.noise_std
        if not (isinstance(std, tuple) and len(std) == 6
                and all(is_real(s) and math.isfinite(s) and s >= 0 for s in std)):
            raise ValueError(f"observation_noise must be 6 finite numbers >= 0 (or one), got {std!r}")
        require_int("observation_delay", self.delay, 0)
        low = self.min_delay
        if low is not None and not (is_integer(low) and 0 <= low <= self.delay):
            raise ValueError(f"observation_delay range [{low!r}, {self.delay!r}] must be two "
                             "integers 0 <= low <= high")

    @classmethod
    def create(cls, noise: float | Sequence[float] = 0.0,
               delay: int | Sequence[int] = 0) -> SensorModel | None:
        """From the env's ``observation_noise`` (one σ for all six sensors, or six) and
        ``observation_delay`` (an integer, or ``[low, high]``: drawn per episode); ``None``
        when both are off."""
        if is_real(noise):
            std: Any = (require_finite("observation_noise", noise),) * 6
        else:
            try:
                values = cast("Sequence[float]", noise)  # no number (is_real): six, or TypeError
                if isinstance(values, str) or not all(is_real(s) for s in values):
                    raise TypeError  # "000000" is no six numbers
                std = tuple(float(s) for s in values)
            except (TypeError, ValueError):
                raise ValueError(f"observation_noise must be a number or 6 numbers, "
                                 f"got {noise!r}") from None
        low = None
        if isinstance(delay, (list, tuple)):
            if len(delay) != 2:
                raise ValueError(f"observation_delay must be an integer or [low, high], "
                                 f"got {delay!r}")
            low, delay = delay
        model = cls(std, delay, low)  # type: ignore[arg-type]
        return model if model.noisy or model.delay else None

    @property
    def random_delay(self) -> bool:
        """Whether the delay is drawn per episode."""
        return self.min_delay is not None and self.min_delay < self.delay

    @property
    def draws(self) -> int:
        """Uniform numbers one episode's delay takes: one for a range, none else."""
        return 1 if self.random_delay else 0

    def delays_from(self, uniforms: NDArray[np.float64]) -> NDArray[np.int64]:
        """The delays of ``k`` episodes from uniform numbers ``U`` in [0, 1) of shape (k,),
        each ``d_min + floor((d_max - d_min + 1) U)``: every delay of the range equally likely
        (``delay`` for all when it is fixed)."""
        if not self.random_delay:
            return np.full(uniforms.shape[0], self.delay, dtype=np.int64)
        assert self.min_delay is not None
        count = self.delay - self.min_delay + 1
        offsets = np.minimum(np.floor(count * uniforms).astype(np.int64), count - 1)
        return self.min_delay + offsets

    @property
    def noisy(self) -> bool:
        return any(s > 0 for s in self.noise_std)


class NormalDraws:
    """Standard normal vectors of size ``width`` for ``n`` slots, each from its own noise
    generator (continued across episodes), drawn in blocks of :attr:`BLOCK`."""

    BLOCK = 128

    def __init__(self, n: int, width: int) -> None:
        self.width = width
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.buffer = np.zeros((n, self.BLOCK, width))
        self.used = np.full(n, self.BLOCK, dtype=np.int64)
        self._starts = np.arange(n) * self.BLOCK  # each slot's first row in the flat buffer

    def seed(self, slot: int, rng: np.random.Generator) -> None:
        """Start the noise stream of ``slot`` afresh from one ``integers`` draw of the env's
        ``rng`` (when the env is seeded)."""
        self.rngs[slot] = np.random.default_rng(int(rng.integers(2**63)))
        self.used[slot] = self.BLOCK

    def take(self, index: NDArray[np.intp] | None = None) -> NDArray[np.float64]:
        """The next vector of every slot in ``index`` (``None``: all, in order), shape
        (len(index), width)."""
        draws = next_in_blocks(self.buffer, self.used, index, self._refill, self._starts)
        if index is None:
            self.used += 1
        else:
            self.used[index] += 1
        return draws

    def _refill(self, slot: int) -> None:
        rng = self.rngs[slot]
        assert rng is not None, "seed() before take()"
        rng.standard_normal(out=self.buffer[slot])  # the numbers of size=(BLOCK, width)

    def give_back(self, index: NDArray[np.intp]) -> None:
        """Undo the last :meth:`take` of the slots ``index``: their next vectors are again the
        ones it returned (a block it refilled holds them, so the stream is as if never drawn)."""
        self.used[index] -= 1
