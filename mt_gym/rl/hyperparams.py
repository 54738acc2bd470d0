"""rl-baselines3-zoo hyperparameter files: ``agents/hyperparams/{algo}.yml`` keyed by env id.

A file maps an env id to its settings, exactly as the zoo reads them, so that
``python -m rl_zoo3.train --gym-packages mt_gym -conf agents/hyperparams/ppo.yml`` trains on it
unchanged::

    AgonistAntagonist-v0:
      n_envs: 8
      n_timesteps: !!float 1e6
      policy: MlpPolicy
      normalize: {norm_obs: true, norm_reward: true}
      env_wrapper:
        - mt_gym.rl.wrappers.PrecisionReward: {band: 0.001, band_bonus: 0.1}
        - mt_gym.rl.wrappers.SignedExcitation
      env_kwargs:
        reward_weights: {error: 1.0, velocity: 0.0, effort: 0.01}
      policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh)"
      learning_rate: lin_3e-4
      n_steps: 512

Everything not listed in :data:`PIPELINE_KEYS` goes to the algorithm's constructor. The zoo
``eval`` s ``policy_kwargs`` (and a string ``normalize``); mt_gym reads the file with
``yaml.safe_load`` and parses those strings with
:func:`mt_gym.rl.zoo_format.parse_python_kwargs` (literals, ``dict(...)`` and
``nn.<activation>`` only; a plain mapping with ``activation_fn: tanh`` is accepted too), and
``env_wrapper`` may name only wrappers of :data:`mt_gym.rl.wrappers.WRAPPERS`, so a
hyperparameter file cannot run code. The wrappers are the whole stack: nothing is added
implicitly (:mod:`mt_gym.rl.env_factory`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..checks import require_int, require_positive
from ..envs.config import EnvKwargs, episode_steps
from ..ids import ENV_IDS
from ..task import RewardWeights, TerminationLimits
from .zoo_format import ACTIVATIONS as _ACTIVATIONS

__all__ = ["load_hyperparams", "parse_hyperparams", "make_env_kwargs", "default_hyperparams_path",
           "read_yaml"]

#: Keys the pipeline consumes; all others are constructor arguments of the algorithm.
PIPELINE_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_wrapper", "env_kwargs",
                 "policy_kwargs")
#: Names accepted for ``policy_kwargs.activation_fn`` -> ``torch.nn`` class name.
ACTIVATIONS = _ACTIVATIONS
_NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
#: The env keyword arguments a file may set: all of :class:`~mt_gym.envs.config.EnvKwargs` but
#: the plant parameters and the render mode (the variants as mappings).
_ENV_KWARGS = tuple(k for k in EnvKwargs.names() if k not in ("params", "render_mode"))


def default_hyperparams_path(algo: str) -> Path:
    """``hyperparams/{algo}.yml`` of the shipped agents (package data,
    :func:`mt_gym.rl.zoo.shipped_agents_dir`), wherever the package is installed."""
    from .zoo import shipped_agents_dir

    return shipped_agents_dir() / "hyperparams" / f"{algo}.yml"


@dataclass(frozen=True)
class ZooHyperparams:
    """One env's section of a zoo hyperparameter file, validated.

    Attributes
    ----------
    env_id, algo : str
    n_envs : int
        Parallel training envs.
    n_timesteps : int
        Default training budget [env steps].
    policy : str
        SB3 policy name (``MlpPolicy``).
    normalize : dict or None
        ``VecNormalize`` keyword arguments, or ``None`` for no normalisation.
    env_wrapper : list of (str, dict)
        Wrapper names of :data:`mt_gym.rl.wrappers.WRAPPERS` and their keyword arguments,
        applied in order over the plain env (the whole stack: nothing implicit).
    env_kwargs : dict
        ``gym.make`` keyword arguments as written in the file (plain YAML values).
    policy_kwargs : dict
        As written in the file, a zoo string parsed to a mapping (``activation_fn`` a name).
    algo_kwargs : dict
        Everything else, for the algorithm's constructor (``learning_rate`` may be
        ``"lin_<float>"``: linear decay to 0).
    raw : dict
        The section as read, for the run's ``config.yml``.
    """

    env_id: str
    algo: str
    n_envs: int
    n_timesteps: int
    policy: str
    normalize: dict[str, Any] | None
    env_wrapper: list[tuple[str, dict[str, Any]]]
    env_kwargs: dict[str, Any]
    policy_kwargs: dict[str, Any]
    algo_kwargs: dict[str, Any]
    raw: dict[str, Any] = field(repr=False)


def _positive_int(name: str, value: Any) -> int:
    # the zoo's files write budgets as floats (``n_timesteps: !!float 1e6``)
    return require_int(name, value, 1, whole_float=True)


def _normalize(value: Any) -> dict[str, Any] | None:
    if isinstance(value, str):  # the zoo's Python form, "dict(norm_obs=True, ...)"
        from .zoo_format import parse_python_kwargs

        value = parse_python_kwargs(value, "normalize")
    if value is None or value is False:
        return None
    if value is True:
        return {"norm_obs": True, "norm_reward": True}
    if not isinstance(value, dict):
        raise ValueError(f"normalize must be true, false or a mapping, got {value!r}")
    unknown = sorted(set(value) - set(_NORMALIZE_KEYS))
    if unknown:
        raise ValueError(f"normalize has unknown keys {unknown}; valid: {list(_NORMALIZE_KEYS)}")
    return dict(value)


def _wrappers(value: Any) -> list[tuple[str, dict[str, Any]]]:
    from .wrappers import WRAPPERS

    if value is None:
        return []
    items = value if isinstance(value, list) else [value]
    out = []
    for item in items:
        kwargs: Any
        if isinstance(item, str):
            name, kwargs = item, {}
        elif isinstance(item, dict) and len(item) == 1:
            name, kwargs = next(iter(item.items()))
            kwargs = {} if kwargs is None else kwargs
        else:
            raise ValueError(f"env_wrapper entries must be a name or {{name: kwargs}}, got {item!r}")
        if name not in WRAPPERS:
            raise ValueError(f"env_wrapper {name!r} is not one of {sorted(WRAPPERS)}")
        if not isinstance(kwargs, dict):
            raise ValueError(f"env_wrapper {name!r} arguments must be a mapping, got {kwargs!r}")
        out.append((name, dict(kwargs)))
    from .wrappers import action_kwargs, action_map

    names = [name for name, _ in out]
    action_map(names, action_kwargs(out))  # at most one action wrapper, with its arguments
    return out


def _check_tracking_history(wrappers: list[tuple[str, dict[str, Any]]], env_id: str,
                            env_kwargs: dict[str, Any]) -> None:
    """Refuse ``LastExcitation`` with ``ResidualTrackingLQR`` on a task without a reference:
    the tracking residual reads the reference at entries 6 and 7, which on a 6-entry task are
    the last excitations (with a reference they follow it, at 8 and 9)."""
    names = {name for name, _ in wrappers}
    if {"mt_gym.rl.wrappers.LastExcitation", "mt_gym.rl.wrappers.ResidualTrackingLQR"} \
            <= names and {**ENV_IDS.get(env_id, {}), **env_kwargs}.get("reference") is None:
        raise ValueError("env_wrapper: LastExcitation with ResidualTrackingLQR needs a "
                         "reference in env_kwargs (e.g. reference: {kind: random}), or use "
                         "ResidualLQR with LastExcitation")


def _policy_kwargs(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if isinstance(value, str):  # the zoo's Python form, "dict(net_arch=[64], ...)"
        from .zoo_format import parse_python_kwargs

        value = parse_python_kwargs(value, "policy_kwargs")
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must be a mapping, got {value!r}")
    act = value.get("activation_fn")
    if act is not None and str(act).lower().removeprefix("nn.") not in \
            {**ACTIVATIONS, **{v.lower(): v for v in ACTIVATIONS.values()}}:
        raise ValueError(f"policy_kwargs.activation_fn {act!r} is not one of {sorted(ACTIVATIONS)}")
    return dict(value)


def make_env_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``gym.make`` arguments from a file's ``env_kwargs``: mappings become
    :class:`~mt_gym.task.RewardWeights` / :class:`~mt_gym.task.TerminationLimits`, and
    ``max_episode_steps`` is set from ``horizon / control_dt``.

    Raises
    ------
    ValueError
        For an unknown key, or invalid values (the dataclasses name the field).
    """
    unknown = sorted(set(env_kwargs) - set(_ENV_KWARGS))
    if unknown:
        raise ValueError(f"env_kwargs has unknown keys {unknown}; valid: {list(_ENV_KWARGS)}")
    out: dict[str, Any] = dict(env_kwargs)
    for key, kind in (("reward_weights", RewardWeights), ("termination_limits", TerminationLimits)):
        if key in out:
            value = out[key]
            if not isinstance(value, dict):
                raise ValueError(f"env_kwargs.{key} must be a mapping, got {value!r}")
            try:
                out[key] = kind(**value)
            except TypeError as exc:
                raise ValueError(f"env_kwargs.{key}: {exc}") from None
    control_dt = require_positive("env_kwargs.control_dt", out.get("control_dt", 0.01))
    horizon = require_positive("env_kwargs.horizon", out.get("horizon", 3.0))
    try:
        out["max_episode_steps"] = episode_steps(horizon, control_dt)
    except ValueError as exc:
        raise ValueError(f"env_kwargs: {exc}") from None
    return out


