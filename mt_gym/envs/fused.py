"""The paper's task (no variants) stepped by the compiled kernel, for the single and the vector env.

One loop over the sub-envs (``task_block`` in ``mt_gym/plant/_kernel_core.h``) clips the
actions, takes the exact step, and evaluates termination, the cost terms of
:func:`mt_gym.task.cost_terms`, the reward, and the float32 observation, in the order of
operations of the single env; for the vector env it also does the NEXT_STEP autoreset (from the
start errors drawn ahead in blocks) and the termination charge. The constants come from the same
:class:`~mt_gym.plant.ExactStep`, :class:`~mt_gym.task.TerminalRegion`, reward weights and
observation scale as the numpy path. Both envs call it, the single env with one column, so a
sub-env of the vector env reproduces the single env bit for bit.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..plant import compiled, exact_step
from ..task import VELOCITY_SCALE, TerminalRegion, observation_bounds, observation_scale
from .config import EnvConfig

__all__ = ["FusedTask"]

_FLOAT_TYPES = (np.dtype(np.float32), np.dtype(np.float64))
#: task_step's answers (_kernel.c, TASK_*): an action is not finite; a restart met a spent block
#: of draws (nothing computed); done, and some block is spent now
_BAD_ACTION, _SPENT, _NOW_SPENT = 1, 2, 4


class FusedTask:
    """The compiled step of ``n`` sub-envs of the plain task.

    Parameters
    ----------
    config : EnvConfig
    module : module
        :func:`mt_gym.plant.compiled.kernel`.
    n : int
        Number of sub-envs.
    threads : int
        Threads of the loop (the kernel's helper pool).
    action_shape : tuple of int or None
        Shape of the env's action: ``(n, 2)`` by default, ``(2,)`` for the single env.
    """

    def __init__(self, config: EnvConfig, module: ModuleType, n: int, threads: int = 1,
                 action_shape: tuple[int, ...] | None = None) -> None:
        params = config.params
        scale = observation_scale(params)
        region = TerminalRegion.of(params, config.termination_limits)
        w = config.reward_weights
        error_scale = float(scale[0])
        # _kernel_core.h, T_*: the factors exactly as cost_terms computes them
        task = np.concatenate((
            1.0 / scale[:4],
            [float(region.error_low), float(region.error_high), float(region.max_speed),
             float(region.max_force1), float(region.max_force2)],
            [w.error / error_scale**2, w.velocity / VELOCITY_SCALE**2, w.effort],
            observation_bounds(config.termination_limits),
            [w.error, error_scale],  # the termination charge's weight; a reset's divisor
        ))
        self.constants = np.concatenate((compiled.pack(exact_step(params, config.control_dt)),
                                         task))
        self.config = config
        self.n = n
        self.threads = int(threads)
        self._module = module
        self._shape = (n, 2) if action_shape is None else action_shape

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_module"]  # a module does not pickle; the copy loads it again
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        module = compiled.kernel()
        if module is None:
            raise RuntimeError("this env was pickled with mt_gym's compiled kernel, which is not "
                               "available here; make the env again instead")
        self._module = module

    def actions(self, action: Any) -> NDArray[np.floating]:
        """``action`` as the kernel reads it: a float32 or float64 C-contiguous array of the
        env's action shape is passed as it is (the kernel clips it and checks it is finite);
        anything else goes through :meth:`EnvConfig.check_action`."""
        if (type(action) is np.ndarray and action.shape == self._shape
                and action.dtype in _FLOAT_TYPES and action.flags.c_contiguous):
            return action
        return self.config.check_action(action, self._shape)

    def step_one(self, x: NDArray[np.float64], action: NDArray[np.floating],
                 out: NDArray[np.float64], obs: NDArray[np.float32]
                 ) -> tuple[float, float, float, bool]:
        """:meth:`step` of one sub-env (``n = 1``) with no autoreset or truncation, into ``out``
        (6,) and ``obs`` (6,); returns ``(cost_error, cost_velocity, cost_effort,
        terminated)``. The same loop as :meth:`step`, so the same bits."""
        result = self._module.task_one(self.constants, x, action, out, obs)
        if result is None:
            self.config.check_action(action, self._shape)  # raises the env's usual error
            raise ValueError(f"action must be finite, got {action.tolist()}")
        return result

    def step(self, x: NDArray[np.float64], actions: NDArray[np.floating],
             restart: NDArray[np.bool_], draws: Any, steps: NDArray[np.int64], limit: int
             ) -> tuple[NDArray[Any], ...]:
        """One period of every sub-env from states ``x`` (6, n) under ``actions`` (from
        :meth:`actions`), counting ``steps`` (n,) up in place and truncating at ``limit``; the
        sub-envs in ``restart`` instead start again at rest, as the vector env's NEXT_STEP
        autoreset, with zero costs, reward and flags, each from its next start error in
        ``draws``.

        ``draws`` holds the start errors in blocks per sub-env (the vector env's
        ``BlockDraws``): ``buffer`` (n, block), ``used`` (n,), which this step counts up in
        place for the restarts, and ``refill_spent(index)``, which refills the spent blocks of
        the sub-envs in ``index``. Blocks are refilled as soon as a step spends them (so that
        the next restarts find numbers), and a restart that still meets a spent one (after a
        reset took the last numbers) has it refilled first: the kernel says so and computes
        nothing. Each sub-env's generator gives its numbers in the same order either way.

        Returns
        -------
        x, obs, costs, reward, charge, terminated, truncated, done
            New states (6, n); float32 observations (6, n), clipped to the space where
            terminated, a restart's as its reset computes it; ``(cost_error, cost_velocity,
            cost_effort)`` (3, n); the reward, the termination charge off it
            (:meth:`EnvConfig.termination_cost <mt_gym.envs.config.EnvConfig.termination_cost>`
            at the new step counts, 0 where not terminated), and the flags (n,), with ``done =
            terminated | truncated``.

        Raises
        ------
        ValueError
            If an action is not finite (nothing is changed).
        """
        n = self.n
        obs = np.empty((6, n), dtype=np.float32)
        reward = np.empty(n)
        terminated, truncated = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        # The rest in one allocation: see _scratch.
        y, costs, charge, counted, used, done = _scratch(n)
        while True:
            code = self._module.task_step(self.constants, x, actions, restart, draws.buffer,
                                          draws.used, used, steps, counted, limit, y, obs,
                                          costs, reward, charge, terminated, truncated, done, n,
                                          self.threads)
            if code != _SPENT:
                break
            draws.refill_spent(np.flatnonzero(restart))
        if code == _BAD_ACTION:
            self.config.check_action(actions, self._shape)  # raises the env's usual error
            raise ValueError(f"action must be finite, got {actions.tolist()}")
        steps[:] = counted
        draws.used[:] = used
        if code == _NOW_SPENT:
            draws.refill_spent(np.flatnonzero(used >= draws.buffer.shape[1]))
        return y, obs, costs, reward, charge, terminated, truncated, done


def _scratch(n: int) -> tuple[NDArray[Any], ...]:
    """The step's new states (6, n), cost terms (3, n), charges (n,), step and draw counts (n,)
    and done flags (n,), as views of one array: one allocation, rather than six, of the memory
    that every step takes afresh (the states stay the env's; the others are ``info`` or
    scratch). With many separate arrays, malloc handed part of it back to the system between
    steps and faulted it in again, which at 65536 sub-envs took hundreds of page faults a step
    on two threads and made them slower than one (measured here with ``ru_minflt``). The
    observations, rewards and flags that a caller keeps are allocated on their own, so that
    keeping them keeps no more memory alive."""
    block = np.empty(12 * n * 8 + n, dtype=np.uint8)
    f8 = block[:12 * n * 8].view(np.float64)
    y, costs, charge = f8[:6 * n].reshape(6, n), f8[6 * n:9 * n].reshape(3, n), f8[9 * n:10 * n]
    counted, used = f8[10 * n:11 * n].view(np.int64), f8[11 * n:12 * n].view(np.int64)
    done = block[12 * n * 8:].view(np.bool_)
    return y, costs, charge, counted, used, done
