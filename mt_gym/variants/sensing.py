"""Imperfect sensing: additive observation noise and a measurement delay, and the per-episode
stream of normal draws that noise (of the sensors or of a white-noise force) comes from.

The sensors are the six entries of the base observation (the scaled state). At every sample
``k`` the env measures ``m_k = x_k / obs_scale + σ ⊙ n_k`` with ``n_k ~ N(0, I)``, and observes
``m_{k-d}`` (``m_0`` while ``k < d``): noise in observation units, delay ``d`` in control periods.
The reference entries of the tracking variant are commands, not measurements: never noisy,
never delayed. ``info["state"]`` is always the true, current state.

Per-step randomness comes from a generator seeded once per episode from the env's
``np_random`` (one ``integers`` draw at reset, after everything else the reset draws), so a
sub-env of the vector env reproduces the single env seeded alike. Draws are taken in blocks:
``Generator.standard_normal((b, n))`` gives the same numbers as ``b`` calls of size ``n``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__: list[str] = []  # internal to the package


@dataclass(frozen=True)
class SensorModel:
    """Observation noise and delay.

    Parameters
    ----------
    noise_std : tuple of 6 floats
        ``σ`` of each sensor in observation units (the state divided by ``obs_scale``:
        0.01 is 1.35 mm of error, 0.01 m/s, 1 N of force, 0.01 of activation), ``>= 0``.
    delay : int
        ``d``, in control periods, ``>= 0``.
    """

    noise_std: tuple[float, ...] = (0.0,) * 6
    delay: int = 0

    def __post_init__(self) -> None:
        std = self.noise_std
        if not (isinstance(std, tuple) and len(std) == 6
                and all(isinstance(s, (int, float)) and math.isfinite(s) and s >= 0 for s in std)):
            raise ValueError(f"observation_noise must be 6 finite numbers >= 0 (or one), got {std!r}")
        if isinstance(self.delay, bool) or not isinstance(self.delay, (int, np.integer)) \
                or self.delay < 0:
            raise ValueError(f"observation_delay must be an integer >= 0, got {self.delay!r}")

    @classmethod
    def create(cls, noise: float | Sequence[float] = 0.0, delay: int = 0) -> SensorModel | None:
        """From the env's ``observation_noise`` (one σ for all six sensors, or six) and
        ``observation_delay``; ``None`` when both are off."""
        if isinstance(noise, (int, float)) and not isinstance(noise, bool):
            std: Any = (float(noise),) * 6
        else:
            try:
                std = tuple(float(s) for s in noise)
            except (TypeError, ValueError):
                raise ValueError(f"observation_noise must be a number or 6 numbers, "
                                 f"got {noise!r}") from None
        model = cls(std, delay)
        return model if model.noisy or model.delay else None

    @property
    def noisy(self) -> bool:
        return any(s > 0 for s in self.noise_std)


class NormalDraws:
    """Standard normal vectors of size ``width`` for ``n`` slots, each from its own generator,
    drawn in blocks of :attr:`BLOCK`."""

    BLOCK = 128

    def __init__(self, n: int, width: int) -> None:
        self.width = width
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.buffer = np.zeros((n, self.BLOCK, width))
        self.used = np.full(n, self.BLOCK, dtype=np.int64)

    def start(self, slot: int, rng: np.random.Generator) -> None:
        """Begin an episode in ``slot``: one seed drawn from the env's ``rng``."""
        self.rngs[slot] = np.random.default_rng(int(rng.integers(2**63)))
        self.used[slot] = self.BLOCK

    def take(self, index: NDArray[np.intp]) -> NDArray[np.float64]:
        """The next vector of every slot in ``index``, shape (len(index), width)."""
        for i in index[self.used[index] == self.BLOCK]:
            rng = self.rngs[i]
            assert rng is not None, "start() before take()"
            self.buffer[i] = rng.standard_normal((self.BLOCK, self.width))
            self.used[i] = 0
        draws = self.buffer[index, self.used[index]]
        self.used[index] += 1
        return draws
