"""The env factory of the training pipeline.

The wrapper stack of one training env, spelled out (CleanRL's ``make_env``)::

    gym.make("AgonistAntagonist-v0", **env_kwargs)   # action space [0, 1]², TimeLimit
    -> env_wrapper entries of the hyperparameter file, in order (nothing else: the action
       wrapper, e.g. SignedExcitation, is one of them, as rl-baselines3-zoo builds it)
    -> stable_baselines3 Monitor                      # episode returns for the logs

and, over the ``n_envs`` copies, SB3's ``DummyVecEnv`` and, if the file asks for it,
``VecNormalize`` (its statistics are saved with the agent as ``vecnormalize.pkl`` for the zoo
and ``vecnormalize.npz`` for mt_gym's loader).

With ``n_envs >= NATIVE_MIN_ENVS`` the same stack is built on the native vector env instead,
where it is faster (``mt-gym bench-env``: PPO through the adapter ran 1.1-1.3x DummyVecEnv's
steps/s at 8 envs and 1.4-1.6x at 64, and slower at 1)::

    SB3VecEnv(n_envs, **env_kwargs)                         # one batched exact step
    -> vector versions of the env_wrapper entries          # mt_gym.rl.vec_wrappers
    -> VecMonitor, VecNormalize

Sub-env ``i`` is seeded ``seed + i`` either way, so both stacks see the same episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym

from ..ids import ENV_ID
from .hyperparams import ZooHyperparams, make_env_kwargs
from .wrappers import WRAPPERS

__all__ = ["make_training_vec_env", "make_eval_env", "NATIVE_MIN_ENVS", "native_supported"]

#: Fewest training envs for which the native vector env is the faster stack.
NATIVE_MIN_ENVS = 8


def make_training_env(
    hyperparams: ZooHyperparams,
    seed: int,
    index: int = 0,
    monitor_dir: str | Path | None = None,
) -> Callable[[], gym.Env]:
    """A thunk building training env ``index`` (seeded ``seed + index`` on its first reset by
    the vector env) with the wrapper stack of the module docstring."""

    def thunk() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        import mt_gym  # noqa: F401  (registers the id)

        env = gym.make(hyperparams.env_id, **make_env_kwargs(hyperparams.env_kwargs))
        for name, kwargs in hyperparams.env_wrapper:
            env = WRAPPERS[name](env, **kwargs)
        filename = None if monitor_dir is None else str(Path(monitor_dir) / str(index))
        env = Monitor(env, filename)
        env.action_space.seed(seed + index)
        return env

    return thunk


def native_supported(hyperparams: ZooHyperparams) -> bool:
    """Whether the training stack can be built on the native vector env."""
    from ..ids import ENV_IDS
    from .vec_wrappers import VEC_WRAPPERS

    return hyperparams.env_id in ENV_IDS and all(name in VEC_WRAPPERS
                                                 for name, _ in hyperparams.env_wrapper)


def _native_vec_env(hyperparams: ZooHyperparams, monitor_dir: str | Path | None) -> Any:
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor

    from ..ids import ENV_IDS
    from .sb3_vec_env import SB3VecEnv
    from .vec_wrappers import VEC_WRAPPERS

    # the registered variant's kwargs, as gym.make would pass them to the single env
    kwargs = {**ENV_IDS[hyperparams.env_id], **make_env_kwargs(hyperparams.env_kwargs)}
    venv: VecEnv = SB3VecEnv(hyperparams.n_envs, **kwargs)
    for name, kwargs in hyperparams.env_wrapper:
        venv = VEC_WRAPPERS[name](venv, **kwargs)
    filename = None if monitor_dir is None else str(Path(monitor_dir) / "vec")
    return VecMonitor(venv, filename)


def make_training_vec_env(
    hyperparams: ZooHyperparams,
    seed: int,
    monitor_dir: str | Path | None = None,
    native: bool | None = None,
) -> Any:
    """The ``n_envs`` training envs, seeded ``seed, seed + 1, …``, wrapped in ``VecNormalize``
    when the hyperparameters ask for it (not yet loaded from a run).

    ``native=None`` picks the native vector env when it is supported and faster (module
    docstring); True or False forces one stack."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    if native is None:
        native = hyperparams.n_envs >= NATIVE_MIN_ENVS and native_supported(hyperparams)
    if native:
        venv = _native_vec_env(hyperparams, monitor_dir)
    else:
        venv = DummyVecEnv([make_training_env(hyperparams, seed, i, monitor_dir)
                            for i in range(hyperparams.n_envs)])
    venv.seed(seed)
    if hyperparams.normalize is not None:
        kwargs = dict(hyperparams.normalize)
        kwargs.setdefault("gamma", float(hyperparams.algo_kwargs.get("gamma", 0.99)))
        venv = VecNormalize(venv, **kwargs)
    return venv


