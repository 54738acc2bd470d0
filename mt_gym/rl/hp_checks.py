"""The values of a hyperparameter section, checked before any work starts.

:func:`mt_gym.rl.hyperparams.parse_hyperparams` checks the section's shape (required keys,
wrappers by name, env keyword names); :func:`check_values` checks what it holds: every
algorithm key is one this pipeline passes on (:data:`ALGO_KEYS`), of the right type and range,
the normalisation's clip bounds positive, the network sizes positive, and the env with its
wrappers constructible from the file's ``env_kwargs``. Each error names the field.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..checks import interval, is_integer, is_real

__all__ = []

Check = Callable[[Any], str]  # '' when the value is valid, else what it must be


def _real(value: Any) -> bool:
    return is_real(value) and math.isfinite(value)


def _int(value: Any) -> bool:
    # the zoo's files write counts as floats too (``!!float 1e6``)
    return is_integer(value, whole_float=True)


def int_at_least(low: int) -> Check:
    return lambda v: "" if _int(v) and v >= low else f"an integer{interval(low)}"


def real_in(low: float, high: float, low_open: bool = False, high_open: bool = False) -> Check:
    def check(v: Any) -> str:
        ok = _real(v) and (v > low if low_open else v >= low) and (v < high if high_open
                                                                    else v <= high)
        return "" if ok else f"a finite number{interval(low, high, low_open, high_open)}"
    return check


def positive(v: Any) -> str:
    return "" if _real(v) and v > 0 else f"a finite number{interval(0, low_open=True)}"


def non_negative(v: Any) -> str:
    return "" if _real(v) and v >= 0 else f"a finite number{interval(0)}"


def boolean(v: Any) -> str:
    return "" if isinstance(v, (bool, np.bool_)) else "true or false"


def optional(check: Check) -> Check:
    return lambda v: "" if v is None else check(v)


def learning_rate(v: Any) -> str:
    if isinstance(v, str):
        try:
            return "" if v.startswith("lin_") and float(v[4:]) > 0 else "a positive number or 'lin_<float>'"
        except ValueError:
            return "a positive number or 'lin_<float>'"
    return positive(v) and "a positive number or 'lin_<float>'"


def sac_ent_coef(v: Any) -> str:
    if v == "auto":
        return ""
    if isinstance(v, str) and v.startswith("auto_"):
        try:
            return "" if float(v[5:]) > 0 else "'auto', 'auto_<positive float>' or a number > 0"
        except ValueError:
            pass
        return "'auto', 'auto_<positive float>' or a number > 0"
    return positive(v) and "'auto', 'auto_<positive float>' or a number > 0"


def train_freq(v: Any) -> str:
    if _int(v) and v >= 1:
        return ""
    if isinstance(v, (list, tuple)) and len(v) == 2 and _int(v[0]) and v[0] >= 1 \
            and v[1] in ("step", "episode"):
        return ""
    return "an integer >= 1 or [n, 'step' | 'episode']"


def gradient_steps(v: Any) -> str:
    return "" if _int(v) and (v >= 1 or v == -1) else "an integer >= 1, or -1"


def target_entropy(v: Any) -> str:
    return "" if v == "auto" or _real(v) else "'auto' or a number"


_COMMON: dict[str, Check] = {
    "learning_rate": learning_rate, "gamma": real_in(0, 1, low_open=True),
    "batch_size": int_at_least(1), "use_sde": boolean, "sde_sample_freq": int_at_least(-1),
    "stats_window_size": int_at_least(1),
}
#: The constructor arguments a file may give each algorithm, and what each must be.
ALGO_KEYS: dict[str, dict[str, Check]] = {
    "ppo": {**_COMMON, "n_steps": int_at_least(1), "n_epochs": int_at_least(1),
            "gae_lambda": real_in(0, 1), "clip_range": positive,
            "clip_range_vf": optional(positive), "normalize_advantage": boolean,
            "ent_coef": non_negative, "vf_coef": non_negative, "max_grad_norm": positive,
            "target_kl": optional(positive)},
    "sac": {**_COMMON, "buffer_size": int_at_least(1), "learning_starts": int_at_least(0),
            "tau": real_in(0, 1, low_open=True), "train_freq": train_freq,
            "gradient_steps": gradient_steps, "ent_coef": sac_ent_coef,
            "target_update_interval": int_at_least(1), "target_entropy": target_entropy,
            "use_sde_at_warmup": boolean, "optimize_memory_usage": boolean},
}
_NORMALIZE: dict[str, Check] = {"norm_obs": boolean, "norm_reward": boolean,
                                "clip_obs": positive, "clip_reward": positive,
                                "gamma": real_in(0, 1, low_open=True), "epsilon": positive}
_POLICY: dict[str, Check] = {"log_std_init": lambda v: "" if _real(v) else "a number",
                             "ortho_init": boolean, "squash_output": boolean,
                             "use_expln": boolean, "full_std": boolean,
                             "share_features_extractor": boolean, "n_critics": int_at_least(1),
                             "activation_fn": lambda v: ""}  # the name: parse_hyperparams


def _layers(v: Any) -> bool:
    return isinstance(v, list) and all(_int(n) and n >= 1 for n in v)


def _net_arch(v: Any) -> str:
    if _layers(v) or (isinstance(v, dict) and v and set(v) <= {"pi", "vf", "qf"}
                      and all(_layers(x) for x in v.values())):
        return ""
    return "a list of positive layer sizes, or {pi: [...], vf: [...]} ({qf: [...]} for SAC)"


def _fields(where: str, values: dict[str, Any], checks: dict[str, Check]) -> None:
    unknown = sorted(set(values) - set(checks))
    if unknown:
        raise ValueError(f"{where}unknown keys {unknown}; valid: {sorted(checks)}")
    for key, value in values.items():
        need = checks[key](value)
        if need:
            raise ValueError(f"{where}{key} must be {need}, got {value!r}")


def check_values(hp: Any, gym_kwargs: dict[str, Any]) -> None:
    """Check the values of a parsed section (a :class:`~mt_gym.rl.hyperparams.ZooHyperparams`)
    whose ``env_kwargs`` give the ``gym.make`` arguments ``gym_kwargs``
    (:func:`~mt_gym.rl.hyperparams.make_env_kwargs`).

    Raises
    ------
    ValueError
        Naming the first invalid field (``n_epochs must be an integer >= 1, got -2``).
    """
    if hp.algo not in ALGO_KEYS:
        raise ValueError(f"algo {hp.algo!r} is not one of {sorted(ALGO_KEYS)}")
    _fields("", hp.algo_kwargs, ALGO_KEYS[hp.algo])
    if hp.policy != "MlpPolicy":
        raise ValueError(f"policy must be 'MlpPolicy' (the observation is a vector), "
                         f"got {hp.policy!r}")
    if hp.normalize is not None:
        _fields("normalize.", hp.normalize, _NORMALIZE)
    pk = dict(hp.policy_kwargs)
    if "net_arch" in pk:
        need = _net_arch(pk.pop("net_arch"))
        if need:
            raise ValueError(f"policy_kwargs.net_arch must be {need}, got "
                             f"{hp.policy_kwargs['net_arch']!r}")
    _fields("policy_kwargs.", pk, _POLICY)
    if hp.algo == "ppo":
        n = int(hp.algo_kwargs.get("n_steps", 2048)) * hp.n_envs
        if n < 2:
            raise ValueError(f"n_steps x n_envs must be > 1 (PPO's advantage normalisation), got {n}")
    _check_env(hp, gym_kwargs)


def _check_env(hp: Any, gym_kwargs: dict[str, Any]) -> None:
    """Build the env of the file's ``env_kwargs``, then its wrappers, once."""
    import gymnasium as gym

    import mt_gym  # noqa: F401 - registers the env ids

    from .wrappers import WRAPPERS

    try:
        env = gym.make(hp.env_id, **gym_kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"env_kwargs: {exc}") from None
    try:  # the training stack: exactly the file's wrappers, in order (mt_gym.rl.env_factory)
        for name, kwargs in hp.env_wrapper:
            try:
                env = WRAPPERS[name](env, **kwargs)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"env_wrapper {name}: {exc}") from None
    finally:
        env.close()
