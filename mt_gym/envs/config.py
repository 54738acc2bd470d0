"""Validated settings shared by the single and the vector env, and the checks they apply."""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ..checks import require_finite, require_positive, require_real_array
from ..plant import PlantParams
from ..task import RewardWeights, TerminationLimits, observation_bounds, validate_state
from ..variants import VariantKwargs, Variants

__all__ = ["EnvConfig", "EnvKwargs", "REFERENCE_BOUNDS", "episode_steps"]

_RESET_OPTIONS = ("error", "state")
_T = TypeVar("_T")


@dataclass(frozen=True)
class EnvKwargs(VariantKwargs):
    """The keyword arguments of ``AgonistAntagonist-v0``, typed once: both envs, ``gym.make``
    and the ``env_kwargs`` of hyperparameter files take these (the variant ones come from
    :class:`mt_gym.variants.VariantKwargs`). The env docstring's Arguments table documents
    them."""

    params: PlantParams | None = None
    """plant parameters (default: the paper's)"""
    control_dt: float = 0.01
    """control period [s]"""
    horizon: float = 3.0
    """episode length [s], a whole number of control periods"""
    reward_weights: RewardWeights | None = None
    """weights of the reward's error, velocity and effort terms"""
    termination_limits: TerminationLimits | None = None
    """speed and force bounds of the non-terminal region"""
    reset_error: float = 0.1
    """half-width [m] of the uniform initial error"""
    render_mode: str | None = None
    """``"human"``, ``"rgb_array"`` or None"""

    @classmethod
    def of(cls, kwargs: Mapping[str, Any]) -> EnvKwargs:
        """From keyword arguments; an unknown key raises ValueError naming the valid ones."""
        unknown = sorted(set(kwargs) - set(cls.names()))
        if unknown:
            raise ValueError(f"unknown env keyword arguments {unknown}; valid: {list(cls.names())}")
        return cls(**kwargs)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Every keyword argument's name."""
        return tuple(f.name for f in fields(cls))


def episode_steps(horizon: float, control_dt: float) -> int:
    """The control periods in an episode, ``horizon / control_dt`` (both positive), or
    ValueError naming both where that is not a whole number of at least one."""
    ratio = horizon / control_dt
    if not math.isfinite(ratio):  # a subnormal period: no whole count of steps
        raise ValueError(f"control_dt={control_dt!r} s is too small for horizon={horizon!r} s")
    steps = round(ratio)
    if steps < 1 or not math.isclose(steps * control_dt, horizon, rel_tol=1e-9):
        raise ValueError(
            f"horizon={horizon!r} s must be a whole number of control periods "
            f"(control_dt={control_dt!r} s)"
        )
    return steps


@dataclass(frozen=True)
class EnvConfig:
    """Everything an env needs besides its random generator and render mode."""

    params: PlantParams
    control_dt: float
    horizon: float
    reward_weights: RewardWeights
    termination_limits: TerminationLimits
    reset_error: float

    @classmethod
    def create(cls, kwargs: EnvKwargs) -> EnvConfig:
        """Fill in defaults and validate; a bad value raises ValueError naming it."""
        params = PlantParams() if kwargs.params is None else \
            as_dataclass("params", kwargs.params, PlantParams)
        reward_weights, termination_limits = kwargs.reward_weights, kwargs.termination_limits
        if reward_weights is not None:
            reward_weights = as_dataclass("reward_weights", reward_weights, RewardWeights)
        if termination_limits is not None:
            termination_limits = as_dataclass("termination_limits", termination_limits,
                                              TerminationLimits)
        control_dt = require_positive("control_dt", kwargs.control_dt)
        horizon = require_positive("horizon", kwargs.horizon)
        reset_error = require_positive("reset_error", kwargs.reset_error)
        episode_steps(horizon, control_dt)
        if not reset_error < params.error_bound:
            raise ValueError(
                f"reset_error={reset_error!r} m must be smaller than the feasible error bound "
                f"{params.error_bound!r} m"
            )
        return cls(
            params,
            float(control_dt),
            float(horizon),
            RewardWeights() if reward_weights is None else reward_weights,
            TerminationLimits() if termination_limits is None else termination_limits,
            float(reset_error),
        )

    @property
    def max_episode_steps(self) -> int:
        return episode_steps(self.horizon, self.control_dt)

    def check_time_limit(self, max_episode_steps: Any) -> int:
        """``max_episode_steps`` if it is the horizon's number of control periods, else
        ValueError: the horizon and the time limit are one fact, so they may never disagree."""
        steps = self.max_episode_steps
        if max_episode_steps is not None and max_episode_steps != steps:
            raise ValueError(
                f"max_episode_steps={max_episode_steps!r} disagrees with horizon={self.horizon:g} s"
                f" = {steps} control periods of {self.control_dt:g} s: pass "
                f"max_episode_steps={steps} (or horizon={self.horizon:g}) to gym.make as well"
            )
        return steps

    def termination_cost(self, elapsed_steps: int | NDArray[np.int_]) -> Any:
        """Charge for terminating after ``elapsed_steps``: the error weight for each step left."""
        return self.reward_weights.error * np.maximum(self.max_episode_steps - elapsed_steps, 0)

    def initial_state(
        self, rng: np.random.Generator, options: dict[str, Any] | None
    ) -> NDArray[np.float64]:
        """Start state for ``reset``; see the env docstring's Starting State."""
        state = self.explicit_start(options)
        if state is not None:
            return state
        state = np.zeros(6)
        state[0] = rng.uniform(-self.reset_error, self.reset_error)
        return state

    def explicit_start(self, options: dict[str, Any] | None) -> NDArray[np.float64] | None:
        """The start state that ``options`` give (validated), ``None`` for the default."""
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = set(options) - set(_RESET_OPTIONS)
        if unknown:
            raise ValueError(
                f"unknown reset options {sorted(unknown)}; valid keys are {list(_RESET_OPTIONS)}"
            )
        if len(options) > 1:
            raise ValueError('give at most one of the reset options "error" and "state"')
        if "state" in options:
            state = require_real_array('options["state"]', options["state"], (6,))
            return validate_state(state, self.params, self.termination_limits)
        if "error" in options:
            error = require_finite('options["error"]', options["error"])
            state = np.array([error, 0.0, 0.0, 0.0, 0.0, 0.0])
            try:
                return validate_state(state, self.params, self.termination_limits)
            except ValueError:
                raise ValueError(
                    f'options["error"]={error!r} m must be finite and inside the feasible '
                    f"error range {self.params.error_range} m"
                ) from None
        return None

    def initial_states(self, uniforms: NDArray[np.float64], options: dict[str, Any] | None
                       ) -> NDArray[np.float64]:
        """Start states of ``k`` resets with variants, shape (6, k): :meth:`initial_state`
        with the default error made from uniform numbers ``U`` in [0, 1) of shape (k,) by
        ``Generator.uniform``'s formula ``-e + (e - -e) U``, ``e = reset_error`` (the numbers
        go unused when ``options`` give the start)."""
        state = self.explicit_start(options)
        if state is not None:
            return np.repeat(state[:, None], uniforms.shape[0], axis=1)
        r = self.reset_error
        states = np.zeros((6, uniforms.shape[0]))
        states[0] = -r + (r - -r) * uniforms
        return states

    def check_action(self, action: Any, shape: tuple[int, ...] = (2,)) -> NDArray[np.float64]:
        """``action`` as a new float64 array clipped to [0, 1], or ValueError for a wrong shape,
        NaN/Inf, or entries that are not real numbers (booleans, complex numbers, strings,
        masked arrays: ``mt_gym.checks.require_real_array``)."""
        u = require_real_array("action", action, shape)
        np.maximum(u, 0.0, out=u)
        return np.minimum(u, 1.0, out=u)


