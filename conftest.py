"""Doctest collection skips the modules of extras that are not installed, so that
``pip install -e ".[dev]"`` followed by ``pytest`` works; ``make test`` installs every extra."""

import importlib.util

_EXTRA_MODULES = {
    "casadi": ["mt_gym/optimal/*"],
    "cvxpy": ["mt_gym/analysis/*"],
    "control": ["mt_gym/analysis/*"],
    "matplotlib": ["mt_gym/analysis/*"],
    "stable_baselines3": ["mt_gym/rl/*"],
    "torch": ["mt_gym/rl/*"],
    "jax": ["mt_gym/jax/*"],
    "optax": ["mt_gym/jax/ppo.py"],
}

collect_ignore_glob = sorted(
    {
        pattern
        for module, patterns in _EXTRA_MODULES.items()
        if importlib.util.find_spec(module) is None
        for pattern in patterns
    }
)
