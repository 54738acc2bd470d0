"""The one step of both envs: ``n`` sub-envs stored as columns, advanced by a column stepper.

:class:`Columns` holds the states (6, n) and step counts of ``n`` sub-envs and takes their step
through one of three steppers, which all answer the same :class:`ColumnStepper` protocol:

=======================  ==========================================================================
:class:`CompiledTask`    the plain task in the envs' compiled module (``mt_gym/envs/_kernel/``):
                         clip, exact step, termination, costs, reward, observation, autoreset
:class:`NumpyTask`       the same in numpy, the kernel's operations in the kernel's order
:class:`VariantTask`     the task variants (:class:`~mt_gym.envs.variant_batch.VariantBatch`)
=======================  ==========================================================================

The vector env is :class:`Columns` with ``n = num_envs`` and its NEXT_STEP autoreset; the
single env is :class:`Columns` with ``n = 1`` and no restarts, and reads entry 0 of what the step
returns. ``info`` is built once, in :meth:`Columns.step`, so both envs report the same entries
from the same arrays, and a sub-env of the vector env reproduces the single env bit for bit on
either path.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..plant import compiled as plant_compiled
from ..plant import exact_step
from ..task import VELOCITY_SCALE, TerminalRegion, cost_terms, observation_bounds, observation_scale
from ..variants import Variants
from . import compiled
from .config import EnvConfig, single_spaces
from .variant_batch import VariantBatch

__all__ = ["Columns", "CompiledTask", "NumpyTask"]

_FLOAT_TYPES = (np.dtype(np.float32), np.dtype(np.float64))
#: task_step's answers (task.c, TASK_*): an action is not finite; a restart found its block spent
#: (nothing computed); done, and some block is spent now
_BAD_ACTION, _SPENT, _NOW_SPENT = 1, 2, 4


#: What a :class:`ColumnStepper` returns for one period of ``n`` sub-envs, in this order: the
#: new states (6, n), autoresets' start states included; the step counts (n,) since each
#: sub-env's reset; the observations (n, d), in Fortran order as ``CartPoleVectorEnv``'s;
#: ``(cost_error, cost_velocity, cost_effort)``; the reward; the termination charge in it (0
#: where not terminated); terminated, truncated and ``done = terminated | truncated``. A plain
#: tuple: at n = 1 a named tuple's construction took a tenth of the step.
StepResult = tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float32],
                   tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
                   NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_],
                   NDArray[np.bool_]]


class ColumnStepper:
    """One period of ``n`` sub-envs. The sub-envs where ``restart`` is set instead start again
    (NEXT_STEP autoreset) from their next numbers in ``draws``, with zero costs, reward and
    flags; truncation comes at ``limit`` steps; ``steps`` may be updated in place.

    The base of the three steppers: the action check and the ``info`` of a task without
    variants are theirs unless they override them."""

    config: EnvConfig
    observation_space: Any

    def actions(self, action: Any, shape: tuple[int, ...]) -> NDArray[np.floating]:
        """``action`` of an env's action shape, checked, as :meth:`step` reads it."""
        return self.config.check_action(action, shape)

    def step(self, x: NDArray[np.float64], steps: NDArray[np.int64],
             actions: NDArray[np.floating], restart: NDArray[np.bool_], draws: Any,
             limit: int) -> StepResult:
        raise NotImplementedError

    def info(self) -> dict[str, Any]:
        """The stepper's own ``info`` entries after the step (arrays over the sub-envs)."""
        return {}


def make_stepper(config: EnvConfig, variants: Variants, n: int, reuse: bool = False
                 ) -> ColumnStepper:
    """The stepper of ``n`` sub-envs: the variants', else the compiled one where built, else
    numpy; ``reuse``: see :class:`Columns`."""
    if variants.active:
        return VariantTask(VariantBatch(config, variants, n))
    module = compiled.kernel()
    return NumpyTask(config, n) if module is None else CompiledTask(config, module, n, reuse)


