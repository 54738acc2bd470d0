"""``AgonistAntagonist-v0``: the paper's plant as a Gymnasium environment."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..plant import PlantParams
from ..task import observation_scale
from .columns import Columns, NoDraws, entry_zero
from .config import env_settings, single_spaces
from .rendering import Renderer

__all__ = ["AgonistAntagonistEnv", "plant_env"]

#: The single env never restarts a column: it resets itself, from its own generator.
_NO_RESTART = np.zeros(1, dtype=bool)
_NO_RESTART.flags.writeable = False


class AgonistAntagonistEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    r"""
    ## Description

    A mass ``M`` on a line, pushed by two Zajac (1989, case I) musculotendon actuators in an
    agonist-antagonist pair, as in Salinas-Avila and Moreno-Valenzuela, "Switched Control of
    Mechanical Systems by Using Musculotendon Actuators". The agent sets the two neural
    excitations and must bring the position error ``x̃1 = xd - x1`` to zero. The dynamics are the
    paper's eq. (14), exactly:

    ```
    d x̃1/dt = -x2
    d x2/dt  = (F1 - F2 - Fv x2) / M                         eq. (8)
    d F1/dt  =  k1 x2 + g1 a1 - b1 F1                         eq. (6), muscle 1
    d F2/dt  = -k2 x2 + g2 a2 - b2 F2                         eq. (6), muscle 2
    d ap/dt  = (c3p - c2p ap) up - c1p ap,  p = 1, 2          eq. (1)
    ```

    with ``k = 30 F0M/LsT``, ``b = 30 Vm/LsT``, ``g = 30 F0M Vm/LsT``, ``Vm = L0M/τc``,
    ``β = τact/τdact``, ``c1 = β/τact``, ``c2 = (1-β)/τact``, ``c3 = 1/τact``. The excitations are
    held constant over each control period and the state is advanced by the exact
    zero-order-hold solution of eq. (14) (no numerical integrator). Open loop the plant is
    unstable (eigenvalue near +19.2 1/s: the tendons act as a negative damper), and the
    excitations are one-sided, so braking needs the antagonist.

    ## Action Space

    `Box(0.0, 1.0, (2,), float32)`, held for one control period. Finite values outside [0, 1]
    are clipped; NaN, Inf or a wrong shape raise `ValueError` and leave the state untouched.

    | Num | Action                        | Min | Max |
    |-----|-------------------------------|-----|-----|
    | 0   | excitation `u1` of actuator 1 | 0   | 1   |
    | 1   | excitation `u2` of actuator 2 | 0   | 1   |

    ## Observation Space

    `Box(low, high, (6,), float32)`: the physical state divided by `env.unwrapped.obs_scale`
    (also in the table), so `obs * obs_scale` recovers it. The float64 physical state is
    `info["state"]`. Bounds are twice the termination limits, so only a terminal observation can
    be clipped.

    | Num | Observation              | Scale (default)     | Min | Max | Unit of state |
    |-----|--------------------------|---------------------|-----|-----|---------------|
    | 0   | error `x̃1 = xd - x1`     | `e_s` = 0.13515 m   | -2  | 2   | m             |
    | 1   | velocity `x2`            | 1 m/s               | -10 | 10  | m/s           |
    | 2   | tendon force `F1T`       | `F0M_1` = 101.58 N  | -10 | 10  | N             |
    | 3   | tendon force `F2T`       | `F0M_2` = 101.58 N  | -10 | 10  | N             |
    | 4   | activation `a1`          | 1                   | 0   | 1   | -             |
    | 5   | activation `a2`          | 1                   | 0   | 1   | -             |
    | 6   | tracking only: `r(t)/e_s` | `e_s`              | -2  | 2   | m             |
    | 7   | tracking only: `dr/dt`    | 1 m/s              | -10 | 10  | m/s           |

    ## Variants

    Keyword arguments, all off by default (then the env is exactly the paper's task). Each works
    alone or with the others, in this env and in the vector env (per sub-env); see
    `mt_gym.variants` for the exact definitions. The registered ids
    `AgonistAntagonistTracking-v0` (`reference={"kind": "random"}, reset_error=0.05`) and
    `AgonistAntagonistRandomized-v0` (`randomization=True`) are this class with those arguments.

    * **Tracking**, `reference`: the target moves, `xd(t) = xd + r(t)`, with `r` a
      `StepReference`, `SineReference` or `RandomReference` (smooth random, drawn per
      episode). The error keeps the paper's definition `x̃1 = xd(t) - x1` (state and reward),
      termination still applies to the position `x1`, and the observation gains `r/e_s` and
      `dr/dt`. `info["reference_offset"]`, `info["reference_rate"]`.
    * **Domain randomisation**, `randomization`: a `ParameterRandomization` (or `True` for its
      defaults) scales `M`, `Fv` and each muscle's `F0M`, `τact`, `τdact`, `LsT` by factors
      drawn at every reset from `np_random`; `ParameterRandomization.mismatch(mass=2.0)` gives a
      fixed mismatch. `params` stays the nominal plant and scales the observations;
      `env.unwrapped.plant_params` and `info["params"]` give the episode's plant.
    * **External force** on the mass, `disturbance`: `Disturbance("impulse" | "step" |
      "noise", magnitude, start, duration)`, held over each control period and added exactly to
      the step. `info["disturbance_force"]` [N] or `info["disturbance_impulse"]` [N s].
    * **Imperfect sensing**: `observation_noise` (Gaussian, σ in observation units, one value or
      six) on the six sensor entries, and `observation_delay` (whole control periods) of them;
      `observation_delay=[low, high]` draws the delay per episode from `{low, …, high}` (after
      the other reset draws; `info["observation_delay"]` holds it).
      Noisy observations are clipped to the space; `info["state"]` stays the true state.

    ## Rewards

    `reward = -(w_e (x̃1/e_s)^2 + w_v (x2/1 m/s)^2 + w_u (u1^2 + u2^2))` on the state at the end
    of the step, with `RewardWeights` (default `w_e = 1, w_v = 0.1, w_u = 0.01`), so every
    non-terminal step's reward lies in `[-(w_e + 25 w_v + 2 w_u), 0]` (O(1)). A terminating
    step is additionally charged `w_e` for every step left in the horizon, as if the error had
    stayed at its bound: leaving the feasible range is never cheaper than staying in it.
    `info` holds `cost_error`, `cost_velocity`, `cost_effort` and `cost_termination`.

    ## Starting State

    At rest (`x2 = F1 = F2 = a1 = a2 = 0`) with `x̃1 ~ U(-reset_error, reset_error)`,
    `reset_error = 0.1 m` by default, drawn from `self.np_random`. `reset(options={"error": e})`
    starts at rest with error `e` [m]; `reset(options={"state": x})` starts at the exact 6-state
    `x` (SI units, activations in [0, 1], inside the termination limits). With variants the
    start error is relative to the target at `t = 0`, and a reset draws from `np_random`, in
    this order: the plant, the start state, the reference, the delay (each only if its
    variant draws), always as many numbers of one `np_random.random` call (the start error
    `-e + 2e U` of a uniform `U`, also when options give the start). The noise comes from a
    generator of its own, seeded from `np_random` when the env is seeded.

    ## Episode End

    ### Termination
    The mass leaves its feasible range (both fibre lengths within [0.5, 1.5] L0M: with the
    default `L` and `xd`, `|x̃1| > 0.13515 m`), or the state diverges: `|x2| > 5 m/s`,
    `|FpT| > 5 F0M_p` or a non-finite value (`TerminationLimits`).

    ### Truncation
    After `horizon` seconds, `round(horizon / control_dt)` steps (300 for the defaults: 3 s at
    10 ms), by `mt_gym.envs.HorizonLimit`: a `TimeLimit` whose count the registered ids derive
    from the env's own `horizon` and `control_dt` (their entry point wraps the env in it), so
    `gym.make("AgonistAntagonist-v0", control_dt=0.001, horizon=0.5)` truncates after 500
    steps and `env.spec.max_episode_steps` says so. There is no need to pass
    `max_episode_steps`; if you do, Gymnasium adds its own `TimeLimit` outside, which can only
    shorten the episode (the vector env, which receives the number itself, refuses one that
    disagrees with the horizon). The env itself never truncates.

    ## Arguments

    ```python
    import gymnasium as gym, mt_gym
    env = gym.make("AgonistAntagonist-v0", control_dt=0.01, horizon=3.0)
    ```

    | Parameter            | Type                | Default              | Description |
    |----------------------|---------------------|----------------------|-------------|
    | `params`             | `PlantParams`       | paper's values       | plant (masses, muscles, `L`, `xd`) |
    | `control_dt`         | float               | 0.01                 | control period [s] |
    | `horizon`            | float               | 3.0                  | episode length [s] |
    | `reward_weights`     | `RewardWeights`     | `(1.0, 0.1, 0.01)`   | cost weights |
    | `termination_limits` | `TerminationLimits` | `(5.0, 5.0)`         | divergence limits |
    | `reset_error`        | float               | 0.1                  | half-width of the start error [m] |
    | `render_mode`        | str or None         | None                 | `"human"` or `"rgb_array"` |
    | `reference`          | `Reference`, dict   | None                 | tracking target `r(t)` |
    | `randomization`      | `ParameterRandomization`, dict, bool | None | per-episode plant |
    | `disturbance`        | `Disturbance`, dict | None                 | external force on the mass |
    | `observation_noise`  | float or 6 floats   | 0.0                  | sensor noise σ (obs units) |
    | `observation_delay`  | int or [low, high]  | 0                    | sensor delay [periods] |

    ## Version History

    * v0: Initial version. The variants are keyword arguments that default to off, so they
      leave the v0 task unchanged.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    observation_space: gym.spaces.Box[np.float32]
    action_space: gym.spaces.Box[np.float32]

    def __init__(self, **kwargs: Any) -> None:
        """Keyword arguments: :class:`~mt_gym.envs.config.EnvKwargs` (the Arguments table)."""
        self.config, self.variants, self.render_mode = env_settings(
            kwargs, self.metadata["render_modes"])
        # the vector env's step with one column (mt_gym.envs.columns): the same bits
        self._columns = Columns(self.config, self.variants, 1, single=True)
        self._batch = self._columns.batch
        self.obs_scale = observation_scale(self.config.params)
        self.observation_space = self._columns.stepper.observation_space
        _, self.action_space = single_spaces(self.config)
        self._draws = NoDraws()
        self._started = False
        self._action: Any = None  # the last step's action as the step read it (None: zeros)
        self._renderer: Renderer | None = None
        #: The generator the variants' noise stream was last seeded from (VariantBatch.seed).
        self._seeded: np.random.Generator | None = None

    @property
    def params(self) -> PlantParams:
        """The nominal plant: the design model, which also scales the observations."""
        return self.config.params

    @property
    def plant_params(self) -> PlantParams:
        """The plant of the current episode (``params`` unless randomised)."""
        return self.params if self._batch is None else self._batch.plants[0]

    @property
    def control_dt(self) -> float:
        """Control period ``h`` [s]: each step holds its action over it (zero-order hold)."""
        return self.config.control_dt

    @property
    def max_episode_steps(self) -> int:
        """Number of control periods in the horizon."""
        return self.config.max_episode_steps

    @property
    def _elapsed_steps(self) -> int:
        return int(self._columns.steps[0])

    @property
    def state(self) -> NDArray[np.float64] | None:
        """Physical state (a copy), or None before the first reset."""
        return self._columns.x[:, 0].copy() if self._started else None

    @property
    def last_action(self) -> NDArray[np.float64]:
        """Excitations applied over the last step, after clipping (zeros after reset)."""
        if self._action is None:
            return np.zeros(2)
        return np.clip(np.asarray(self._action, dtype=np.float64).reshape(2), 0.0, 1.0)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        columns = self._columns
        if self._batch is None:
            columns.x = self.config.initial_state(self.np_random, options)[:, None]
            columns.steps = np.zeros(1, dtype=np.int64)
            obs = (columns.x[:, 0] / self.obs_scale).astype(np.float32)
        else:
            rng = self.np_random
            if seed is not None or rng is not self._seeded:  # seeded, or a new generator
                self._batch.seed([0], [rng])
                self._seeded = rng
            self._batch.reset([0], rng.random((1, self._batch.draws)), options)
            columns.x, columns.steps = self._batch.x, self._batch.steps
            obs = self._batch.observation()[0]
        self._started = True
        self._action = None
        if self.render_mode == "human":
            self.render()
        return obs, {"state": columns.x[:, 0].copy(), **self._variant_info()}

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise gym.error.ResetNeeded("Call reset before step.")
        columns = self._columns
        a = columns.stepper.actions(action, (2,))
        obs, reward, terminated, _, _, info = columns.step(a, _NO_RESTART, self._draws)
        self._action = a.tolist()  # not the array: the caller may reuse it
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info  # never truncated here: HorizonLimit does

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; create the env with "
                'gym.make("AgonistAntagonist-v0", render_mode="rgb_array")'
            )
            return None
        if not self._started:
            raise gym.error.ResetNeeded("Call reset before render.")
        if self._renderer is None:
            self._renderer = Renderer(self.params, self.render_mode, self.metadata["render_fps"])
        offset = 0.0 if self._batch is None else float(self._batch.reference_offsets()[0])
        return self._renderer.draw(self._columns.x[:, 0].copy(), self.last_action, offset)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def get_state(self) -> dict[str, Any]:
        """The env's complete state after the last step, as arrays and plain values (the
        generator as its bit-generator state): with :meth:`set_state` an episode continues
        exactly as it would have (a checkpoint's env, :mod:`mt_gym.rl.checkpoint`). Before the
        first reset there is none: ``gymnasium.error.ResetNeeded``."""
        if not self._started:
            raise gym.error.ResetNeeded("Call reset before get_state.")
        return {"x": self._columns.x[:, 0].copy(), "u": self.last_action,
                "elapsed_steps": int(self._columns.steps[0]),
                "np_random": self.np_random.bit_generator.state,
                "variants": None if self._batch is None else self._batch.get_state()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned, from an env of the same configuration
        (``ValueError`` otherwise)."""
        if (state["variants"] is None) != (self._batch is None):
            raise ValueError("set_state: the state is of an env with other variants")
        self.np_random.bit_generator.state = state["np_random"]
        columns = self._columns
        if self._batch is not None:
            self._batch.set_state(state["variants"])
            self._seeded = self.np_random  # the noise stream continues from the state
        columns.x = np.array(state["x"], dtype=float).reshape(6, 1)
        columns.steps = np.array([int(state["elapsed_steps"])], dtype=np.int64)
        self._action = np.array(state["u"], dtype=float)
        self._started = True

    def _variant_info(self) -> dict[str, Any]:
        if self._batch is None:
            return {}
        return {key: entry_zero(value) for key, value in self._batch.info().items()}

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # pygame surfaces do not pickle
        return state


def plant_env(env: gym.Env) -> AgonistAntagonistEnv:
    """The :class:`AgonistAntagonistEnv` under ``env``'s wrappers (``env.unwrapped``), for the
    wrappers and rollouts that read its plant (``control_dt``, ``last_action``, ``params``).

    Raises
    ------
    TypeError
        If ``env`` does not wrap an :class:`AgonistAntagonistEnv`.
    """
    base = env.unwrapped
    if not isinstance(base, AgonistAntagonistEnv):
        raise TypeError(f"expected an mt_gym AgonistAntagonistEnv (possibly wrapped), got "
                        f"{type(base).__name__}")
    return base
