"""Search spaces over zoo hyperparameters: entries of the sweep file -> Ray Tune samplers, and a
sampled configuration -> values of the zoo section.

An entry is a one-key mapping ``{kind: [arguments]}``:

=================  =====================================================  =================
``uniform``        ``[low, high]``: a float in [low, high]                 ``tune.uniform``
``loguniform``     ``[low, high]``, ``0 < low``: log-uniform float         ``tune.loguniform``
``randint``        ``[low, high]``: an integer in [low, high] (inclusive)  ``tune.randint``
``choice``         ``[v1, v2, ...]``: one of the values (any YAML value)   ``tune.choice``
=================  =====================================================  =================

``choice`` samples the *index* of a value, so that values Optuna cannot hold (lists such as
``net_arch``) can be searched too; :func:`decode` turns a sampled configuration back into
the values. Keys are zoo keys; a dotted key (``policy_kwargs.log_std_init``) is a nested one.
"""

from __future__ import annotations

from typing import Any

from ..checks import require_number

__all__ = ["decode", "tune_space"]

DISTRIBUTIONS = ("uniform", "loguniform", "randint", "choice")


def param_name(key: str) -> str:
    """The name of the zoo key ``key`` in Ray Tune's configuration (dots become ``__``: Tune
    and Optuna take neither ``/`` nor nested keys well).

    Examples
    --------
    >>> param_name("policy_kwargs.log_std_init")
    'policy_kwargs__log_std_init'
    """
    return key.replace(".", "__")


def _number(name: str, value: Any) -> float:
    return require_number(name, value)


def check_space(space: dict[str, Any], where: str = "space") -> None:
    """Validate the entries of one algorithm's search space (module docstring).

    Raises
    ------
    ValueError
        Naming the entry (``{where}.{key}``) that is not a valid distribution.
    """
    for key, entry in space.items():
        name = f"{where}.{key}"
        if not isinstance(key, str) or not key or "__" in key:
            raise ValueError(f"{name}: keys must be zoo keys (dotted for nested ones)")
        if not isinstance(entry, dict) or len(entry) != 1:
            raise ValueError(f"{name} must be one of {{kind: [arguments]}} with kind in "
                             f"{list(DISTRIBUTIONS)}, got {entry!r}")
        kind, args = next(iter(entry.items()))
        if kind not in DISTRIBUTIONS:
            raise ValueError(f"{name}: unknown distribution {kind!r}; valid: {list(DISTRIBUTIONS)}")
        if not isinstance(args, list) or not args:
            raise ValueError(f"{name}.{kind} needs a non-empty list of arguments, got {args!r}")
        if kind == "choice":
            continue
        if len(args) != 2:
            raise ValueError(f"{name}.{kind} needs [low, high], got {args!r}")
        low, high = (_number(f"{name}.{kind}", a) for a in args)
        if not low < high:
            raise ValueError(f"{name}.{kind}: low must be below high, got {args!r}")
        if kind == "loguniform" and low <= 0:
            raise ValueError(f"{name}.loguniform: low must be positive, got {low!r}")
        if kind == "randint" and (low != int(low) or high != int(high)):
            raise ValueError(f"{name}.randint: bounds must be integers, got {args!r}")


def tune_space(space: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Ray Tune's ``param_space`` for a validated space (imports ray)."""
    from ray import tune

    out: dict[str, Any] = {}
    for key, entry in space.items():
        kind, args = next(iter(entry.items()))
        if kind == "uniform":
            out[param_name(key)] = tune.uniform(float(args[0]), float(args[1]))
        elif kind == "loguniform":
            out[param_name(key)] = tune.loguniform(float(args[0]), float(args[1]))
        elif kind == "randint":
            out[param_name(key)] = tune.randint(int(args[0]), int(args[1]) + 1)
        else:
            out[param_name(key)] = tune.choice(list(range(len(args))))
    return out


def decode(space: dict[str, dict[str, Any]], config: dict[str, Any]) -> dict[str, Any]:
    """Zoo key -> value for a configuration sampled from :func:`tune_space`.

    Examples
    --------
    >>> space = {"n_steps": {"choice": [256, 512]}, "gamma": {"uniform": [0.9, 0.99]}}
    >>> decode(space, {"n_steps": 1, "gamma": 0.95})
    {'n_steps': 512, 'gamma': 0.95}

    Raises
    ------
    ValueError
        If a key of the space is missing from ``config``.
    """
    out: dict[str, Any] = {}
    for key, entry in space.items():
        kind, args = next(iter(entry.items()))
        name = param_name(key)
        if name not in config:
            raise ValueError(f"sampled configuration lacks {name!r}")
        value = config[name]
        if kind == "choice":
            value = args[int(value)]
        elif kind == "randint":
            value = int(value)
        else:
            value = float(value)
        out[key] = value
    return out
