"""Loading agents without executing code from their files.

An SB3 model zip keeps its network weights as ``.pth`` tensors (which SB3 loads with
``torch.load(weights_only=True)``) and its other attributes in a JSON file, ``data``, where
whatever JSON cannot hold (the policy class, the spaces, the schedules, the buffers) is a
base64 cloudpickle: ``PPO.load`` unpickles those, and a pickle can run any code. Each such
entry also carries a readable description, and for inference every one of them is either
rebuilt from that description or not needed at all. :func:`load_model` therefore passes a
replacement for *every* pickled entry as SB3's ``custom_objects``, so that nothing is
unpickled; an entry it does not know is refused, naming it. ``VecNormalize`` statistics are
read from the plain arrays of ``vecnormalize.npz`` (:func:`save_normalization`), never from
``vecnormalize.pkl``, which only rl-baselines3-zoo's own reader needs.
"""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["UnsafeAgentError", "load_model", "save_normalization", "load_normalization"]

#: Policy classes by the algorithm that uses them (``MlpPolicy`` of each).
_POLICIES = {"ppo": ("stable_baselines3.common.policies", "ActorCriticPolicy"),
             "sac": ("stable_baselines3.sac.policies", "SACPolicy")}
#: Entries that inference never reads: SB3 rebuilds or ignores them when they are ``None``/0.
_NOT_NEEDED = {"_last_obs": None, "_last_episode_starts": None, "_last_original_obs": None,
               "ep_info_buffer": None, "ep_success_buffer": None, "rollout_buffer_class": None,
               "replay_buffer_class": None, "learning_rate": 0.0, "lr_schedule": 0.0,
               "clip_range": 0.0, "clip_range_vf": None, "train_freq": 1}
_ACTIVATION = re.compile(r"^<class 'torch\.nn\.modules\.activation\.(\w+)'>$")
_NORMALIZATION_FIELDS = ("obs_mean", "obs_var", "obs_count", "clip_obs", "epsilon")


class UnsafeAgentError(ValueError):
    """An agent file would need unpickling (or names something unknown) to load."""


def _box(name: str, entry: dict[str, Any]) -> Any:
    from gymnasium import spaces

    if entry.get(":type:") != "<class 'gymnasium.spaces.box.Box'>":
        raise UnsafeAgentError(f"{name}: only Box spaces load without unpickling, got "
                               f"{entry.get(':type:')}")

    dtype = np.dtype(entry["dtype"])

    def array(text: str) -> np.ndarray:
        return np.array([float(v) for v in str(text).strip("[]").split()], dtype=dtype)

    shape = tuple(int(s) for s in entry["_shape"])
    low, high = array(entry["low"]).reshape(shape), array(entry["high"]).reshape(shape)
    return spaces.Box(low, high, shape, dtype=dtype)


def _policy_kwargs(entry: dict[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    from .zoo_format import ACTIVATION_CLASSES

    out: dict[str, Any] = {}
    for key, value in entry.items():
        if key in (":type:", ":serialized:"):
            continue
        match = _ACTIVATION.match(value) if isinstance(value, str) else None
        if key == "activation_fn" and match and match.group(1) in ACTIVATION_CLASSES:
            out[key] = getattr(nn, match.group(1))
        elif isinstance(value, str) and value.startswith("<"):
            raise UnsafeAgentError(f"policy_kwargs.{key} = {value} cannot be rebuilt without "
                                   f"unpickling")
        else:
            out[key] = value
    return out


def safe_custom_objects(data: dict[str, Any], algo: str) -> dict[str, Any]:
    """A replacement for every cloudpickled entry of a model's ``data`` (module docstring).

    Raises
    ------
    UnsafeAgentError
        For an entry that is neither rebuilt nor known to be unneeded, or a policy class
        other than ``algo``'s ``MlpPolicy``.
    """
    import importlib

    custom: dict[str, Any] = {}
    for key, entry in data.items():
        if not (isinstance(entry, dict) and ":serialized:" in entry):
            continue
        if key == "policy_class":
            module, name = _POLICIES[algo]
            init = str(entry.get("__init__", ""))
            if entry.get("__module__") != module or not init.startswith(f"<function {name}."):
                raise UnsafeAgentError(f"policy_class: expected {module}.{name} for {algo}, got "
                                       f"{entry.get('__module__')} ({init[:60]})")
            custom[key] = getattr(importlib.import_module(module), name)
        elif key == "policy_kwargs":
            custom[key] = _policy_kwargs(entry)
        elif key in ("observation_space", "action_space"):
            custom[key] = _box(key, entry)
        elif key in _NOT_NEEDED:
            custom[key] = _NOT_NEEDED[key]
        else:
            raise UnsafeAgentError(f"model entry {key!r} ({entry.get(':type:')}) could only be "
                                   f"loaded by unpickling it")
    return custom


def load_model(path: str | Path, algo: str) -> Any:
    """The SB3 ``algo`` model in the zip ``path``, on the CPU, without unpickling anything.

    Raises
    ------
    UnsafeAgentError
        If some entry of the zip could only be unpickled (module docstring).
    ValueError
        If the zip has no ``data`` file.
    """
    from stable_baselines3 import PPO, SAC

    with zipfile.ZipFile(path) as archive:
        if "data" not in archive.namelist():
            raise ValueError(f"{path}: not an SB3 model zip (no 'data' entry)")
        data = json.loads(archive.read("data").decode("utf-8"))
    custom = safe_custom_objects(data, algo)
    classes: dict[str, type[PPO] | type[SAC]] = {"ppo": PPO, "sac": SAC}
    return classes[algo].load(path, device="cpu", custom_objects=custom)


def save_normalization(vec_normalize: Any, path: str | Path) -> None:
    """``VecNormalize``'s observation statistics and settings as plain arrays (``.npz``)."""
    rms = vec_normalize.obs_rms
    with open(path, "wb") as f:  # a file object: np.savez would append .npz to a temporary name
        np.savez(f, obs_mean=np.asarray(rms.mean, np.float64),
                 obs_var=np.asarray(rms.var, np.float64), obs_count=np.float64(rms.count),
                 clip_obs=np.float64(vec_normalize.clip_obs),
                 epsilon=np.float64(vec_normalize.epsilon),
                 norm_obs=np.bool_(vec_normalize.norm_obs))


def load_normalization(path: str | Path) -> dict[str, Any] | None:
    """The statistics :func:`save_normalization` wrote (``None`` if ``norm_obs`` was off),
    read with ``allow_pickle=False``.

    Raises
    ------
    ValueError
        If the file lacks a field or holds arrays of the wrong shape; the message names it.
    """
    with np.load(path, allow_pickle=False) as f:
        missing = [k for k in (*_NORMALIZATION_FIELDS, "norm_obs") if k not in f.files]
        if missing:
            raise ValueError(f"{path}: missing {missing}")
        if not bool(f["norm_obs"]):
            return None
        out = {k: np.array(f[k]) for k in _NORMALIZATION_FIELDS}
    if out["obs_mean"].shape != out["obs_var"].shape or out["obs_mean"].ndim != 1:
        raise ValueError(f"{path}: obs_mean and obs_var must be vectors of one length")
    if not (np.isfinite(out["obs_mean"]).all() and (out["obs_var"] >= 0).all()):
        raise ValueError(f"{path}: statistics must be finite with obs_var >= 0")
    return out
