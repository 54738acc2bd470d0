r"""``AgonistAntagonist-v0`` as a functional env in the gymnax style.

``EnvParams`` holds every constant of the task (the nominal plant and its exact step's
constants, the cost weights, the termination limits, the horizon, and the variants), so that
``vmap`` over params runs many plants or conditions in one program; ``EnvState`` holds what
changes (the physical state, the step count, and the episode's plant, reference, sensor history
and disturbance where the variants need them). The task is that of
:class:`mt_gym.envs.AgonistAntagonistEnv` in a ``HorizonLimit``, step for step:

* the excitations are clipped to [0, 1] and held over the period; the plant advances by the
  exact zero-order-hold step of eq. (14) (:func:`mt_gym.jax.plant.exact_step`);
* ``reward = -(w_e (x̃1/e_s)² + w_v (x2/1 m/s)² + w_u (u1² + u2²))`` on the state at the end
  of the step, minus ``w_e`` for every step left when the step terminates;
* terminated when the mass leaves its feasible range or ``|x2| > 5 m/s`` or ``|F_pT| > 5 F0M_p``
  (:class:`mt_gym.task.TerminationLimits`); truncated after ``max_steps_in_episode`` steps,
  also on a terminating step (as ``TimeLimit``);
* the observation is the state over ``obs_scale`` in float32, clipped to the observation
  space (a no-op before termination), with the variants' sensors and reference entries.

:meth:`AgonistAntagonist.step` resets a finished episode in the same call, as gymnax's
``Environment.step`` does: it returns the new episode's first observation and state with the
finished step's reward and ``done``; ``info`` holds the finished step's true state,
``terminated``, ``truncated``, the cost terms and ``discount`` (0 on termination).

Random numbers come from the keys, in the order of the numpy env: a reset draws
:func:`reset_draws` (uniform numbers in [0, 1), used as the numpy env's
``VariantBatch`` uses its generator's: the plant's factors, the start error, the reference,
the delay; and one normal vector for the reset's sensor reading), a step :func:`step_draws` (one
normal vector: six sensor noises, then a noise force). Another draw order than numpy's
generators, the same distributions; given the same numbers, the same episodes (the tests drive
the numpy env with them).

Non-finite actions, which the numpy env refuses with ``ValueError``, cannot raise under
``jit``: they make the state NaN, and the step terminates.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import jax
import jax.numpy as jnp
import numpy as np
from typing_extensions import dataclass_transform  # typing's from 3.11; gymnasium requires it

from ..envs.config import REFERENCE_BOUNDS, EnvConfig, EnvKwargs
from ..envs.variant_batch import VariantBatch
from ..ids import ENV_ID
from ..task import VELOCITY_SCALE, observation_scale
from ..variants import Variants
from ..variants.reference import RandomReference, SineReference, StepReference
from .plant import (
    PlantArrays,
    StepArrays,
    constants_from_numpy,
    exact_step,
    plant_arrays,
    step_constants,
)
from .spaces import Box

__all__ = ["AgonistAntagonist", "EnvParams", "EnvState", "make", "registered_envs",
           "reset_draws", "step_draws", "step_keys"]

Array = Any
_T = TypeVar("_T")


@dataclass_transform(frozen_default=True)
def _pytree(meta: tuple[str, ...] = ()) -> Callable[[type[_T]], type[_T]]:
    """A frozen dataclass registered as a pytree: ``meta`` fields are static (hashable, part of
    the compiled program's key), the others leaves."""
    def wrap(cls: type[_T]) -> type[_T]:
        frozen: Any = dataclass(frozen=True)(cls)  # a dataclass now, which type[_T] does not say
        names = [f.name for f in dataclasses.fields(frozen)]
        return jax.tree_util.register_dataclass(
            frozen, data_fields=[n for n in names if n not in meta], meta_fields=list(meta))
    return wrap


def require_x64() -> None:
    """RuntimeError unless JAX computes in float64 (the plant's reference precision)."""
    if jnp.zeros(()).dtype != jnp.float64:
        raise RuntimeError(
            "mt_gym.jax computes the exact step in float64, and JAX is in float32 mode: run "
            "jax.config.update('jax_enable_x64', True) at the start of the program (or set "
            "JAX_ENABLE_X64=1), or call mt_gym.jax inside `with jax.enable_x64(True):`")


# -- the variants' parameters ------------------------------------------------------------------


@_pytree()
class RandomizationParams:
    """:class:`~mt_gym.variants.ParameterRandomization` as arrays: the factors of
    :data:`~mt_gym.variants.randomization.FACTORS` are ``fixed`` except those at ``slots``,
    ``low + width U`` (of the logarithm where ``log``) from one uniform number each."""

    fixed: Array
    slots: Array
    low: Array
    width: Array
    log: Array

    @property
    def draws(self) -> int:
        return int(self.slots.shape[-1])


@_pytree(meta=("kind", "components", "rest_draw"))
class ReferenceParams:
    """A :class:`~mt_gym.variants.Reference` as arrays: ``step`` (``amplitude`` at ``time``),
    ``sine`` (``amplitude``, ``frequency``, ``phase``) or ``random`` (``amplitude``, the
    frequency range, ``rest_fraction``, ``components`` sinusoids)."""

    amplitude: Array
    time: Array
    frequency: Array
    phase: Array
    min_frequency: Array
    max_frequency: Array
    rest_fraction: Array
    kind: str = "step"
    components: int = 0
    rest_draw: bool = False

    @property
    def draws(self) -> int:
        if self.kind != "random":
            return 0
        return 3 * self.components - 1 + int(self.rest_draw)


@_pytree(meta=("buffer", "random_delay", "noisy"))
class SensorParams:
    """Observation noise ``noise_std`` (6,) in observation units and a delay of ``delay``
    periods, or drawn per episode from ``{min_delay, …, delay}``; ``buffer`` is the largest
    delay (the history kept)."""

    noise_std: Array
    delay: Array
    min_delay: Array
    buffer: int = 0
    random_delay: bool = False
    noisy: bool = False


@_pytree(meta=("kind",))
class DisturbanceParams:
    """A :class:`~mt_gym.variants.Disturbance`: an impulse [N s] at period ``impulse_step``, or
    a step or noise force [N] over ``start <= t < start + duration``."""

    magnitude: Array
    start: Array
    duration: Array
    impulse_step: Array
    kind: str = "step"


@_pytree()
class EnvParams:
    """Every constant of the task; ``vmap`` over a batch of them runs many tasks at once.

    Attributes
    ----------
    plant : PlantArrays
        The nominal plant (the design model; it scales the observations).
    constants : StepArrays
        Its exact step's constants at ``control_dt`` (:meth:`with_plant` keeps them in step).
    obs_scale : array, shape (6,)
        :func:`mt_gym.task.observation_scale` of the nominal plant.
    control_dt : array
        ``h`` [s].
    max_steps_in_episode : array of int
        Truncation step count, ``horizon / control_dt``.
    reward_error, reward_velocity, reward_effort : array
        :class:`~mt_gym.task.RewardWeights`.
    max_speed, max_force_ratio : array
        :class:`~mt_gym.task.TerminationLimits`.
    reset_error : array
        Half-width [m] of the uniform start error.
    randomization, reference, sensor, disturbance : or None
        The variants (``None``: off).
    """

    plant: PlantArrays
    constants: StepArrays
    obs_scale: Array
    control_dt: Array
    max_steps_in_episode: Array
    reward_error: Array
    reward_velocity: Array
    reward_effort: Array
    max_speed: Array
    max_force_ratio: Array
    reset_error: Array
    randomization: RandomizationParams | None = None
    reference: ReferenceParams | None = None
    sensor: SensorParams | None = None
    disturbance: DisturbanceParams | None = None

    def with_plant(self, **fields: Array) -> EnvParams:
        """These params with the nominal plant's ``fields`` (of :class:`PlantArrays`) replaced,
        and the step's constants and observation scale derived again, in JAX: usable under
        ``jit`` and ``vmap`` (a sweep over plants). No validation: the values must be those of
        a plant that :class:`~mt_gym.plant.PlantParams` and the exact step accept."""
        plant = dataclasses.replace(self.plant, **fields)
        return dataclasses.replace(self, plant=plant,
                                   constants=step_constants(plant, self.control_dt),
                                   obs_scale=_observation_scale(plant))

    @property
    def num_draws(self) -> int:
        """Uniform numbers a reset takes (the order of :meth:`VariantBatch.draws`)."""
        return ((0 if self.randomization is None else self.randomization.draws) + 1
                + (0 if self.reference is None else self.reference.draws)
                + (1 if self.sensor is not None and self.sensor.random_delay else 0))

    @property
    def noise_width(self) -> int:
        """Normal numbers a step takes: six for noisy sensors, one for a noise force."""
        return ((6 if self.sensor is not None and self.sensor.noisy else 0)
                + (1 if self.disturbance is not None and self.disturbance.kind == "noise" else 0))


@_pytree()
class ReferenceSignal:
    """One episode's ``r(t) = s H(t - t_s) + Σ_k A_k sin(2π f_k t + φ_k)`` [m]
    (:class:`mt_gym.variants.reference.ReferenceSignal`)."""

    step_size: Array
    step_time: Array
    amplitudes: Array
    frequencies: Array
    phases: Array

    def offset_and_rate(self, t: Array) -> tuple[Array, Array]:
        """``(r(t), ṙ(t))``, the step's jump excluded from the rate."""
        angle = (2 * jnp.pi) * self.frequencies * t + self.phases
        offset = jnp.where(t >= self.step_time, self.step_size, 0.0) + jnp.sum(
            self.amplitudes * jnp.sin(angle))
        rate = jnp.sum((2 * jnp.pi) * self.frequencies * self.amplitudes * jnp.cos(angle))
        return offset, rate


@_pytree()
class EnvState:
    """What changes during an episode.

    Attributes
    ----------
    x : array, shape (6,)
        True physical state ``(x̃1 [m], x2 [m/s], F1T [N], F2T [N], a1, a2)`` (``x̃1`` to the
        moving target when tracking).
    time : array of int
        Control periods since the reset.
    constants : StepArrays or None
        The episode's plant's step constants (randomisation only).
    region : array, shape (5,), or None
        The episode's non-terminal region ``(error_low, error_high, max_speed, max_force1,
        max_force2)`` (randomisation only).
    factors : array, shape (10,), or None
        The episode's plant factors (randomisation only).
    signal : ReferenceSignal or None
        The episode's reference (tracking only).
    measurements : array, shape (buffer + 1, 6), or None
        The sensor readings, newest first (sensor variants only).
    delay : array of int or None
        The episode's delay [periods] (sensor variants only).
    disturbance : array or None
        The force [N] (impulse [N s]) of the last step (disturbance only).
    """

    x: Array
    time: Array
    constants: StepArrays | None = None
    region: Array | None = None
    factors: Array | None = None
    signal: ReferenceSignal | None = None
    measurements: Array | None = None
    delay: Array | None = None
    disturbance: Array | None = None


# -- the task functions, in JAX -----------------------------------------------------------------


def _observation_scale(plant: PlantArrays) -> Array:
    low, high = plant.error_range()
    f0 = plant.max_isometric_force
    return jnp.stack([jnp.maximum(-low, high), jnp.asarray(VELOCITY_SCALE, jnp.float64),
                      f0[0], f0[1], jnp.ones(()), jnp.ones(())])


def _region(plant: PlantArrays, params: EnvParams) -> Array:
    low, high = plant.error_range()
    f0 = plant.max_isometric_force
    return jnp.stack([low, high, jnp.asarray(params.max_speed, jnp.float64),
                      params.max_force_ratio * f0[0], params.max_force_ratio * f0[1]])


def _inside(region: Array, error: Array, velocity: Array, f1: Array, f2: Array) -> Array:
    # NaN fails every comparison: a diverged state is never inside
    return ((region[0] <= error) & (error <= region[1]) & (jnp.abs(velocity) <= region[2])
            & (jnp.abs(f1) <= region[3]) & (jnp.abs(f2) <= region[4]))


def _randomized_plant(nominal: PlantArrays, factors: Array) -> PlantArrays:
    """:meth:`ParameterRandomization.plants` for one row of factors (FACTORS order)."""
    per_muscle = factors[2:].reshape(2, 4)  # (F0M, τact, τdact, LsT) x muscle
    return dataclasses.replace(
        nominal, mass=nominal.mass * factors[0], viscosity=nominal.viscosity * factors[1],
        max_isometric_force=nominal.max_isometric_force * per_muscle[:, 0],
        activation_time=nominal.activation_time * per_muscle[:, 1],
        deactivation_time=nominal.deactivation_time * per_muscle[:, 2],
        tendon_slack_length=nominal.tendon_slack_length * per_muscle[:, 3])


def _signal(ref: ReferenceParams, uniforms: Array) -> ReferenceSignal:
    """The episode's signal from its ``ref.draws`` uniform numbers (:meth:`Reference.signals`)."""
    zero = jnp.zeros(())
    if ref.kind == "step":
        empty = jnp.zeros(0)
        return ReferenceSignal(ref.amplitude * jnp.ones(()), ref.time * jnp.ones(()),
                               empty, empty, empty)
    if ref.kind == "sine":
        one = jnp.ones(1)
        return ReferenceSignal(zero, zero, ref.amplitude * one, ref.frequency * one,
                               ref.phase * one)
    k = ref.components
    frequencies = ref.min_frequency + (ref.max_frequency - ref.min_frequency) * uniforms[:k]
    phases = (2 * jnp.pi) * uniforms[k:2 * k]
    bounds = jnp.concatenate((jnp.zeros(1), jnp.sort(uniforms[2 * k:3 * k - 1]), jnp.ones(1)))
    amplitude = ref.amplitude * jnp.ones(())
    if ref.rest_draw:
        amplitude = jnp.where(uniforms[3 * k - 1] < ref.rest_fraction, 0.0, amplitude)
    return ReferenceSignal(zero, zero, amplitude * jnp.diff(bounds), frequencies, phases)


def reset_draws(key: jax.Array, params: EnvParams) -> tuple[Array, Array]:
    """The random numbers of a reset from ``key``: ``params.num_draws`` uniforms in [0, 1)
    (order of the module docstring) and one normal vector of ``params.noise_width``."""
    uniforms = jax.random.uniform(key, (params.num_draws,), dtype=jnp.float64)
    if not params.noise_width:  # no hash spent on nothing: the draws are most of a step's work
        return uniforms, jnp.zeros(0)
    return uniforms, jax.random.normal(jax.random.fold_in(key, 1), (params.noise_width,),
                                       dtype=jnp.float64)


def step_draws(key: jax.Array, params: EnvParams) -> Array:
    """The normal vector of a step from ``key``: six sensor noises (noisy sensors), then a
    noise force's standard normal (noise disturbance)."""
    if not params.noise_width:
        return jnp.zeros(0)
    return jax.random.normal(key, (params.noise_width,), dtype=jnp.float64)


def step_keys(key: jax.Array, params: EnvParams) -> tuple[jax.Array, jax.Array]:
    """The keys of :meth:`AgonistAntagonist.step`'s own step and of its auto-reset: ``key``
    and ``fold_in(key, 1)``, or ``key`` for both where the step draws nothing (a hash saved:
    the draws are a large part of a step's work)."""
    if not params.noise_width:
        return key, key
    return key, jax.random.fold_in(key, 1)


def _measure(x: Array, normals: Array, params: EnvParams) -> Array:
    m = x / params.obs_scale
    if params.sensor is not None and params.sensor.noisy:
        m = m + params.sensor.noise_std * normals[:6]
    return m


class AgonistAntagonist:
    """The task of ``AgonistAntagonist-v0`` (module docstring) with gymnax's interface.

    ``reset(key, params) -> (obs, state)``; ``step(key, state, action, params) -> (obs, state,
    reward, done, info)`` with the auto-reset; ``params`` defaults to :attr:`default_params`.
    All methods are pure functions of their arguments (the instance holds only
    :attr:`default_params`), for ``jit``, ``vmap`` and ``grad``.

    Examples
    --------
    >>> import jax
    >>> with jax.enable_x64(True):
    ...     env, params = make("AgonistAntagonist-v0")
    ...     obs, state = env.reset(jax.random.key(0), params)
    ...     obs, state, reward, done, info = env.step(jax.random.key(1), state,
    ...                                               jax.numpy.array([0.2, 0.0]), params)
    >>> obs.shape, obs.dtype.name, int(state.time), bool(done)
    ((6,), 'float32', 1, False)
    """

    def __init__(self, params: EnvParams, name: str = ENV_ID) -> None:
        self._default_params = params
        self._name = name

    @property
    def default_params(self) -> EnvParams:
        return self._default_params

    @property
    def name(self) -> str:
        return self._name

    @property
    def num_actions(self) -> int:
        return 2

    def observation_space(self, params: EnvParams | None = None) -> Box:
        """``Box(low, high, (6,) or (8,), float32)``: the single env's bounds."""
        p = self._default_params if params is None else params
        high = np.asarray(observation_bounds_of(p))
        low = np.where(np.arange(high.size) >= 4, 0.0, -high)
        if high.size > 6:
            low[6:] = -high[6:]
        return Box(low, high, (high.size,), jnp.float32)

    def action_space(self, params: EnvParams | None = None) -> Box:
        """``Box(0, 1, (2,), float32)``: the excitations."""
        return Box(0.0, 1.0, (2,), jnp.float32)

    # -- gymnax's public pair: auto-reset on done -----------------------------------------

    def reset(self, key: jax.Array, params: EnvParams | None = None) -> tuple[Array, EnvState]:
        """A new episode: its first observation and state."""
        return self.reset_env(key, self._default_params if params is None else params)

    def step(self, key: jax.Array, state: EnvState, action: Array,
             params: EnvParams | None = None) -> tuple[Array, EnvState, Array, Array, dict]:
        """One period, and a new episode in place of one that ended (gymnax's auto-reset);
        ``info`` is :meth:`step_env`'s with ``final_observation``, the step's observation before
        the reset (as gymnax's). :class:`mt_gym.jax.gymnax_compat.SixValueStep` gives gymnax
        1.0's ``(obs, state, reward, terminated, truncated, info)``."""
        params = self._default_params if params is None else params
        key_step, key_reset = step_keys(key, params)
        obs_st, state_st, reward, done, info = self.step_env(key_step, state, action, params)
        obs_re, state_re = self.reset_env(key_reset, params)
        state = jax.tree_util.tree_map(lambda a, b: jnp.where(done, a, b), state_re, state_st)
        obs = jnp.where(done, obs_re, obs_st)
        # gymnax's key: the last observation of an episode that ended (before the reset)
        return obs, state, reward, done, {**info, "final_observation": obs_st}

    # -- the task ---------------------------------------------------------------------------

    def reset_env(self, key: jax.Array, params: EnvParams) -> tuple[Array, EnvState]:
        """A new episode from ``key``'s draws (:func:`reset_draws`), with no auto-reset."""
        return self.start(key, None, params)

    def start(self, key: jax.Array, x0: Array | None, params: EnvParams) -> tuple[Array, EnvState]:
        """:meth:`reset_env`, starting at the physical state ``x0`` (6,) if given (the numpy
        env's ``options={"state": x0}``: the reset's other draws are still made). ``x0`` is not
        validated: it must lie in the non-terminal region."""
        require_x64()
        uniforms, normals = reset_draws(key, params)
        column = 0
        constants = region = factors = signal = measurements = delay = disturbance = None
        if params.randomization is not None:
            r = params.randomization
            drawn = r.low + r.width * uniforms[:r.draws]
            factors = r.fixed.at[r.slots].set(jnp.where(r.log, jnp.exp(drawn), drawn))
            plant = _randomized_plant(params.plant, factors)
            constants = step_constants(plant, params.control_dt)
            region = _region(plant, params)
            column += r.draws
        e = params.reset_error
        x = jnp.zeros(6).at[0].set(-e + (e - -e) * uniforms[column])
        if x0 is not None:
            x = jnp.asarray(x0, dtype=jnp.float64)
        column += 1
        if params.reference is not None:
            signal = _signal(params.reference, uniforms[column:column + params.reference.draws])
            column += params.reference.draws
        if params.sensor is not None:
            s = params.sensor
            delay = jnp.asarray(s.delay)
            if s.random_delay:
                count = s.delay - s.min_delay + 1
                delay = s.min_delay + jnp.minimum(
                    jnp.floor(count * uniforms[column]).astype(delay.dtype), count - 1)
            measurements = jnp.broadcast_to(_measure(x, normals, params), (s.buffer + 1, 6))
        if params.disturbance is not None:
            disturbance = jnp.zeros(())
        state = EnvState(x, jnp.zeros((), dtype=jnp.int64), constants, region, factors, signal,
                         measurements, delay, disturbance)
        return self.get_obs(state, params), state

    def step_env(self, key: jax.Array, state: EnvState, action: Array, params: EnvParams
                 ) -> tuple[Array, EnvState, Array, Array, dict]:
        """One period with no auto-reset: ``(obs, state, reward, done, info)``."""
        require_x64()
        normals = step_draws(key, params)
        u = jnp.clip(jnp.asarray(action, dtype=jnp.float64), 0.0, 1.0)
        k = state.time
        dt = params.control_dt
        constants = params.constants if state.constants is None else state.constants
        x = state.x
        dist, value = params.disturbance, state.disturbance
        if dist is not None and dist.kind == "impulse":
            mass = params.plant.mass if state.factors is None else params.plant.mass * state.factors[0]
            value = jnp.where(k == dist.impulse_step, dist.magnitude, 0.0)
            x = x.at[1].add(value / mass)
        x = exact_step(constants, x, u)
        if dist is not None and dist.kind != "impulse":
            t = k * dt
            active = (t >= dist.start - 1e-9 * dt) & (t < dist.start + dist.duration - 1e-9 * dt)
            size = dist.magnitude * normals[-1] if dist.kind == "noise" else dist.magnitude
            value = jnp.where(active, size, 0.0)
            x = x.at[:4].add(constants.force_response * value)
        r_next = 0.0
        if state.signal is not None:
            r_now = state.signal.offset_and_rate(k * dt)[0]
            r_next = state.signal.offset_and_rate((k + 1) * dt)[0]
            x = x.at[0].add(r_next - r_now)
        region = _region(params.plant, params) if state.region is None else state.region
        terminated = ~_inside(region, x[0] - r_next, x[1], x[2], x[3])
        error_scale = params.obs_scale[0]
        c_error = x[0] * x[0] * (params.reward_error / error_scale**2)
        c_velocity = x[1] * x[1] * (params.reward_velocity / VELOCITY_SCALE**2)
        c_effort = (u[0] * u[0] + u[1] * u[1]) * params.reward_effort
        time = k + 1
        c_termination = jnp.where(
            terminated, params.reward_error * jnp.maximum(params.max_steps_in_episode - time, 0),
            0.0)
        reward = -(c_error + c_velocity + c_effort + c_termination)
        truncated = time >= params.max_steps_in_episode
        measurements = state.measurements
        if measurements is not None:
            measurements = jnp.concatenate((_measure(x, normals, params)[None], measurements[:-1]))
        state = dataclasses.replace(state, x=x, time=time, measurements=measurements,
                                    disturbance=value)
        done = terminated | truncated
        info = {"state": x, "terminated": terminated, "truncated": truncated,
                "cost_error": c_error, "cost_velocity": c_velocity, "cost_effort": c_effort,
                "cost_termination": c_termination,
                "discount": jnp.where(terminated, 0.0, 1.0)}
        return self.get_obs(state, params), state, reward, done, info

    def get_obs(self, state: EnvState, params: EnvParams) -> Array:
        """The float32 observation of ``state`` (clipped to the space)."""
        if state.measurements is None:
            obs = state.x / params.obs_scale
        else:
            obs = state.measurements[state.delay]
        high = observation_bounds_of(params)
        if state.signal is not None:
            offset, rate = state.signal.offset_and_rate(state.time * params.control_dt)
            obs = jnp.concatenate((obs, jnp.stack((offset / params.obs_scale[0],
                                                   rate / VELOCITY_SCALE))))
        low = jnp.where(jnp.arange(high.shape[0]) >= 4, 0.0, -high)
        if high.shape[0] > 6:
            low = low.at[6:].set(-high[6:])
        obs = jnp.clip(jnp.nan_to_num(obs, nan=0.0), low, high)
        return obs.astype(jnp.float32)

    def is_terminal(self, state: EnvState, params: EnvParams) -> Array:
        """Whether ``state`` is outside the non-terminal region or past the horizon."""
        r = 0.0
        if state.signal is not None:
            r = state.signal.offset_and_rate(state.time * params.control_dt)[0]
        region = _region(params.plant, params) if state.region is None else state.region
        x = state.x
        return (~_inside(region, x[0] - r, x[1], x[2], x[3])) | (
            state.time >= params.max_steps_in_episode)

    def discount(self, state: EnvState, params: EnvParams) -> Array:
        """0 where ``state`` is terminal, else 1 (gymnax's ``discount``)."""
        return jnp.where(self.is_terminal(state, params), 0.0, 1.0)


def observation_bounds_of(params: EnvParams) -> Array:
    """Upper bounds of the observation (:func:`mt_gym.task.observation_bounds`, and the
    reference entries' :data:`~mt_gym.envs.config.REFERENCE_BOUNDS` when tracking)."""
    speed, force = params.max_speed, params.max_force_ratio
    high = jnp.stack([jnp.asarray(2.0), 2.0 * speed / VELOCITY_SCALE, 2.0 * force, 2.0 * force,
                      jnp.asarray(1.0), jnp.asarray(1.0)]).astype(jnp.float64)
    if params.reference is not None:
        high = jnp.concatenate((high, jnp.asarray(REFERENCE_BOUNDS, dtype=jnp.float64)))
    return high


# -- from the numpy env's keyword arguments ------------------------------------------------------


def _f64(value: Any) -> Array:
    return jnp.asarray(value, dtype=jnp.float64)


def params_of(config: EnvConfig, variants: Variants) -> EnvParams:
    """:class:`EnvParams` of a validated numpy env configuration and its variants."""
    p = config.params
    plant = plant_arrays(p)
    w, lim = config.reward_weights, config.termination_limits
    randomization = reference = sensor = disturbance = None
    if variants.randomization is not None:
        fixed, slots, lows, widths, logs = variants.randomization._layout
        randomization = RandomizationParams(_f64(fixed), jnp.asarray(slots, dtype=jnp.int64),
                                            _f64(lows), _f64(widths), jnp.asarray(logs, bool))
    ref = variants.reference
    if ref is not None:
        zero = _f64(0.0)
        if isinstance(ref, StepReference):
            reference = ReferenceParams(_f64(ref.amplitude), _f64(ref.time), zero, zero, zero,
                                        zero, zero, "step", 0, False)
        elif isinstance(ref, SineReference):
            reference = ReferenceParams(_f64(ref.amplitude), zero, _f64(ref.frequency),
                                        _f64(ref.phase), zero, zero, zero, "sine", 1, False)
        elif isinstance(ref, RandomReference):
            reference = ReferenceParams(_f64(ref.amplitude), zero, zero, zero,
                                        _f64(ref.min_frequency), _f64(ref.max_frequency),
                                        _f64(ref.rest_fraction), "random", ref.components,
                                        ref.rest_fraction > 0)
        else:
            raise NotImplementedError(f"mt_gym.jax has no reference of type {type(ref).__name__}")
    s = variants.sensor
    if s is not None:
        low = s.delay if s.min_delay is None else s.min_delay
        sensor = SensorParams(_f64(s.noise_std), jnp.asarray(s.delay, dtype=jnp.int64),
                              jnp.asarray(low, dtype=jnp.int64), int(s.delay),
                              bool(s.random_delay), bool(s.noisy))
    d = variants.disturbance
    if d is not None:
        duration = d.duration if math.isfinite(d.duration) else np.inf
        disturbance = DisturbanceParams(_f64(d.magnitude), _f64(d.start), _f64(duration),
                                        jnp.asarray(d.impulse_step(config.control_dt),
                                                    dtype=jnp.int64), d.kind)
    dt = _f64(config.control_dt)
    # the numpy step's own constants (bit for bit), and no JAX op-by-op dispatch at make time;
    # with_plant derives them again in JAX
    return EnvParams(plant, constants_from_numpy(p, config.control_dt),
                     _f64(observation_scale(p)), dt,
                     jnp.asarray(config.max_episode_steps, dtype=jnp.int64),
                     _f64(w.error), _f64(w.velocity), _f64(w.effort), _f64(lim.max_speed),
                     _f64(lim.max_force_ratio), _f64(config.reset_error),
                     randomization, reference, sensor, disturbance)


def registered_envs() -> dict[str, dict[str, Any]]:
    """The ids :func:`make` knows and their keyword arguments: those of :data:`mt_gym.ENV_IDS`."""
    from ..ids import ENV_IDS

    return {name: dict(kwargs) for name, kwargs in ENV_IDS.items()}


def make(name: str = ENV_ID, **kwargs: Any) -> tuple[AgonistAntagonist, EnvParams]:
    """``(env, env.default_params)`` of a registered id, as ``gymnax.make`` returns them.

    ``kwargs`` are those of ``gym.make(name, **kwargs)`` (:class:`~mt_gym.envs.EnvKwargs`,
    over the id's own), validated by the numpy env's own checks, so that a configuration the
    numpy env refuses is refused here too; ``render_mode`` has no JAX counterpart.

    Raises
    ------
    ValueError
        For an unknown id, or any keyword argument the numpy env refuses.
    RuntimeError
        If JAX is not in float64 mode (:func:`require_x64`).
    """
    require_x64()
    known = registered_envs()
    if name not in known:
        raise ValueError(f"unknown env id {name!r}; mt_gym.jax knows {sorted(known)}")
    merged: dict[str, Any] = {**known[name], **kwargs}
    kw = EnvKwargs.of(merged)
    if kw.render_mode is not None:
        raise ValueError("mt_gym.jax does not render: render_mode must be None")
    config = EnvConfig.create(kw)
    variants = Variants.create(kw)
    if variants.active:
        VariantBatch(config, variants, 1)  # the numpy env's checks of the variants' ranges
    params = params_of(config, variants)
    return AgonistAntagonist(params, name), params
