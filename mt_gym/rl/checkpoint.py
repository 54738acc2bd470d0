"""A training run's checkpoint: everything ``--resume`` needs to continue exactly as the
uninterrupted run does, in files that load without unpickling.

One checkpoint is one moment of the run, between two rollouts (PPO: after the update of a
rollout, before the next one starts; SAC: after a step's gradient updates):

* ``model_{t}.zip``: SB3's zip; only its tensors are read back (the policy, the optimizers,
  SAC's entropy coefficient; ``torch.load(weights_only=True)``), into a model built again from
  the run's hyperparameters;
* ``state_{t}.npz``: the random generators of ``random``, numpy and torch and of the model's
  action space (SAC's warm-up actions), SB3's counters (``num_timesteps``, ``_episode_num``,
  ``_n_updates``, the progress of the schedules), ``_last_obs``, ``_last_original_obs``,
  ``_last_episode_starts``, the episode-info buffers of the logs, ``VecNormalize``'s running
  statistics and discounted returns, and the complete state of the training envs (their plant
  states, step counters and generators, the variants', the monitors' current episodes): arrays
  as arrays, the rest as one JSON string, read with ``allow_pickle=False``;
* ``replay_buffer_{t}.npz``: SAC's replay buffer, its arrays up to the filled size;
* ``progress.json``: written last, atomically; it names the files of its step, with their
  SHA-256 digests, and holds the callbacks' state. The files of the previous step are
  deleted only after it, so a kill at any moment leaves a complete checkpoint (the last one
  or the one before), never a mix of steps.

``t`` is ``num_timesteps``. :func:`save_checkpoint` writes one, :func:`restore_checkpoint`
loads one into a freshly built model.
"""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

import numpy as np

from ..outputs import atomic_path, file_digest, write_text_atomic
from .zoo import checkpoint_files

__all__ = ["save_checkpoint", "read_progress", "CheckpointError"]

#: SB3 attributes saved as they are (scalars) and as arrays.
_COUNTERS = ("num_timesteps", "_episode_num", "_n_updates", "_current_progress_remaining")
_LAST = ("_last_obs", "_last_original_obs", "_last_episode_starts")
#: Replay-buffer arrays (``next_observations`` is absent with ``optimize_memory_usage``).
_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


class CheckpointError(ValueError):
    """A checkpoint that cannot be continued from (incomplete, changed, of another run)."""


# -- a tree of plain values and arrays <-> JSON + npz ------------------------------------------

def _flatten(tree: Any, arrays: dict[str, np.ndarray], path: str = "") -> Any:
    """``tree`` with every ndarray replaced by ``{"__array__": key}`` and stored in
    ``arrays[key]``; numpy scalars become Python numbers."""
    if isinstance(tree, np.ndarray):
        key = path or "root"
        arrays[key] = tree
        return {"__array__": key}
    if isinstance(tree, dict):
        return {str(k): _flatten(v, arrays, f"{path}/{k}") for k, v in tree.items()}
    if isinstance(tree, (list, tuple)):
        return [_flatten(v, arrays, f"{path}/{i}") for i, v in enumerate(tree)]
    if isinstance(tree, np.generic):
        return tree.item()
    return tree


def _unflatten(tree: Any, arrays: Any) -> Any:
    if isinstance(tree, dict):
        if set(tree) == {"__array__"}:
            return np.array(arrays[tree["__array__"]])
        return {k: _unflatten(v, arrays) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_unflatten(v, arrays) for v in tree]
    return tree


def _write_npz(path: Path, tree: dict[str, Any]) -> None:
    arrays: dict[str, np.ndarray] = {}
    meta = _flatten(tree, arrays)

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:  # a file object: np.savez would append .npz to the name
            # numpy's stub: mypy matches **arrays against allow_pickle: bool as well
            np.savez(f, __meta__=np.array(json.dumps(meta)), **arrays)  # type: ignore[arg-type]

    atomic_path(path, write)


def _read_npz(path: Path) -> dict[str, Any]:
    with np.load(path, allow_pickle=False) as f:
        return _unflatten(json.loads(str(f["__meta__"])), f)


