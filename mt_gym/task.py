r"""The regulation task of the paper: observation scaling, reward, termination, start states.

Gymnasium-free and integrator-free: the plant knows nothing of this module, the envs compose the
two. Every function is batched over leading axes so that the single env and the vector env share
it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .checks import require_non_negative, require_positive_fields
from .plant import PlantParams

__all__ = ["RewardWeights", "TerminalRegion", "TerminationLimits", "VELOCITY_SCALE", "cost_terms",
           "from_observation", "integral_squared_error", "is_terminated", "observation_bounds",
           "observation_scale", "settling_time", "to_observation", "validate_state"]

#: Velocity [m/s] that scales ``x2`` in the observation and in the reward.
VELOCITY_SCALE = 1.0


@dataclass(frozen=True)
class RewardWeights:
    r"""Weights of the per-step cost; the reward is its negative.

    .. math::

        c_k = w_e \Big(\frac{\tilde x_1}{e_s}\Big)^2 + w_v \Big(\frac{x_2}{v_s}\Big)^2
              + w_u (u_1^2 + u_2^2),

    evaluated on the state reached at the end of the step, with ``e_s`` the error scale (the
    feasible bound, 0.135 m by default) and ``v_s = 1 m/s``.

    Parameters
    ----------
    error, velocity, effort : float
        ``w_e``, ``w_v``, ``w_u`` [-], non-negative.
    """

    error: float = 1.0
    velocity: float = 0.1
    effort: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            require_non_negative(f"RewardWeights.{f.name}", getattr(self, f.name))


@dataclass(frozen=True)
class TerminationLimits:
    """Divergence limits beyond which an episode terminates (besides leaving the feasible range).

    Parameters
    ----------
    max_speed : float
        Largest ``|x2|`` [m/s].
    max_force_ratio : float
        Largest ``|F_pT| / F0M_p`` [-].
    """

    max_speed: float = 5.0
    max_force_ratio: float = 5.0

    def __post_init__(self) -> None:
        require_positive_fields(self)


def observation_scale(params: PlantParams) -> NDArray[np.float64]:
    """Per-state divisors mapping the physical state to the observation, shape (6,).

    ``(e_s [m], 1 [m/s], F0M_1 [N], F0M_2 [N], 1, 1)`` with ``e_s = max |feasible error|``, so
    that in the feasible range the scaled error lies in [-1, 1].

    Examples
    --------
    >>> observation_scale(PlantParams()).round(5).tolist()
    [0.13515, 1.0, 101.58, 101.58, 1.0, 1.0]
    """
    return np.array(
        [
            params.error_scale,
            VELOCITY_SCALE,
            params.muscle1.max_isometric_force,
            params.muscle2.max_isometric_force,
            1.0,
            1.0,
        ]
    )


def observation_bounds(limits: TerminationLimits) -> NDArray[np.float64]:
    """Upper bounds of the scaled observation; the lower bounds are their negatives except 0 for
    the activations. Twice the termination limits, so that non-terminal observations lie well
    inside and a terminal one is clipped only if it overshoots by a factor of two."""
    return np.array(
        [
            2.0,
            2.0 * limits.max_speed / VELOCITY_SCALE,
            2.0 * limits.max_force_ratio,
            2.0 * limits.max_force_ratio,
            1.0,
            1.0,
        ]
    )


def to_observation(
    state: ArrayLike, scale: NDArray[np.float64], high: NDArray[np.floating[Any]]
) -> NDArray[np.float32]:
    """Scaled float32 observation, clipped into the observation space (a no-op before
    termination); non-finite entries, which only a diverged state can hold, map to the bound."""
    low = np.where(np.arange(6) >= 4, 0.0, -high)
    obs = np.nan_to_num(np.asarray(state) / scale, nan=0.0, posinf=np.inf, neginf=-np.inf)
    return np.clip(obs, low, high).astype(np.float32)


def from_observation(obs: ArrayLike, scale: NDArray[np.float64]) -> NDArray[np.float64]:
    """Physical state recovered from an observation (exact up to float32 rounding)."""
    return np.asarray(obs, dtype=np.float64) * scale


def cost_terms(
    error: Any, velocity: Any, u1: Any, u2: Any, weights: RewardWeights, error_scale: float
) -> tuple[Any, Any, Any]:
    """``(cost_error, cost_velocity, cost_effort)`` of :class:`RewardWeights`.

    Plain arithmetic, so it takes floats (the single env) or arrays (the vector env) alike; the
    augmented assignments work in place on the fresh products of arrays (no temporaries) and
    rebind floats.
    """
    c_error = error * error
    c_error *= weights.error / error_scale**2
    c_velocity = velocity * velocity
    c_velocity *= weights.velocity / VELOCITY_SCALE**2
    c_effort = u1 * u1
    c_effort += u2 * u2
    c_effort *= weights.effort
    return c_error, c_velocity, c_effort


@dataclass(frozen=True)
class TerminalRegion:
    """The non-terminal set: feasible error range and divergence limits, precomputed.

    Attributes
    ----------
    error_low, error_high : float or ndarray
        Feasible range of ``x̃1`` [m].
    max_speed : float or ndarray
        Largest ``|x2|`` [m/s].
    max_force1, max_force2 : float or ndarray
        Largest ``|F1T|``, ``|F2T|`` [N]. Each an array of one value per sub-env in a batch of
        randomised plants (:class:`mt_gym.envs.variant_batch.VariantBatch`).
    """

    error_low: float | NDArray[np.float64]
    error_high: float | NDArray[np.float64]
    max_speed: float | NDArray[np.float64]
    max_force1: float | NDArray[np.float64]
    max_force2: float | NDArray[np.float64]

    @classmethod
    def of(cls, params: PlantParams, limits: TerminationLimits) -> TerminalRegion:
        lo, hi = params.error_range
        return cls(
            lo,
            hi,
            limits.max_speed,
            limits.max_force_ratio * params.muscle1.max_isometric_force,
            limits.max_force_ratio * params.muscle2.max_isometric_force,
        )

    def contains(self, error: Any, velocity: Any, force1: Any, force2: Any) -> Any:
        """True where the state is non-terminal; floats or arrays. A NaN fails every
        comparison, so a diverged state is never inside. The ``&=`` work in place on the fresh
        comparison of arrays and rebind booleans."""
        inside = self.error_low <= error
        inside &= error <= self.error_high
        inside &= abs(velocity) <= self.max_speed
        inside &= abs(force1) <= self.max_force1
        inside &= abs(force2) <= self.max_force2
        return inside


def is_terminated(
    state: ArrayLike, params: PlantParams, limits: TerminationLimits
) -> NDArray[np.bool_]:
    """True where the mass left its feasible range or the state diverged, batched over
    ``state`` of shape (..., 6)."""
    x = np.asarray(state, dtype=np.float64)
    inside = TerminalRegion.of(params, limits).contains(x[..., 0], x[..., 1], x[..., 2], x[..., 3])
    return ~(inside & np.all(np.isfinite(x[..., 4:]), axis=-1))


def validate_state(
    state: ArrayLike, params: PlantParams, limits: TerminationLimits
) -> NDArray[np.float64]:
    """A copy of ``state`` as float64 shape (6,), or ValueError saying what is wrong with it."""
    x = np.array(state, dtype=np.float64)
    if x.shape != (6,):
        raise ValueError(f"state must have shape (6,), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"state must be finite, got {x.tolist()}")
    if np.any(x[4:] < 0.0) or np.any(x[4:] > 1.0):
        raise ValueError(f"activations state[4:6] must lie in [0, 1], got {x[4:].tolist()}")
    if is_terminated(x, params, limits):
        raise ValueError(
            f"state {x.tolist()} is outside the non-terminal region (error range "
            f"{params.error_range} m, |velocity| <= {limits.max_speed} m/s, "
            f"|force| <= {limits.max_force_ratio} F0M)"
        )
    return x


def settling_time(times: NDArray[np.float64], error: NDArray[np.float64],
                  band: float = 1e-3) -> float:
    """First of ``times`` [s] after which ``|error| <= band`` [m] to the end (``inf`` if the
    signal ends outside the band, 0 if it never leaves it)."""
    outside = np.flatnonzero(np.abs(error) > band)
    if outside.size == 0:
        return 0.0
    if outside[-1] == len(times) - 1:
        return float("inf")
    return float(times[outside[-1] + 1])


def integral_squared_error(times: NDArray[np.float64], error: NDArray[np.float64],
                           until: float | None = None) -> float:
    """``∫ error² dt`` [m² s] by the trapezoidal rule on the samples, up to ``until`` [s]."""
    n = len(times) if until is None else int(np.searchsorted(times, until, "right"))
    return float(np.trapezoid(error[:n] ** 2, times[:n]))

