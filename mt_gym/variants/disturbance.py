r"""External forces on the mass: an impulse push, a step force, or white-noise forcing.

An external force ``F_ext`` [N], positive in the direction of increasing ``x1`` (so it drives
the error ``x̃1 = xd - x1`` down), enters eq. (8) as

.. math:: \dot x_2 = (x_3 - x_4 - F_v x_2 + F_{ext}) / M .

The env holds it constant over each control period, like the excitations, so it adds
``force_response · F_ext`` to the exact step (:attr:`mt_gym.plant.ExactStep.force_response`,
exact by linearity). Timing is on the control grid: the disturbance acts on every period whose
start ``t_k = k h`` satisfies ``start <= t_k < start + duration``.

=============  ================================================================================
``impulse``    a push of ``magnitude`` [N s] at the first such ``t_k``: the velocity jumps by
               ``magnitude / M`` (an ideal impulse; ``duration`` is ignored)
``step``       a constant force ``magnitude`` [N]
``noise``      band-limited white noise: an independent ``N(0, magnitude²)`` force [N] per period,
               drawn from the episode's noise generator (see :mod:`mt_gym.variants.sensing`)
=============  ================================================================================
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..checks import is_real, require_choice, require_finite, require_non_negative

__all__ = ["Disturbance", "as_disturbance"]

_KINDS = ("impulse", "step", "noise")


@dataclass(frozen=True)
class Disturbance:
    """An external force on the mass (module docstring).

    Parameters
    ----------
    kind : {"impulse", "step", "noise"}
    magnitude : float
        Impulse [N s] (either sign), force [N] (either sign), or noise standard deviation [N]
        (non-negative).
    start : float
        First instant [s] at which it acts, ``>= 0`` (rounded up to the control grid).
    duration : float
        How long it acts [s] (``step`` and ``noise``), ``> 0``; ``inf`` by default.

    Examples
    --------
    >>> push = Disturbance("impulse", magnitude=1.5, start=0.5)
    >>> push.impulse_step(0.01)
    50
    """

    kind: str
    magnitude: float
    start: float = 0.0
    duration: float = math.inf

    def __post_init__(self) -> None:
        require_choice("Disturbance.kind", self.kind, _KINDS)
        if self.kind == "noise":  # a standard deviation
            require_non_negative("Disturbance.magnitude", self.magnitude)
        else:
            require_finite("Disturbance.magnitude", self.magnitude)
        require_non_negative("Disturbance.start", self.start)
        if not (is_real(self.duration) and self.duration > 0):  # inf: to the episode's end
            raise ValueError(f"Disturbance.duration must be a number > 0 (inf for no end), "
                             f"got {self.duration!r}")

    @property
    def needs_noise(self) -> bool:
        """Whether it draws one normal number per control period."""
        return self.kind == "noise"

    def impulse_step(self, dt: float) -> int:
        """Index ``k`` of the period at whose start an impulse acts."""
        return math.ceil(self.start / dt - 1e-9)

    def force(self, steps: NDArray[np.int64], dt: float,
              normals: NDArray[np.float64] | None) -> NDArray[np.float64]:
        """Force [N] held over period ``steps`` (per sub-env) of a ``step`` or ``noise``
        disturbance, from the standard normal draws ``normals`` for ``noise``."""
        t = steps * dt
        active = (t >= self.start - 1e-9 * dt) & (t < self.start + self.duration - 1e-9 * dt)
        if self.kind == "noise":
            assert normals is not None
            return np.where(active, self.magnitude * normals, 0.0)
        return np.where(active, float(self.magnitude), 0.0)


def as_disturbance(value: Disturbance | dict[str, Any] | None) -> Disturbance | None:
    """``value`` as a :class:`Disturbance`: an instance, ``None``, or a mapping of its fields
    (``{"kind": "impulse", "magnitude": 1.5, "start": 0.5}``, the form YAML files use)."""
    if value is None or isinstance(value, Disturbance):
        return value
    if isinstance(value, Mapping):
        try:
            return Disturbance(**value)
        except TypeError as exc:
            raise ValueError(f"disturbance: {exc}") from None
    raise ValueError(f"disturbance must be a Disturbance, a mapping or None, got {value!r}")