#: Bounds of the tracking variant's reference entries: ``r / e_s`` and ``ṙ / (1 m/s)``.
REFERENCE_BOUNDS = (2.0, 10.0)


def as_dataclass(name: str, value: Any, cls: type[_T]) -> _T:
    """``value`` as a ``cls``: an instance, or a mapping of its fields (nested dataclass fields
    as mappings too), the form YAML files and ``dataclasses.asdict`` (an env spec's JSON) give.

    Raises ValueError naming ``name`` and the field for an unknown field or a wrong type."""
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a {cls.__name__} or a mapping of its fields, "
                         f"got {type(value).__name__}")
    hints = typing.get_type_hints(cls)
    init_fields = {f.name for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for key, item in value.items():
        if key not in init_fields:
            raise ValueError(f"{name}: unknown field {key!r}; valid: {sorted(init_fields)}")
        hint = hints.get(key)
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            item = as_dataclass(f"{name}.{key}", item, hint)
        kwargs[key] = item
    return cls(**kwargs)


def single_spaces(config: EnvConfig, tracking: bool = False,
                  ) -> tuple[spaces.Box[np.float32], spaces.Box[np.float32]]:
    """Observation and action space of one env (or sub-env) with ``config``; ``tracking`` adds
    the reference offset and rate to the observation."""
    high = observation_bounds(config.termination_limits)
    low = np.where(np.arange(6) >= 4, 0.0, -high)
    if tracking:
        high = np.concatenate((high, REFERENCE_BOUNDS))
        low = np.concatenate((low, np.negative(REFERENCE_BOUNDS)))
    observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
    return observation_space, spaces.Box(0.0, 1.0, (2,), dtype=np.float32)


def generator_from_state(state: Any) -> np.random.Generator:
    """A numpy generator in the bit-generator ``state`` (an env's ``get_state`` stores its
    generators so)."""
    rng = np.random.default_rng()
    rng.bit_generator.state = state
    return rng


def env_settings(kwargs: Mapping[str, Any], render_modes: list[str]
                 ) -> tuple[EnvConfig, Variants, str | None]:
    """An env's keyword arguments (:class:`EnvKwargs`), validated once, as what the env keeps:
    the task's settings, the variants (which :class:`~mt_gym.envs.columns.Columns` turns into
    the step) and the render mode, one of ``render_modes`` or None. A bad value raises
    ValueError naming it."""
    kw = EnvKwargs.of(kwargs)
    config = EnvConfig.create(kw)
    return config, Variants.create(kw), check_render_mode(kw.render_mode, render_modes)


def check_render_mode(render_mode: str | None, allowed: list[str]) -> str | None:
    """``render_mode`` if it is one of ``allowed`` or None, else ValueError."""
    if render_mode is not None and render_mode not in allowed:
        raise ValueError(f"render_mode must be one of {allowed} or None, got {render_mode!r}")
    return render_mode