# -- random generators ---------------------------------------------------------------------------

def _rng_state(model: Any) -> dict[str, Any]:
    import torch

    version, internal, gauss = random.getstate()
    return {"random": [version, list(internal), gauss],
            "numpy": np.random.get_state(legacy=False),
            "torch": torch.get_rng_state().numpy(),
            "action_space": model.action_space.np_random.bit_generator.state}


def _set_rng_state(model: Any, state: dict[str, Any]) -> None:
    import torch

    version, internal, gauss = state["random"]
    random.setstate((version, tuple(internal), gauss))
    np.random.set_state(state["numpy"])
    torch.set_rng_state(torch.from_numpy(np.asarray(state["torch"], dtype=np.uint8)))
    model.action_space.np_random.bit_generator.state = state["action_space"]


# -- the training envs ---------------------------------------------------------------------------

def _vec_layers(venv: Any) -> list[Any]:
    """The VecEnv wrapper chain from ``venv`` down to the base VecEnv."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    layers = [venv]
    while isinstance(layers[-1], VecEnvWrapper):
        layers.append(layers[-1].venv)
    return layers


def _gym_layers(env: Any) -> list[Any]:
    import gymnasium as gym

    layers = [env]
    while isinstance(layers[-1], gym.Wrapper):
        layers.append(layers[-1].env)
    return layers


def _layer_state(layer: Any) -> dict[str, Any] | None:
    """The state of one wrapper or env that changes while training (``None``: none). The
    mt_gym wrappers (action maps, reward shaping) hold none."""
    from gymnasium.wrappers import OrderEnforcing, TimeLimit
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    from .sb3_vec_env import SB3VecEnv

    if isinstance(layer, VecNormalize):
        # the running statistics (mt_gym's loader reads the same from vecnormalize.npz), the
        # discounted returns that ret_rms is updated with, and the last raw obs and reward
        rms = layer.obs_rms
        assert isinstance(rms, RunningMeanStd)  # a Box observation: one set of statistics
        return {"obs_mean": rms.mean, "obs_var": rms.var,
                "obs_count": np.float64(rms.count), "ret_mean": layer.ret_rms.mean,
                "ret_var": layer.ret_rms.var, "ret_count": np.float64(layer.ret_rms.count),
                "returns": layer.returns, "old_obs": layer.old_obs,
                "old_reward": layer.old_reward}
    if isinstance(layer, VecMonitor):  # its current episodes (the logs' episode returns)
        return {"episode_returns": layer.episode_returns,
                "episode_lengths": layer.episode_lengths, "episode_count": layer.episode_count}
    if isinstance(layer, SB3VecEnv):
        return {"vector_env": layer.venv.get_state()}
    if isinstance(layer, DummyVecEnv):
        return {"envs": [[_layer_state(e) for e in _gym_layers(env)] for env in layer.envs]}
    if isinstance(layer, Monitor):
        return {"rewards": [float(r) for r in layer.rewards], "needs_reset": layer.needs_reset}
    if isinstance(layer, TimeLimit):
        return {"elapsed_steps": layer._elapsed_steps}
    if isinstance(layer, OrderEnforcing):
        return {"has_reset": layer._has_reset}
    if hasattr(layer, "get_state") and not hasattr(layer, "env"):  # the mt_gym envs
        return {"env": layer.get_state()}
    return None


def _set_layer_state(layer: Any, state: dict[str, Any] | None) -> None:
    from gymnasium.wrappers import OrderEnforcing, TimeLimit
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    from .sb3_vec_env import SB3VecEnv

    if state is None:
        return
    if isinstance(layer, VecNormalize):
        rms = layer.obs_rms
        assert isinstance(rms, RunningMeanStd)  # a Box observation: one set of statistics
        rms.mean, rms.var = state["obs_mean"], state["obs_var"]
        rms.count = float(state["obs_count"])
        layer.ret_rms.mean, layer.ret_rms.var = state["ret_mean"], state["ret_var"]
        layer.ret_rms.count = float(state["ret_count"])
        layer.returns, layer.old_obs = state["returns"], state["old_obs"]
        layer.old_reward = state["old_reward"]
    elif isinstance(layer, VecMonitor):
        layer.episode_returns = state["episode_returns"]
        layer.episode_lengths = state["episode_lengths"]
        layer.episode_count = int(state["episode_count"])
    elif isinstance(layer, SB3VecEnv):
        layer.venv.set_state(state["vector_env"])
    elif isinstance(layer, DummyVecEnv):
        if len(state["envs"]) != len(layer.envs):
            raise CheckpointError(f"the checkpoint has {len(state['envs'])} training envs, the "
                                  f"run's hyperparameters {len(layer.envs)}")
        for env, layers in zip(layer.envs, state["envs"], strict=True):
            for sub, sub_state in zip(_gym_layers(env), layers, strict=True):
                _set_layer_state(sub, sub_state)
    elif isinstance(layer, Monitor):
        layer.rewards = list(state["rewards"])
        layer.needs_reset = bool(state["needs_reset"])
    elif isinstance(layer, TimeLimit):
        # gymnasium's TimeLimit types the private counter by its initial None
        layer._elapsed_steps = int(state["elapsed_steps"])  # type: ignore[assignment]
    elif isinstance(layer, OrderEnforcing):
        layer._has_reset = bool(state["has_reset"])
    else:
        layer.set_state(state["env"])


def _env_state(venv: Any) -> list[dict[str, Any] | None]:
    return [_layer_state(layer) for layer in _vec_layers(venv)]


def _set_env_state(venv: Any, states: list[dict[str, Any] | None]) -> None:
    layers = _vec_layers(venv)
    names = [type(layer).__name__ for layer in layers]
    if len(states) != len(layers):
        raise CheckpointError(f"the checkpoint's env stack has {len(states)} layers, the run's "
                              f"{len(layers)} ({' > '.join(names)})")
    venv.reset()  # every layer started (and seeded) once; then each is set to the checkpoint's
    for layer, state in zip(layers, states, strict=True):
        _set_layer_state(layer, state)


# -- SB3 -----------------------------------------------------------------------------------------

def _model_state(model: Any) -> dict[str, Any]:
    state: dict[str, Any] = {k: getattr(model, k) for k in _COUNTERS}
    state.update({k: getattr(model, k, None) for k in _LAST})
    for key in ("ep_info_buffer", "ep_success_buffer"):  # the logs' rollout/ep_* means
        buffer = getattr(model, key)
        state[key] = None if buffer is None else \
            [{k: float(v) for k, v in info.items()} if isinstance(info, dict) else float(info)
             for info in buffer]
    return state


def _set_model_state(model: Any, state: dict[str, Any]) -> None:
    from collections import deque

    model.num_timesteps = int(state["num_timesteps"])
    model._episode_num = int(state["_episode_num"])
    model._n_updates = int(state["_n_updates"])
    model._current_progress_remaining = float(state["_current_progress_remaining"])
    for key in _LAST:
        setattr(model, key, state[key])
    for key in ("ep_info_buffer", "ep_success_buffer"):
        if state[key] is not None:
            setattr(model, key, deque(state[key], maxlen=model._stats_window_size))


def _buffer_arrays(buffer: Any) -> dict[str, Any]:
    n = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {k: getattr(buffer, k)[:n] for k in _BUFFER_ARRAYS
              if getattr(buffer, k, None) is not None}
    return {**arrays, "pos": buffer.pos, "full": buffer.full, "buffer_size": buffer.buffer_size}


def _set_buffer_arrays(buffer: Any, state: dict[str, Any], path: Path) -> None:
    if int(state["buffer_size"]) != buffer.buffer_size:
        raise CheckpointError(f"{path}: a replay buffer of {state['buffer_size']} steps, the "
                              f"run's hyperparameters give {buffer.buffer_size}")
    for key in _BUFFER_ARRAYS:
        target = getattr(buffer, key, None)
        if target is None:
            continue
        values = state[key]
        if values.shape[1:] != target.shape[1:] or values.dtype != target.dtype:
            raise CheckpointError(f"{path}: {key} has shape {values.shape[1:]} ({values.dtype}), "
                                  f"the run's buffer {target.shape[1:]} ({target.dtype})")
        target[: len(values)] = values
    buffer.pos, buffer.full = int(state["pos"]), bool(state["full"])


# -- the checkpoint ------------------------------------------------------------------------------

def save_checkpoint(run_dir: str | Path, model: Any, extra: dict[str, Any]) -> None:
    """Write the checkpoint of ``model`` now into ``run_dir/checkpoint`` (module docstring);
    ``extra`` (plain values: the callbacks' state) goes into ``progress.json``."""
    ck = checkpoint_files(run_dir)
    folder, step = ck["folder"], int(model.num_timesteps)
    files = {"model": folder / f"model_{step}.zip", "state": folder / f"state_{step}.npz"}
    atomic_path(files["model"], model.save)  # the temporary name has a suffix: SB3 keeps it
    _write_npz(files["state"], {"rng": _rng_state(model), "model": _model_state(model),
                                "env": _env_state(model.get_env())})
    buffer = getattr(model, "replay_buffer", None)
    if buffer is not None:
        files["replay_buffer"] = folder / f"replay_buffer_{step}.npz"
        _write_npz(files["replay_buffer"], _buffer_arrays(buffer))
    progress = {**extra, "num_timesteps": step,
                "files": {k: p.name for k, p in files.items()},
                "sha256": {k: file_digest(p) for k, p in files.items()}}
    write_text_atomic(ck["progress"], json.dumps(progress))
    keep = {p.name for p in files.values()} | {ck["progress"].name}
    for path in folder.iterdir():  # the previous step's files, and any of a save cut short
        if path.is_file() and path.name not in keep:  # (its temporary files included)
            path.unlink()


def read_progress(run_dir: str | Path) -> dict[str, Any]:
    """The checkpoint's ``progress.json``, its files checked against their digests.

    Raises
    ------
    CheckpointError
        If there is no checkpoint, or a file is missing or differs from the one recorded.
    """
    ck = checkpoint_files(run_dir)
    if not ck["progress"].is_file():
        raise CheckpointError(f"resume: {run_dir} has no complete checkpoint")
    progress = json.loads(ck["progress"].read_text(encoding="utf-8"))
    if "files" not in progress:
        raise CheckpointError(f"resume: the checkpoint of {run_dir} is of an older mt_gym (no "
                              "state of its envs and generators); start a new run")
    for key, name in progress["files"].items():
        path = ck["folder"] / name
        if not path.is_file() or file_digest(path) != progress["sha256"][key]:
            raise CheckpointError(f"resume: the checkpoint file {path} is missing or is not the "
                                  "one recorded (changed after the checkpoint); start a new run")
    return progress


def restore_checkpoint(run_dir: str | Path, model: Any, progress: dict[str, Any]) -> None:
    """Load the checkpoint that ``progress`` (:func:`read_progress`) names into ``model``, a
    model just built with the run's hyperparameters on fresh training envs: its tensors, the
    replay buffer, SB3's state, the envs' state and, last, the random generators. ``learn(...,
    reset_num_timesteps=False)`` then continues exactly where the checkpoint was taken."""
    from stable_baselines3.common.save_util import load_from_zip_file, recursive_setattr

    folder = checkpoint_files(run_dir)["folder"]
    files = {k: folder / name for k, name in progress["files"].items()}
    _, params, variables = load_from_zip_file(files["model"], device="cpu", load_data=False)
    model.set_parameters(params, exact_match=True, device="cpu")
    for name, value in (variables or {}).items():  # SAC's entropy coefficient
        if value is not None:
            recursive_setattr(model, f"{name}.data", value.data)
    buffer = getattr(model, "replay_buffer", None)
    if (buffer is None) != ("replay_buffer" not in files):
        raise CheckpointError(f"resume: the checkpoint of {run_dir} and the run's algorithm "
                              "disagree on a replay buffer")
    if buffer is not None:
        _set_buffer_arrays(buffer, _read_npz(files["replay_buffer"]), files["replay_buffer"])
    state = _read_npz(files["state"])
    _set_env_state(model.get_env(), state["env"])
    _set_model_state(model, state["model"])
    _set_rng_state(model, state["rng"])
