"""Native batched ``AgonistAntagonist-v0``: one exact step for all sub-envs at once."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ..checks import require_positive_int
from ..plant import PlantParams
from ..task import observation_scale
from ..variants.blocks import next_in_blocks, refill_spent
from .agonist_antagonist import AgonistAntagonistEnv
from .columns import Columns
from .config import env_settings, generator_from_state, single_spaces
from .rendering import Renderer

__all__ = ["AgonistAntagonistVectorEnv", "BlockDraws"]


class AgonistAntagonistVectorEnv(VectorEnv):
    """``num_envs`` independent copies of :class:`AgonistAntagonistEnv`, stepped as one batch.

    Same physics (:func:`mt_gym.plant.exact_step`), reward, termination and start states as the
    single env, through the same functions. Autoreset is ``NEXT_STEP``, as Gymnasium's
    ``CartPoleVectorEnv``: the step after a sub-env ends returns its reset observation with
    reward 0 and both flags False, and ignores its action. Truncation after
    ``max_episode_steps`` (default: the horizon) is done here, as ``TimeLimit`` does for the
    single env.

    Each sub-env has its own generator: ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``
    (a list of seeds is also accepted), exactly as ``SyncVectorEnv`` seeds single envs, so sub-env
    ``i`` reproduces the single env seeded with ``s + i`` across autoresets.

    ``reset(options=...)`` takes the single env's options, applied to every sub-env, and
    ``options={"reset_mask": mask}`` (boolean, shape ``(num_envs,)``) resets only those sub-envs.

    The task variants (tracking, randomisation, disturbances, sensing) work per sub-env, through
    the same :class:`~mt_gym.envs.variant_batch.VariantBatch` as the single env: every sub-env
    draws its own plant, reference and noise from its own generator, and ``info`` holds their
    values as arrays over the sub-envs (``info["params"]`` a dict of arrays).

    The step is :class:`~mt_gym.envs.columns.Columns`' with ``n = num_envs`` (the single env's
    is its ``n = 1`` case): in the compiled kernel where it is built, else in numpy; both give
    the same numbers, and on either path the single env uses the same one.

    Parameters
    ----------
    num_envs : int
        Number of sub-envs.
    max_episode_steps : int or None
        Truncation step count: ``round(horizon / control_dt)``, which ``None`` gives; any other
        value raises ``ValueError`` (the ids register none, so ``gym.make_vec`` passes none
        unless asked).
    num_threads : int
        Accepted for compatibility, a positive integer: the step runs on the calling thread
        (on two shared cores a second thread did not pay), and the results never depended on it.
    **kwargs
        As :class:`AgonistAntagonistEnv`.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": AgonistAntagonistEnv.metadata["render_fps"],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        num_threads: int = 1,
        **kwargs: Any,
    ) -> None:
        """``num_envs`` sub-envs, each a :class:`AgonistAntagonistEnv` with ``kwargs``
        (:class:`~mt_gym.envs.config.EnvKwargs`)."""
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.num_threads = require_positive_int("num_threads", num_threads)
        self.config, self.variants, self.render_mode = env_settings(
            kwargs, self.metadata["render_modes"])
        max_episode_steps = self.config.check_time_limit(max_episode_steps)
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.obs_scale = observation_scale(self.config.params)
        self._columns = Columns(self.config, self.variants, self.num_envs)
        self._batch = self._columns.batch
        self.single_observation_space = self._columns.stepper.observation_space
        _, self.single_action_space = single_spaces(self.config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._last_action = np.zeros((self.num_envs, 2))  # what last_action returns
        self._pending_action: tuple[NDArray[np.floating], NDArray[np.bool_]] | None = None
        self.prev_done = np.zeros(self.num_envs, dtype=bool)
        self._rngs: list[np.random.Generator] = []
        # the plain task's start errors, or the uniform numbers of every reset with variants
        self._draws = BlockDraws(self.config.reset_error,
                                  None if self._batch is None else self._batch.draws)
        self._renderers: list[Renderer] | None = None

    @property
    def steps(self) -> NDArray[np.int64]:
        """Control periods since each sub-env's reset."""
        return self._columns.steps

    @steps.setter
    def steps(self, value: NDArray[np.int64]) -> None:
        self._columns.steps = value

    @property
    def state(self) -> NDArray[np.float64]:
        """Physical states, shape (num_envs, 6) (a copy)."""
        return self._columns.x.T.copy()

    @property
    def last_action(self) -> NDArray[np.float64]:
        """Excitations applied over the last step, after clipping, shape (num_envs, 2); zeros
        after a reset and on an autoreset step."""
        if self._pending_action is not None:
            a, restart = self._pending_action
            self._pending_action = None
            self._last_action = np.clip(a.reshape(self.num_envs, 2), 0.0, 1.0).astype(np.float64)
            self._last_action[restart] = 0.0
        return self._last_action

    @last_action.setter
    def last_action(self, value: NDArray[np.float64]) -> None:
        self._pending_action = None
        self._last_action = value

    @property
    def params(self) -> PlantParams:
        """The nominal plant: the design model, which also scales the observations."""
        return self.config.params

    @property
    def plant_params(self) -> list[PlantParams]:
        """The plant of each sub-env's current episode (``params`` unless randomised)."""
        return [self.params] * self.num_envs if self._batch is None else list(self._batch.plants)

    @property
    def control_dt(self) -> float:
        return self.config.control_dt

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise ValueError(f"reset_mask must be a bool array of shape ({self.num_envs},)")
        self._seed(seed)
        if self._batch is not None:
            return self._reset_variants(mask, options)
        x = self._columns.x.copy()
        if options:  # explicit start states draw nothing, exactly as in the single env
            for i in np.flatnonzero(mask):
                x[:, i] = self.config.initial_state(self._rngs[i], options)
        else:
            x[:, mask] = 0.0
            x[0, mask] = self._draws.take(np.flatnonzero(mask))
        self._columns.x = x
        self.last_action[mask] = 0.0
        self.steps[mask] = 0
        self.prev_done[mask] = False
        return self._observation(), {"state": self._columns.state_view()}

    def step(self, actions: NDArray[np.float32]) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]
    ]:
        if not self._rngs:
            raise gym.error.ResetNeeded("Call reset before step.")
        columns = self._columns
        a = columns.stepper.actions(actions, (self.num_envs, 2))
        restart = self.prev_done
        obs, reward, terminated, truncated, done, info = columns.step(a, restart, self._draws)
        self._pending_action = (a.copy(), restart)  # clipped only if last_action is read
        self.prev_done = done
        return obs, reward, terminated, truncated, info

    def _reset_variants(self, mask: NDArray[np.bool_], options: dict[str, Any]
                        ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        batch = self._batch
        assert batch is not None
        slots = np.flatnonzero(mask)
        batch.reset(slots, self._draws.take(slots), options or None)
        self._columns.x = batch.x
        self.steps = batch.steps
        self.last_action[mask] = 0.0
        self.prev_done[mask] = False
        return batch.observation(), {"state": self._columns.state_view(), **batch.info()}

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderers is None:
            fps = self.metadata["render_fps"]
            self._renderers = [Renderer(self.params, "rgb_array", fps) for _ in range(self.num_envs)]
        offsets = np.zeros(self.num_envs) if self._batch is None else self._batch.reference_offsets()
        frames = []
        states = self._columns.x.T
        for r, s, a, o in zip(self._renderers, states, self.last_action, offsets, strict=True):
            frame = r.draw(s, a, float(o))
            assert frame is not None  # an rgb_array renderer returns its frame
            frames.append(frame)
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        self._renderers = None

    def get_state(self) -> dict[str, Any]:
        """The complete state of every sub-env after the last step, as arrays and plain values
        (generators as their bit-generator states): with :meth:`set_state` a run continues
        exactly as it would have (a checkpoint's env, :mod:`mt_gym.rl.checkpoint`).

        Raises
        ------
        gymnasium.error.ResetNeeded
            Before the first reset.
        """
        if not self._rngs:
            raise gym.error.ResetNeeded("Call reset before get_state.")
        return {"x": self._columns.x.copy(), "last_action": np.array(self.last_action),
                "steps": self.steps.copy(), "prev_done": self.prev_done.copy(),
                "rngs": [r.bit_generator.state for r in self._rngs],
                "np_random": self.np_random.bit_generator.state,
                "draws": {"block": self._draws.block, "buffer": self._draws.buffer.copy(),
                          "used": self._draws.used.copy()},
                "variants": None if self._batch is None else self._batch.get_state()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned, from an env of the same configuration and
        ``num_envs`` (``ValueError`` otherwise)."""
        if len(state["rngs"]) != self.num_envs or (state["variants"] is None) != \
                (self._batch is None):
            raise ValueError("set_state: the state is of a vector env with another num_envs "
                             "or other variants")
        rngs = [generator_from_state(rng_state) for rng_state in state["rngs"]]
        self._rngs = rngs
        self._draws.attach(rngs)
        self._draws.block = int(state["draws"]["block"])
        self._draws.buffer = np.array(state["draws"]["buffer"], dtype=float)
        self._draws.used = np.array(state["draws"]["used"], dtype=np.int64)
        self.np_random.bit_generator.state = state["np_random"]
        self.steps = np.array(state["steps"], dtype=np.int64)
        self.prev_done = np.array(state["prev_done"], dtype=bool)
        self.last_action = np.array(state["last_action"], dtype=float)
        if self._batch is not None:
            self._batch.set_state(state["variants"])
            self._columns.x = self._batch.x
            self.steps = self._batch.steps
        else:
            self._columns.x = np.array(state["x"], dtype=float)

    def _seed(self, seed: int | list[int | None] | None) -> None:
        if seed is None and self._rngs:
            return
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"expected {self.num_envs} seeds, got {len(seeds)}")
        self._rngs = [np.random.default_rng(s) for s in seeds]
        if self._batch is not None:
            self._batch.seed(np.arange(self.num_envs), self._rngs)
        self._draws.attach(self._rngs)
        self._np_random, self._np_random_seed = gym.utils.seeding.np_random(
            None if seed is None else seeds[0]
        )

    def _observation(self) -> NDArray[np.float32]:
        # A reset's observation, divided in float64 and cast, as the step's; returned
        # transposed (Fortran order, as CartPoleVectorEnv's observation).
        return (self._columns.x / self.obs_scale[:, None]).astype(np.float32).T


class BlockDraws:
    """Random numbers of every sub-env, drawn from its own generator in blocks: the plain
    task's start errors ``U(-reset_error, reset_error)`` (one number a reset), or with variants
    the :attr:`VariantBatch.draws <mt_gym.envs.variant_batch.VariantBatch.draws>` uniform
    numbers of every reset (``width`` of them).

    ``Generator.uniform(low, high, size=n)`` and ``Generator.random(size=(n, width))`` return
    the same numbers as ``n`` successive calls of one reset's size, so sub-env ``i`` starts its
    episodes from exactly the numbers that the single env seeded alike draws one reset at a
    time, while the vector env makes one call per block.

    Parameters
    ----------
    reset_error : float
        Half-width of the start errors.
    width : int or None
        Uniform numbers in [0, 1) a reset takes; ``None``: one start error, as a scalar.
    """

    #: Draws kept in all, over the sub-envs: a block per sub-env of 16 to 256 resets (32 MiB, or
    #: 16 resets a sub-env if more). Each refill is a Python call, which at 65536 sub-envs of the
    #: plain task took a tenth of a step with blocks of 16 resets (now 64).
    BUFFER = 1 << 22

    def __init__(self, reset_error: float, width: int | None = None) -> None:
        self.reset_error = reset_error
        self.width = width
        self.rngs: list[np.random.Generator] = []
        self.block = 16
        self.buffer = np.zeros(self._shape(0))
        self.used = np.zeros(0, dtype=np.int64)

    def _shape(self, n: int) -> tuple[int, ...]:
        return (n, self.block) if self.width is None else (n, self.block, self.width)

    def attach(self, rngs: list[np.random.Generator]) -> None:
        self.rngs = rngs
        # Refilling a block is one generator call: large blocks make it rare (an episode under
        # random actions lasts a few tens of steps, so hundreds of sub-envs restart every step).
        self.block = self.block_size(len(rngs), 1 if self.width is None else self.width)
        self.buffer = np.zeros(self._shape(len(rngs)))
        self.used = np.full(len(rngs), self.block, dtype=np.int64)

    @classmethod
    def block_size(cls, slots: int, per_reset: int = 1) -> int:
        """Resets a block holds, for ``slots`` sub-envs of ``per_reset`` numbers a reset."""
        return max(16, min(256, cls.BUFFER // (max(slots, 1) * per_reset)))

    def take(self, index: NDArray[np.intp]) -> NDArray[np.float64]:
        """The numbers of one reset for each sub-env in ``index``: shape (len(index),), or
        (len(index), width)."""
        numbers = next_in_blocks(self.buffer, self.used, index, self._refill)
        self.used[index] += 1
        return numbers

    def _refill(self, slot: int) -> None:
        rng, r, size = self.rngs[slot], self.reset_error, self.buffer.shape[1:]
        self.buffer[slot] = rng.uniform(-r, r, size) if self.width is None else rng.random(size)

    def refill_spent(self, index: NDArray[np.intp]) -> None:
        """Refill the spent blocks of the sub-envs in ``index`` (the compiled step takes the
        numbers itself)."""
        refill_spent(self.buffer, self.used, index, self._refill)
