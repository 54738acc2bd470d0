"""The task variants applied to ``n`` sub-envs stored as columns, for both envs.

:class:`VariantBatch` composes the plant (:class:`~mt_gym.plant.ExactStep`, or
:class:`~mt_gym.plant.StackedExactStep` when every sub-env has its own plant), the task
functions of :mod:`mt_gym.task` and the specifications of :mod:`mt_gym.variants`. The single env
uses it with ``n = 1`` and the vector env with ``n = num_envs``, so a variant is implemented once
and both envs produce the same numbers from the same seeds. It has no autoreset and no notion
of truncation; the envs add those as for the base task.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..plant import ExactStep, PlantParams, StackedExactStep, compiled, exact_step
from ..plant.zoh import StepConstants
from ..task import VELOCITY_SCALE, TerminalRegion, cost_terms, observation_scale, validate_state
from ..variants import Variants
from ..variants.randomization import FACTORS, parameter_values
from ..variants.reference import ReferenceSignal
from ..variants.sensing import NormalDraws
from .compiled import offset_and_rate
from .config import EnvConfig, generator_from_state, single_spaces

__all__: list[str] = ["VariantBatch"]

#: The arrays of a :class:`~mt_gym.variants.reference.ReferenceSignal`.
_SIGNAL_FIELDS = ("step_size", "step_time", "amplitudes", "frequencies", "phases")


class VariantBatch:
    """State, plants, references and sensor history of ``n`` sub-envs with variants.

    Parameters
    ----------
    config : EnvConfig
        The nominal task (its ``params`` scale the observations and seed the randomisation).
    variants : Variants
    n : int
        Number of sub-envs (columns).

    Attributes
    ----------
    x : ndarray, shape (6, n)
        True physical states (``x̃1`` relative to the moving target when tracking).
    steps : ndarray, shape (n,)
        Control periods since each sub-env's reset.
    plants : list of PlantParams
        Each sub-env's plant in this episode.
    """

    def __init__(self, config: EnvConfig, variants: Variants, n: int) -> None:
        variants.check(config.params, config.reset_error)
        if variants.sensor is not None and variants.sensor.delay > config.max_episode_steps:
            raise ValueError(f"observation_delay={variants.sensor.delay} exceeds the episode's "
                             f"{config.max_episode_steps} control periods: the agent would "
                             f"never observe the episode")
        self.config = config
        self.variants = variants
        self.n = n
        self.obs_scale = observation_scale(config.params)
        #: The single observation space: 6 sensor entries, plus 2 reference ones when tracking.
        self.observation_space, _ = single_spaces(config, tracking=variants.reference is not None)
        # its bounds as float64 columns, the values numpy's clip compares with
        self._obs_low = self.observation_space.low.astype(np.float64)[:, None]
        self._obs_high = self.observation_space.high.astype(np.float64)[:, None]
        self.x = np.zeros((6, n))
        self.steps = np.zeros(n, dtype=np.int64)
        # each sub-env's plant: its factors (ParameterRandomization.draw_factors), and the
        # PlantParams object once asked for (the plants property)
        self._factors = np.ones((n, len(FACTORS)))
        self._plants = np.full(n, config.params, dtype=object)  # None: not made yet
        nominal = exact_step(config.params, config.control_dt)
        if variants.randomization is not None:
            for plant in variants.randomization.mechanical_corners(config.params):
                try:
                    ExactStep(plant, config.control_dt)
                except ValueError as exc:
                    raise ValueError(f"randomization reaches a plant the exact step cannot "
                                     f"simulate (mass {plant.mass:g} kg, F0M "
                                     f"{plant.muscle1.max_isometric_force:g}/"
                                     f"{plant.muscle2.max_isometric_force:g} N): {exc}") from None
        self._physics: ExactStep | StackedExactStep = nominal
        self._force_response = nominal.force_response[:, None]
        self._mass = np.full(n, config.params.mass)
        region = TerminalRegion.of(config.params, config.termination_limits)
        if variants.randomization is not None:
            self._physics = StackedExactStep([nominal] * n)
            self._force_response = self._physics.force_response
            region = TerminalRegion(*(np.full(n, v) for v in vars(region).values()))
            # each sub-env's parameter values (info["params"]), one row per parameter of one
            # array, which a reset writes and info copies at once
            nominal_values = parameter_values(config.params)
            self._param_keys = tuple(nominal_values)
            self._param_rows = np.repeat(np.array(list(nominal_values.values()))[:, None], n,
                                         axis=1)
        self._region = region
        if variants.reference is not None:
            k = variants.reference.components
            self.signal = ReferenceSignal(np.zeros(n), np.zeros(n), *np.zeros((3, n, k)))
        # (r, dr/dt) of every sub-env at its current step, kept while they stay so (the step,
        # the observation and info all read them): None when not known
        self._now: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._noise = NormalDraws(n, variants.noise_width) if variants.noise_width else None
        sensor = variants.sensor
        # σ and the observation scales as columns: the sensor readings are computed one row
        # per sensor, so that numpy's loops run over the sub-envs
        self._noise_std = np.array(sensor.noise_std)[:, None] \
            if sensor is not None and sensor.noisy else None
        self._scale_column = self.obs_scale[:, None]
        delay = 0 if sensor is None else sensor.delay
        # the last delay + 1 readings (6, n) of every sub-env, a ring whose oldest is
        # _measurements[_oldest] (get_state lists them oldest first, one row per sub-env)
        self._measurements = np.zeros((delay + 1, 6, n))
        self._oldest = 0
        # each sub-env's delay in this episode (a range draws it at reset): it observes the
        # reading d periods old
        self._delays = np.full(n, delay)
        self._random_delay = sensor is not None and sensor.random_delay
        self.disturbance_value = np.zeros(n)

    @property
    def draws(self) -> int:
        """How many uniform numbers in [0, 1) every reset takes from the env's generator, in
        this order: the plant's factors, the start error, the reference's parameters and the
        delay (each only if its variant draws; the start error always, even when the reset's
        options give the start). A fixed count, so that the vector env draws many episodes of a
        sub-env in one ``Generator.random`` call, which gives the same numbers as one call per
        episode."""
        v = self.variants
        return ((0 if v.randomization is None else v.randomization.draws) + 1
                + (0 if v.reference is None else v.reference.draws)
                + (0 if v.sensor is None else v.sensor.draws))

    def seed(self, slots: Sequence[int] | NDArray[np.intp],
             rngs: Sequence[np.random.Generator]) -> None:
        """The env's generators were seeded: start the noise stream of each slot from one
        draw of its generator (nothing without noise), before any reset's draws."""
        if self._noise is not None:
            for i, rng in zip(slots, rngs, strict=True):
                self._noise.seed(int(i), rng)

    def reset(self, slots: Sequence[int] | NDArray[np.intp], uniforms: NDArray[np.float64],
              options: dict[str, Any] | None, copy_states: bool = True) -> None:
        """Start a new episode in each slot from its row of ``uniforms``, shape
        (len(slots), :attr:`draws`): numbers in [0, 1) from its env's generator, used in the
        order of :attr:`draws`. Everything built from them (the plants' exact steps, regions,
        references) is built for all the slots at once. The start states go into a copy of
        :attr:`x`, or, with ``copy_states=False``, into :attr:`x` itself (the new array of a
        :meth:`step` that nobody holds yet: the vector env's autoreset)."""
        v, cfg = self.variants, self.config
        index = np.asarray(slots, dtype=np.intp)
        uniforms = np.asarray(uniforms, dtype=np.float64).reshape(index.size, self.draws)
        if copy_states:  # states handed out earlier (info["state"]) stay as they were
            self.x = self.x.copy()
        column = 0
        factors = None
        if v.randomization is not None:
            count = v.randomization.draws
            factors = v.randomization.factors_from(uniforms[:, :count])
            column += count
        self.x[:, index] = cfg.initial_states(uniforms[:, column], options)
        column += 1
        if v.reference is not None:
            count = v.reference.draws
            signals = v.reference.signals(uniforms[:, column:column + count])
            self.signal.put(index, signals)
            if self._now is not None:  # at t = 0, as _reference_now would compute them
                self._now[0][index], self._now[1][index] = offset_and_rate(
                    signals, np.zeros(index.size))
            column += count
        if self._random_delay:
            assert v.sensor is not None
            self._delays[index] = v.sensor.delays_from(uniforms[:, column])
        if factors is not None and index.size:
            self._set_plants(index, factors)
        self.steps[index] = 0
        self.disturbance_value[index] = 0.0
        self._check_start(index, options)
        self._measurements[:, :, index] = self._measure(index)

    @property
    def plants(self) -> list[PlantParams]:
        """Each sub-env's plant in this episode (made from its factors when first asked)."""
        randomization = self.variants.randomization
        if randomization is None:
            return [self.config.params] * self.n
        for i in [i for i, p in enumerate(self._plants) if p is None]:
            self._plants[i] = randomization.plant(self.config.params, self._factors[i])
        return self._plants.tolist()

    def step(self, u: NDArray[np.float64], idle: NDArray[np.intp] | None = None,
             ) -> tuple[NDArray[np.float64], NDArray[np.bool_], tuple[Any, Any, Any]]:
        """Advance every sub-env by one period under excitations ``u`` (2, n); the slots
        ``idle`` (the vector env's autoresets, whose step is thrown away) draw no noise, so
        that each noise stream holds only the samples its env uses.

        Returns
        -------
        x : ndarray, shape (6, n)
            The new true states (also :attr:`x`).
        terminated : ndarray of bool, shape (n,)
        costs : tuple of ndarray
            ``(cost_error, cost_velocity, cost_effort)`` of :func:`mt_gym.task.cost_terms`.
        """
        v, cfg = self.variants, self.config
        dt, k = cfg.control_dt, self.steps
        x = self.x
        normals = None
        if self._noise is not None:
            normals = self._noise.take()
            if idle is not None and idle.size:
                self._noise.give_back(idle)
                normals[idle] = 0.0
        dist = v.disturbance
        if dist is not None and dist.kind == "impulse":
            hit = k == dist.impulse_step(dt)
            self.disturbance_value = np.where(hit, dist.magnitude, 0.0)
            if hit.any():
                x = x.copy()
                x[1] += self.disturbance_value / self._mass
        x = compiled.advance_columns(self._physics, x, u)
        if dist is not None and dist.kind != "impulse":
            force = dist.force(k, dt, None if normals is None else normals[:, -1])
            self.disturbance_value = force
            x[:4] += self._force_response * force
        r_next: float | NDArray[np.float64] = 0.0
        if v.reference is not None:
            r_now = self._reference_now()[0]
            t_next = (k + 1) * dt
            self._now = offset_and_rate(self.signal, t_next)
            r_next = self._now[0]
            x[0] += r_next - r_now
        self.x = x
        self.steps = k + 1
        terminated = ~self._region.contains(x[0] - r_next, x[1], x[2], x[3])
        costs = cost_terms(x[0], x[1], u[0], u[1], cfg.reward_weights, float(self.obs_scale[0]))
        # the newest reading replaces the oldest
        self._measure(None, normals, out=self._measurements[self._oldest])
        self._oldest = (self._oldest + 1) % len(self._measurements)
        return x, terminated, costs

    def observation(self) -> NDArray[np.float32]:
        """Observations of all sub-envs, shape (n,) + ``observation_space.shape``, clipped to
        the space (noise can push a sensor past its bound)."""
        ring = self._measurements
        sensors = ring[self._oldest]
        if self._random_delay:  # the reading d periods old, d the sub-env's delay
            newest = self._oldest + len(ring) - 1
            sensors = ring[(newest - self._delays) % len(ring), :, np.arange(self.n)].T
        # Built, clipped and cast with one row per entry (bounds per row), not one per sub-env:
        # numpy's loops then run over all sub-envs at once instead of over 8 entries at a
        # time; returned transposed (Fortran order, as the plain vector env's observation).
        obs = np.empty((len(self._obs_low), self.n))
        obs[:6] = sensors
        if self.variants.reference is not None:
            offset, rate = self._reference_now()
            np.divide(offset, self.obs_scale[0], out=obs[6])
            np.divide(rate, VELOCITY_SCALE, out=obs[7])
        np.clip(obs, self._obs_low, self._obs_high, out=obs)
        return obs.astype(np.float32).T

    def reference_offsets(self) -> NDArray[np.float64]:
        """``r(t)`` [m] of every sub-env now (zeros without tracking)."""
        if self.variants.reference is None:
            return np.zeros(self.n)
        return self._reference_now()[0].copy()

    def _reference_now(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(r, dr/dt)`` of every sub-env at its current step (computed once per step)."""
        if self._now is None:
            t = self.steps * self.config.control_dt
            self._now = offset_and_rate(self.signal, t)
        return self._now

    def info(self) -> dict[str, Any]:
        """The variant entries of ``info``, arrays of shape (n,)."""
        v = self.variants
        info: dict[str, Any] = {}
        if v.randomization is not None:
            info["params"] = dict(zip(self._param_keys, self._param_rows.copy(), strict=True))
        if self._random_delay:
            info["observation_delay"] = self._delays.copy()
        if v.reference is not None:
            offset, rate = self._reference_now()
            info["reference_offset"] = offset.copy()
            info["reference_rate"] = rate.copy()
        if v.disturbance is not None:
            key = "disturbance_impulse" if v.disturbance.kind == "impulse" else "disturbance_force"
            info[key] = self.disturbance_value.copy()
        return info

    def get_state(self) -> dict[str, Any]:
        """Everything :meth:`step` and :meth:`observation` read that changes after
        construction, as arrays and plain values (the envs' ``get_state``)."""
        state: dict[str, Any] = {
            "x": self.x.copy(), "steps": self.steps.copy(),
            "measurements": np.roll(self._measurements, -self._oldest, axis=0
                                    ).transpose(0, 2, 1).copy(),
            "disturbance_value": np.asarray(self.disturbance_value, float).copy(),
            "delays": self._delays.copy()}
        if self.variants.randomization is not None:
            state["factors"] = self._factors.copy()
        if self.variants.reference is not None:
            state["signal"] = {f: getattr(self.signal, f).copy() for f in _SIGNAL_FIELDS}
        if self._noise is not None:
            state["noise"] = {
                "buffer": self._noise.buffer.copy(), "used": self._noise.used.copy(),
                "rngs": [None if r is None else r.bit_generator.state for r in self._noise.rngs]}
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (from a batch of the same configuration)."""
        self.x = np.array(state["x"], dtype=float)
        self.steps = np.array(state["steps"], dtype=np.int64)
        self._now = None
        self._measurements = np.array(state["measurements"], dtype=float).transpose(0, 2, 1).copy()
        self._oldest = 0
        self.disturbance_value = np.array(state["disturbance_value"], dtype=float)
        self._delays = np.array(state["delays"], dtype=self._delays.dtype)
        if self.variants.randomization is not None:
            self._set_plants(np.arange(self.n), np.array(state["factors"], dtype=float))
        if self.variants.reference is not None:
            for f in _SIGNAL_FIELDS:
                getattr(self.signal, f)[...] = state["signal"][f]
        if self._noise is not None:
            noise = state["noise"]
            self._noise.buffer[...] = noise["buffer"]
            self._noise.used[...] = noise["used"]
            self._noise.rngs = [None if rng_state is None else generator_from_state(rng_state)
                                for rng_state in noise["rngs"]]

    def _set_plants(self, index: NDArray[np.intp], factors: NDArray[np.float64]) -> None:
        """The plants of ``factors`` (one row per slot) in the slots ``index``: their exact
        steps' constants, regions and parameter values, all computed at once."""
        randomization = self.variants.randomization
        assert randomization is not None and isinstance(self._physics, StackedExactStep)
        columns = randomization.plants(self.config.params, factors)
        constants = StepConstants.of(columns, self.config.control_dt)
        self._physics.set_constants(index, constants)
        self._mass[index] = constants.mass
        region = TerminalRegion.of(columns, self.config.termination_limits)
        for name, value in vars(region).items():
            getattr(self._region, name)[index] = value
        for row, values in zip(self._param_rows, parameter_values(columns).values(), strict=True):
            row[index] = values
        self._factors[index] = factors
        self._plants[index] = None

    def _check_start(self, index: NDArray[np.intp], options: dict[str, Any] | None) -> None:
        # The nominal checks of initial_state hold for the nominal plant at a fixed target;
        # an explicit start state must also be feasible for the drawn plant and reference.
        if not options or "state" not in options and "error" not in options:
            return
        offset = 0.0 if self.variants.reference is None else offset_and_rate(
            self.signal, np.zeros(self.n))[0][index]
        for i, r in zip(index, np.broadcast_to(offset, index.shape), strict=True):
            shifted = self.x[:, i].copy()
            shifted[0] -= r
            validate_state(shifted, self.plants[i], self.config.termination_limits)

    def _measure(self, index: NDArray[np.intp] | None,
                 noise: NDArray[np.float64] | None = None,
                 out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Sensor readings ``x / obs_scale (+ σ n)`` of ``index`` (``None``: all), shape
        (6, len(index)) (into ``out`` if given), from the normal draws ``noise`` (shape
        (len(index), 6) or more columns; ``None``: a reset's own sample)."""
        m = np.divide(self.x if index is None else self.x[:, index], self._scale_column, out=out)
        if self._noise_std is not None:
            if noise is None:  # a reset's own sample
                assert self._noise is not None and index is not None
                noise = self._noise.take(index)
            m += np.multiply(self._noise_std, noise[:, :6].T, order="C")
        return m