#: What the validation env keeps of a training env's arguments: the control period and limits
#: and, for a tracking agent, its reference (the task it was trained for) with the start range
#: the reference's offset is checked against, and for an agent trained under an observation
#: delay, the delay (a range keeps drawing it per episode, from the validation seeds): the
#: checkpoint kept is then the best under the delay it was trained for. Never the disturbances
#: or the sensor noise, nor the plant randomisation unless asked (:data:`VALIDATION_PLANTS`),
#: so every agent is compared on the nominal plant by default, and never the horizon:
#: validation episodes last the benchmark's horizon (that of :class:`mt_gym.cost.BenchmarkCost`),
#: however long the training episodes are.
EVAL_KWARGS = ("control_dt", "termination_limits", "reference", "reset_error",
               "observation_delay")
#: Where agents are validated: ``"nominal"``, the plant above, or ``"training"``, which also
#: keeps the training env's plant randomisation, so that each validation episode draws its
#: plant as a training episode does (from the validation seed: the same plants at every
#: validation), for a family meant to hold under mismatch.
VALIDATION_PLANTS = ("nominal", "training")


def check_validation_plants(plants: str) -> str:
    """``plants`` if it is one of :data:`VALIDATION_PLANTS`, else ValueError naming the
    setting (``validate_on``)."""
    if plants not in VALIDATION_PLANTS:
        raise ValueError(f"validate_on must be one of {VALIDATION_PLANTS}, got {plants!r}")
    return plants


def make_eval_env(env_kwargs: dict[str, Any] | None = None, env_id: str = ENV_ID,
                  plants: str = "nominal") -> gym.Env:
    """The env on which agents are validated: the plain env (action space [0, 1]², default
    reward, no shaping) with the :data:`EVAL_KWARGS` of ``env_id``'s registered arguments and
    of ``env_kwargs`` (``env_kwargs`` wins). An agent of ``AgonistAntagonistRandomized-v0`` is
    validated on the nominal plant, an agent of ``AgonistAntagonistTracking-v0`` on the
    tracking task, with its reference in the observation. ``plants="training"``
    (:data:`VALIDATION_PLANTS`) keeps the randomisation of the plant as well.

    Raises
    ------
    ValueError
        For an ``env_id`` that is not one of :data:`mt_gym.ENV_IDS`, or ``plants`` not one of
        :data:`VALIDATION_PLANTS`.
    """
    from ..ids import ENV_IDS

    if env_id not in ENV_IDS:
        raise ValueError(f"env_id {env_id!r} is not one of {sorted(ENV_IDS)}")
    check_validation_plants(plants)
    merged = {**ENV_IDS[env_id], **(env_kwargs or {})}
    kept = EVAL_KWARGS + (("randomization",) if plants == "training" else ())
    kwargs = {k: v for k, v in merged.items() if k in kept}
    return gym.make(ENV_ID, **make_env_kwargs(kwargs))