def parse_hyperparams(data: Any, env_id: str, algo: str) -> ZooHyperparams:
    """Validate the ``env_id`` section of a parsed hyperparameter file (see module docstring).

    Raises
    ------
    ValueError
        If the section is missing or a field is invalid; the message names it.
    """
    if not isinstance(data, dict) or env_id not in data:
        keys = sorted(data) if isinstance(data, dict) else []
        raise ValueError(f"hyperparameters for env id {env_id!r} not found (has {keys})")
    section = data[env_id]
    if not isinstance(section, dict):
        raise ValueError(f"{env_id}: expected a mapping, got {section!r}")
    raw = copy.deepcopy(section)
    for key in ("n_timesteps", "policy"):
        if key not in section:
            raise ValueError(f"{env_id}: {key} is required")
    policy = section["policy"]
    if not isinstance(policy, str):
        raise ValueError(f"policy must be a policy name, got {policy!r}")
    env_kwargs = section.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"env_kwargs must be a mapping, got {env_kwargs!r}")
    gym_kwargs = make_env_kwargs(env_kwargs)  # validate now, not at the first env
    algo_kwargs = {k: v for k, v in section.items() if k not in PIPELINE_KEYS}
    lr = algo_kwargs.get("learning_rate")
    if isinstance(lr, str):
        try:
            ok = lr.startswith("lin_") and float(lr[4:]) > 0
        except ValueError:
            ok = False
        if not ok:
            raise ValueError(f"learning_rate must be a number or 'lin_<float>', got {lr!r}")
    wrappers = _wrappers(section.get("env_wrapper"))
    _check_tracking_history(wrappers, env_id, env_kwargs)
    hp = ZooHyperparams(
        env_id=env_id,
        algo=algo,
        n_envs=_positive_int("n_envs", section.get("n_envs", 1)),
        n_timesteps=_positive_int("n_timesteps", section["n_timesteps"]),
        policy=policy,
        normalize=_normalize(section.get("normalize")),
        env_wrapper=wrappers,
        env_kwargs=dict(env_kwargs),
        policy_kwargs=_policy_kwargs(section.get("policy_kwargs")),
        algo_kwargs=algo_kwargs,
        raw=raw,
    )
    from .hp_checks import check_values

    try:
        check_values(hp, gym_kwargs)  # the values, before any work starts
    except ValueError as exc:
        raise ValueError(f"{env_id}: {exc}") from None
    return hp


def read_yaml(path: str | Path) -> Any:
    """``yaml.safe_load`` of the file ``path``; invalid YAML raises ValueError naming it."""
    with open(path, encoding="utf-8") as f:
        try:
            return yaml.safe_load(f)
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None


def load_hyperparams(path: str | Path, env_id: str, algo: str) -> ZooHyperparams:
    """Read ``path`` with ``yaml.safe_load`` and validate its ``env_id`` section; an error
    names the file and the field."""
    data = read_yaml(path)
    try:
        return parse_hyperparams(data, env_id, algo)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