class Columns:
    """States and step counts of ``n`` sub-envs and their one step (the module docstring).

    Parameters
    ----------
    config : EnvConfig
    variants : Variants
    n : int
    single : bool
        The single env (``n = 1``): :meth:`step` returns entry 0 of every value, as Python
        floats and bools and copies of the arrays, so the compiled stepper writes every step
        into buffers of its own, the states into two in turn, rather than allocating them
        afresh (at ``n = 1`` the allocations cost more than the step).

    Attributes
    ----------
    x : ndarray, shape (6, n)
        Physical states; unless ``single`` every step makes a new array, so a view handed out
        stays valid.
    steps : ndarray of int64, shape (n,)
        Control periods since each sub-env's reset.
    stepper : ColumnStepper
    """

    def __init__(self, config: EnvConfig, variants: Variants, n: int, single: bool = False
                 ) -> None:
        if single and n != 1:
            raise ValueError(f"the single env has one sub-env, not {n}")
        self.config = config
        self.n = n
        self.single = single
        self.stepper = make_stepper(config, variants, n, reuse=single)
        self._variants = isinstance(self.stepper, VariantTask)
        self.limit = config.max_episode_steps
        self.x = np.zeros((6, n))
        self.steps = np.zeros(n, dtype=np.int64)

    @property
    def batch(self) -> VariantBatch | None:
        """The variants' batch, or None for the plain task."""
        return self.stepper.batch if isinstance(self.stepper, VariantTask) else None

    def step(self, actions: NDArray[np.floating], restart: NDArray[np.bool_], draws: Any
             ) -> tuple[Any, Any, Any, Any, Any, dict[str, Any]]:
        """One period (:class:`ColumnStepper`); returns ``(obs, reward, terminated, truncated,
        done, info)``: arrays over the sub-envs, ``info["state"]`` a read-only (n, 6) view; or,
        ``single``, entry 0 of each (``state`` a copy)."""
        self.x, self.steps, obs, costs, reward, charge, terminated, truncated, done = \
            self.stepper.step(self.x, self.steps, actions, restart, draws, self.limit)
        if self.single:
            info: dict[str, Any] = dict(zip(_COST_KEYS, (costs[0].item(), costs[1].item(),
                                                         costs[2].item(), charge.item()),
                                            strict=True))
            info["state"] = self.x.flatten()
            if self._variants:
                info.update({key: entry_zero(value) for key, value in self.stepper.info().items()})
            return obs[0], reward.item(), terminated.item(), truncated.item(), done.item(), info
        info = dict(zip(_COST_KEYS, (costs[0], costs[1], costs[2], charge), strict=True))
        info["state"] = self.state_view()
        if self._variants:
            info.update(self.stepper.info())
        return obs, reward, terminated, truncated, done, info

    def state_view(self) -> NDArray[np.float64]:
        # Read-only (n, 6) view: without reuse every step writes a new state array, so the view
        # handed out stays valid, and nobody can change the env's state through it.
        view = self.x.T
        view.flags.writeable = False
        return view


#: ``info``'s cost terms, in the order of a step's values
_COST_KEYS = ("cost_error", "cost_velocity", "cost_effort", "cost_termination")


def entry_zero(value: Any) -> Any:
    """Entry 0 of a variant's ``info`` value: a float, or a dict of floats."""
    if isinstance(value, dict):
        return {name: float(v[0]) for name, v in value.items()}
    return float(value[0])


class NoDraws:
    """The draws of sub-envs that never restart (the single env, which resets itself)."""

    def __init__(self) -> None:
        self.buffer = np.zeros((1, 1))
        self.used = np.zeros(1, dtype=np.int64)

    def take(self, index: NDArray[np.intp]) -> NDArray[np.float64]:
        raise RuntimeError("a sub-env without draws cannot restart")

    def refill_spent(self, index: NDArray[np.intp]) -> None:
        pass


def _reward(config: EnvConfig, costs: tuple[Any, Any, Any], terminated: NDArray[np.bool_],
            truncated: NDArray[np.bool_], restart: NDArray[np.intp], steps: NDArray[np.int64]
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Reward and termination charge (at the step counts ``steps``) of the numpy steppers; zeros,
    and both flags and the costs cleared in place, for the sub-envs ``restart``."""
    c_error, c_velocity, c_effort = costs
    charge = np.zeros(len(terminated))
    ended = np.flatnonzero(terminated)
    reward = c_error + c_velocity
    reward += c_effort
    if ended.size:  # elsewhere the charge is 0, and adding it would change nothing
        charge[ended] = config.termination_cost(steps[ended])
        reward += charge
    np.negative(reward, out=reward)
    if restart.size:
        terminated[restart] = truncated[restart] = False
        for value in (reward, c_error, c_velocity, c_effort, charge):
            value[restart] = 0.0
    return reward, charge


class NumpyTask(ColumnStepper):
    """The plain task's step in numpy: the compiled step's operations in its order
    (``task_column`` in ``mt_gym/envs/_kernel/task_core.h``), so the same bits."""

    def __init__(self, config: EnvConfig, n: int) -> None:
        self.config = config
        self.n = n
        self.observation_space, _ = single_spaces(config)
        self._physics = exact_step(config.params, config.control_dt)
        self._region = TerminalRegion.of(config.params, config.termination_limits)
        scale = observation_scale(config.params)
        self._error_scale = float(scale[0])
        self._scale_column = scale[:, None]
        self._low = self.observation_space.low.astype(np.float64)[:, None]
        self._high = self.observation_space.high.astype(np.float64)[:, None]

    def step(self, x: NDArray[np.float64], steps: NDArray[np.int64],
             actions: NDArray[np.floating], restart: NDArray[np.bool_], draws: Any,
             limit: int) -> StepResult:
        n = self.n
        u = np.ascontiguousarray(actions.reshape(n, 2).T)
        index = np.flatnonzero(restart)
        if index.size:
            u[:, index] = 0.0
        y = self._physics.advance_columns(x, u)
        steps += 1
        terminated = ~self._region.contains(y[0], y[1], y[2], y[3])
        truncated = steps >= limit  # as TimeLimit: even if terminated
        costs = cost_terms(y[0], y[1], u[0], u[1], self.config.reward_weights, self._error_scale)
        reward, charge = _reward(self.config, costs, terminated, truncated, index, steps)
        if index.size:  # NEXT_STEP autoreset of the sub-envs that ended on the last step
            y[1:, index] = 0.0
            y[0, index] = draws.take(index)
            steps[index] = 0
        return (y, steps, self._observation(y, terminated), costs, reward, charge, terminated,
                truncated, terminated | truncated)

    def _observation(self, x: NDArray[np.float64], terminated: NDArray[np.bool_]
                     ) -> NDArray[np.float32]:
        # Divided in float64 and cast. Only a terminal state can lie outside the observation
        # space, so clipping every sub-env changes only those; as the compiled step, a NaN
        # (a diverged state) is observed as 0 and an infinite entry as its bound.
        obs = x / self._scale_column
        if terminated.any():
            np.nan_to_num(obs, copy=False, nan=0.0, posinf=np.inf, neginf=-np.inf)
            np.clip(obs, self._low, self._high, out=obs)
        return obs.astype(np.float32).T


class CompiledTask(ColumnStepper):
    """The plain task's step of ``n`` sub-envs in the envs' compiled module: one loop over the
    sub-envs (``task_block`` in ``mt_gym/envs/_kernel/task_core.h``) clips the actions, takes the
    exact step, and evaluates termination, the cost terms of :func:`mt_gym.task.cost_terms`,
    the reward, the float32 observation, the NEXT_STEP autoreset (from the start errors drawn
    ahead in blocks) and the termination charge. The constants come from the same
    :class:`~mt_gym.plant.ExactStep`, :class:`~mt_gym.task.TerminalRegion`, reward weights and
    observation scale as :class:`NumpyTask`.

    Parameters
    ----------
    config : EnvConfig
    module : module
        :func:`mt_gym.envs.compiled.kernel`.
    n : int
        Number of sub-envs.
    reuse : bool
        Write every step into this stepper's own buffers (:class:`Columns`' ``single``).
    """

    def __init__(self, config: EnvConfig, module: ModuleType, n: int, reuse: bool = False
                 ) -> None:
        params = config.params
        scale = observation_scale(params)
        region = TerminalRegion.of(params, config.termination_limits)
        w = config.reward_weights
        error_scale = float(scale[0])
        # task_core.h, T_*: the factors exactly as cost_terms computes them
        task = np.concatenate((
            1.0 / scale[:4],
            [float(region.error_low), float(region.error_high), float(region.max_speed),
             float(region.max_force1), float(region.max_force2)],
            [w.error / error_scale**2, w.velocity / VELOCITY_SCALE**2, w.effort],
            observation_bounds(config.termination_limits),
            [w.error, error_scale],  # the termination charge's weight; a reset's divisor
        ))
        self.constants = np.concatenate((
            plant_compiled.pack(exact_step(params, config.control_dt)), task))
        self.config = config
        self.n = n
        self.observation_space, _ = single_spaces(config)
        self._module = module
        # two sets of outputs, used in turn, so that the next step never writes its input
        self._buffers = [_outputs(n) for _ in range(2)] if reuse else None
        self._turn = 0

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_module"]  # a module does not pickle; the copy loads it again
        # a copy of a view is an array of its own: the copy makes its buffers and views anew
        state["_buffers"] = state["_buffers"] is not None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._buffers = [_outputs(self.n) for _ in range(2)] if state["_buffers"] else None
        module = compiled.kernel()
        if module is None:
            raise RuntimeError("this env was pickled with mt_gym's compiled kernel, which is not "
                               "available here; make the env again instead")
        self._module = module

    def actions(self, action: Any, shape: tuple[int, ...]) -> NDArray[np.floating]:
        """A float32 or float64 C-contiguous array of ``shape`` is passed as it is (the kernel
        clips it and checks it is finite); anything else goes through
        :meth:`EnvConfig.check_action <mt_gym.envs.config.EnvConfig.check_action>`."""
        if (type(action) is np.ndarray and action.shape == shape
                and action.dtype in _FLOAT_TYPES and action.flags.c_contiguous):
            return action
        return self.config.check_action(action, shape)

    def step(self, x: NDArray[np.float64], steps: NDArray[np.int64],
             actions: NDArray[np.floating], restart: NDArray[np.bool_], draws: Any,
             limit: int) -> StepResult:
        """:class:`ColumnStepper`. ``draws`` holds the start errors in blocks per sub-env (the
        vector env's ``BlockDraws``): ``buffer`` (n, block), ``used`` (n,), which this step
        counts up in place for the restarts, and ``refill_spent(index)``, which refills the
        spent blocks of the sub-envs in ``index``. Blocks are refilled as soon as a step spends
        them (so that the next restarts find numbers), and a restart that still meets a spent
        one (after a reset took the last numbers) has it refilled first: the kernel says so and
        computes nothing. Each sub-env's generator gives its numbers in the same order either
        way. An action that is not finite raises ``ValueError`` and changes nothing."""
        n = self.n
        obs = np.empty((6, n), dtype=np.float32)  # handed out: always a new array
        buffers = self._buffers
        if buffers is None:
            out, counts, flags, views = _outputs(n)
        else:  # not the last step's set, which holds this step's input (or a reset's does)
            self._turn ^= 1
            out, counts, flags, views = buffers[self._turn]
        while True:
            code = self._module.task_step(self.constants, x, actions, restart, draws.buffer,
                                          draws.used, steps, limit, out, counts, flags, obs, n)
            if code != _SPENT:
                break
            draws.refill_spent(np.flatnonzero(restart))
        if code == _BAD_ACTION:
            self.config.check_action(actions, actions.shape)  # raises the env's usual error
            raise ValueError(f"action must be finite, got {actions.tolist()}")
        y, steps, used, costs, reward, charge, terminated, truncated, done = views
        draws.used = used
        if code == _NOW_SPENT:
            draws.refill_spent(np.flatnonzero(used >= draws.buffer.shape[1]))
        return y, steps, obs.T, costs, reward, charge, terminated, truncated, done


def _outputs(n: int) -> tuple[Any, ...]:
    """The compiled step's outputs but the observation, and their views as a
    :data:`StepResult` holds them. ``out`` (11, n): states, costs, reward, charge; ``counts``
    (2, n): step counts, draws used; ``flags`` (3, n): terminated, truncated, done; the last two
    in one allocation. Few allocations of the memory that every step takes afresh: with many
    separate arrays, malloc handed part of it back to the system between steps and faulted it
    in again, which at 65536 sub-envs took hundreds of page faults a step (measured with
    ``ru_minflt``). Made once, the views are reused by every step of a :class:`Columns` with
    ``reuse`` (at n = 1 making them cost as much as the step)."""
    out = np.empty((11, n))
    ints = np.empty(19 * n, dtype=np.uint8)
    counts = ints[:16 * n].view(np.int64).reshape(2, n)
    flags = ints[16 * n:].view(np.bool_).reshape(3, n)
    views = (out[:6], counts[0], counts[1], (out[6], out[7], out[8]), out[9], out[10],
             flags[0], flags[1], flags[2])
    return out, counts, flags, views


class VariantTask(ColumnStepper):
    """The step with task variants: the physics, termination, costs and observation of a
    :class:`~mt_gym.envs.variant_batch.VariantBatch`, with the reward, truncation and autoreset
    of :class:`NumpyTask`. The batch keeps the states and counts that :class:`Columns` hands
    it."""

    def __init__(self, batch: VariantBatch) -> None:
        self.batch = batch
        self.config = batch.config
        self.observation_space = batch.observation_space

    def step(self, x: NDArray[np.float64], steps: NDArray[np.int64],
             actions: NDArray[np.floating], restart: NDArray[np.bool_], draws: Any,
             limit: int) -> StepResult:
        batch = self.batch
        batch.x, batch.steps = x, steps
        u = actions.reshape(batch.n, 2)
        index = np.flatnonzero(restart)
        if index.size:
            u[index] = 0.0
        _, terminated, costs = batch.step(np.ascontiguousarray(u.T), index)
        truncated = batch.steps >= limit
        reward, charge = _reward(self.config, costs, terminated, truncated, index, batch.steps)
        if index.size:  # into the states of this step, which nobody holds yet
            batch.reset(index, draws.take(index), None, copy_states=False)
        return (batch.x, batch.steps, batch.observation(), costs, reward, charge, terminated,
                truncated, terminated | truncated)

    def info(self) -> dict[str, Any]:
        return self.batch.info()
